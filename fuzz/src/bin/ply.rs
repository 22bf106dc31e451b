//! AFL++ target: `shapecomplete::server::fuzz::ply`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::ply(data);
    });
}
