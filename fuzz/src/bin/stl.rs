//! AFL++ target: `shapecomplete::server::fuzz::stl`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::stl(data);
    });
}
