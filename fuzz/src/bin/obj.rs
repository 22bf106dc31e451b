//! AFL++ target: `shapecomplete::server::fuzz::obj`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::obj(data);
    });
}
