//! AFL++ target: `shapecomplete::server::fuzz::depth_png`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::depth_png(data);
    });
}
