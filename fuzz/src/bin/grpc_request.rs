//! AFL++ target: `shapecomplete::server::fuzz::grpc_request`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        shapecomplete::server::fuzz::grpc_request(data);
    });
}
