//! AFL++ target: `shapecomplete::server::fuzz::off`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::off(data);
    });
}
