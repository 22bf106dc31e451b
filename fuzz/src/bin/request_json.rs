//! AFL++ target: `shapecomplete::server::fuzz::request_json`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::request_json(data);
    });
}
