//! Compiles the gRPC API (`proto/shapecomplete/v1/shapecomplete.proto`) with protox (no
//! `protoc` needed) into prost types and tonic services, and writes the encoded file
//! descriptor set for server reflection (`OUT_DIR/shapecomplete_descriptor.bin`).
//! Also records the cargo profile (`SHAPECOMPLETE_BUILD_PROFILE`, for `shapecomplete bench`).

use std::path::PathBuf;

use protox::prost::Message;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    let fds = protox::compile(["shapecomplete/v1/shapecomplete.proto"], ["proto"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    // OUT_DIR is <target>/<profile>/build/<pkg>-<hash>/out (or with a target triple
    // before the profile): the profile folder's name is the cargo profile.
    let profile = out
        .ancestors()
        .nth(3)
        .and_then(|p| p.file_name())
        .and_then(|n| n.to_str())
        .map(str::to_string)
        .or_else(|| std::env::var("PROFILE").ok())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=SHAPECOMPLETE_BUILD_PROFILE={profile}");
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
