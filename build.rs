//! Compiles the gRPC API (`proto/shapecomplete/v1/shapecomplete.proto`) with protox (no
//! `protoc` needed) into prost types and tonic services, and writes the encoded file
//! descriptor set for server reflection (`OUT_DIR/shapecomplete_descriptor.bin`).

use std::path::PathBuf;

use protox::prost::Message;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    let fds = protox::compile(["shapecomplete/v1/shapecomplete.proto"], ["proto"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("shapecomplete_descriptor.bin"),
        fds.encode_to_vec(),
    )?;
    tonic_prost_build::configure()
        .build_server(true)
        .build_client(true)
        .build_transport(false)
        .compile_fds(fds)?;
    Ok(())
}
