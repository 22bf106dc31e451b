//! AFL++ target: `shapecomplete::server::fuzz::database`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::database(data);
    });
}
