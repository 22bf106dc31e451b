//! AFL++ target: `shapecomplete::server::fuzz::sdf`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::sdf(data);
    });
}
