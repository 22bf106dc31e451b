//! Fuzz entry points: one function per decoder of outside bytes, each calling the
//! decoder the service or the CLI runs and ignoring its `Err`. A panic, a hang or an
//! allocation blow-up inside one of them is a finding. They live in `server` because
//! most of these bytes arrive through it (and no other library module may import it);
//! the mesh and database readers are the ones `build-db` and the service's start run.
//! The AFL++ targets in `fuzz/`
//! (a separate cargo project) call these inside `afl::fuzz!`, and
//! `tests/fuzz_corpus.rs` replays the committed corpora and the crash regressions
//! through them in plain `cargo test` (docs/reliability.md, "Fuzzing"). Imports the
//! server's `transport` (its decoders) and the library's readers.
//!
//! | function | decoder |
//! |---|---|
//! | [`sdf`] | `.sdf`/`.df` grid files ([`crate::grid::io::parse_grid`]) into a partial scan |
//! | [`ply`], [`obj`], [`off`], [`stl`] | the mesh readers ([`crate::mesh::io`]) |
//! | [`request_json`] | the HTTP JSON body (TSDF or frames) and each frame's depth and pose |
//! | [`grpc_request`] | prost decode of `CompleteRequest` or a `CompleteFrames` stream, then the service's validation |
//! | [`depth_png`] | the 16-bit depth PNG codec ([`crate::capture::disk::decode_png16`]) |
//! | [`database`] | `database.bin`: header, index, names, embeddings, k-NN tree, level blobs |

use prost::Message;

use crate::capture::disk::decode_png16;
use crate::database::format::{self, CHECKSUM_AT, HEADER_LEN, Header};
use crate::database::{build_tree, decode_bin};
use crate::mesh::io::{parse_obj, parse_off, parse_ply, parse_stl};
use crate::server::transport::decode::{
    FramesSpec, MAX_FRAME_PIXELS, RawFrame, check_frame_count, decode_frame, parse_sdf_file,
    partial_scan,
};
use crate::server::transport::grpc::{job_from_proto, raw_frame, stream_start};
use crate::server::transport::job::ScanInput;
use crate::server::transport::pb::{self, frames_message};
use crate::server::transport::wire::job_from_json;

/// Frames per request the fuzzed decoders accept: the server's default limit.
pub const MAX_FRAMES: usize = 64;

/// A `.sdf` / `.df` file, as the service's `.sdf` body and the CLI read it.
pub fn sdf(data: &[u8]) {
    if let Ok(grid) = parse_sdf_file(data, "body") {
        let _ = partial_scan(grid, None, "body");
    }
}

/// A PLY file (ascii, binary little- or big-endian).
pub fn ply(data: &[u8]) {
    let _ = parse_ply(data);
}

/// A Wavefront OBJ file (the mesh library and the catalog importer read these).
pub fn obj(data: &[u8]) {
    let _ = parse_obj(data);
}

/// An OFF file.
pub fn off(data: &[u8]) {
    let _ = parse_off(data);
}

/// An STL file (ascii or binary).
pub fn stl(data: &[u8]) {
    let _ = parse_stl(data);
}

/// Decodes each frame (depth image and pose) as the capture stage's caller does before
/// fusing: the frame count is checked first, then every frame is decoded.
fn decode_frames(spec: &FramesSpec, frames: &[RawFrame]) {
    if check_frame_count(frames.len(), MAX_FRAMES, "frames").is_err() {
        return;
    }
    for f in frames {
        let _ = decode_frame(spec, f);
    }
}

/// The JSON body of `POST /v1/complete` (a TSDF or depth frames), then the frames'
/// depth images and poses.
pub fn request_json(data: &[u8]) {
    if let Ok(job) = job_from_json(data, MAX_FRAMES)
        && let ScanInput::Frames { spec, frames, .. } = &job.input
    {
        decode_frames(spec, frames);
    }
}

/// A gRPC request after the transport: the first byte picks the method. Even: the rest
/// is one `CompleteRequest` (`Complete`, `CompleteWithProgress`), validated by the
/// service's `job_from_proto` and its frames decoded. Odd: the rest is a
/// `CompleteFrames` stream, length-delimited `FramesMessage`s: a start message checked
/// as the service does, then frames decoded against its spec.
pub fn grpc_request(data: &[u8]) {
    let Some((&method, rest)) = data.split_first() else {
        return;
    };
    if method % 2 == 0 {
        let Ok(req) = pb::CompleteRequest::decode(rest) else {
            return;
        };
        if let Ok(job) = job_from_proto(req, MAX_FRAMES)
            && let ScanInput::Frames { spec, frames, .. } = &job.input
        {
            decode_frames(spec, frames);
        }
        return;
    }
    let mut buf = rest;
    let Ok(first) = pb::FramesMessage::decode_length_delimited(&mut buf) else {
        return;
    };
    let Some(frames_message::Message::Start(start)) = first.message else {
        return;
    };
    let Ok((_, _, spec)) = stream_start(start) else {
        return;
    };
    let mut n = 0;
    while !buf.is_empty() {
        let Ok(msg) = pb::FramesMessage::decode_length_delimited(&mut buf) else {
            return;
        };
        let Some(frames_message::Message::Frame(f)) = msg.message else {
            return;
        };
        n += 1;
        if check_frame_count(n, MAX_FRAMES, "frame").is_err() {
            return;
        }
        if let Ok(raw) = raw_frame(f, format!("frame[{}]", n - 1)) {
            let _ = decode_frame(&spec, &raw);
        }
    }
}

/// A 16-bit depth PNG. The size the request's intrinsics would name is taken from the
/// PNG's own IHDR (bytes 16..24) when it is within the server's pixel limit, so the
/// decoder gets past the size check; otherwise 64×48.
pub fn depth_png(data: &[u8]) {
    let be = |at: usize| {
        data.get(at..at + 4)
            .map(|b| u32::from_be_bytes(b.try_into().expect("4 bytes")) as usize)
    };
    let (w, h) = match (be(16), be(20)) {
        (Some(w), Some(h)) if w > 0 && h > 0 && w.saturating_mul(h) <= MAX_FRAME_PIXELS => (w, h),
        _ => (64, 48),
    };
    let _ = decode_png16(data, w, h);
}

/// The bytes of a `database.bin`. The metadata checksum is recomputed and written into
/// a copy first (when the header parses), as a fuzzer could never forge it; then the
/// file is decoded as [`crate::database::Database::open`] does, the k-NN tree is built,
/// and every level blob is decoded (their own checksums skipped for the same reason).
pub fn database(data: &[u8]) {
    let mut bytes = data.to_vec();
    if let Ok(h) = Header::decode(&bytes, bytes.len() as u64) {
        let section = |off: u64, len: u64| &data[off as usize..(off + len) as usize];
        let head: &[u8; HEADER_LEN] = data[..HEADER_LEN].try_into().expect("header checked");
        let sum = Header::compute_checksum(
            head,
            section(h.names_offset, h.names_len),
            section(h.embeddings_offset, h.embeddings_len()),
            section(h.index_offset, h.index_len()),
        );
        bytes[CHECKSUM_AT..CHECKSUM_AT + 8].copy_from_slice(&sum.to_le_bytes());
    }
    let Ok(bin) = decode_bin(&bytes) else {
        return;
    };
    let _ = build_tree(&bin.embeddings, bin.header.embedding_dim as usize);
    let layouts = bin.header.layouts();
    for row in &bin.index {
        for (r, layout) in row.iter().zip(layouts) {
            let range = (r.offset as usize)..(r.offset as usize).saturating_add(r.len as usize);
            if let Some(blob) = bytes.get(range) {
                let _ = format::decode_level(blob, layout, r.bricks);
            }
        }
    }
}

/// The fuzz targets by name, as `fuzz/` and `tests/fuzz_corpus.rs` call them.
pub const TARGETS: &[(&str, fn(&[u8]))] = &[
    ("sdf", sdf),
    ("ply", ply),
    ("obj", obj),
    ("off", off),
    ("stl", stl),
    ("request_json", request_json),
    ("grpc_request", grpc_request),
    ("depth_png", depth_png),
    ("database", database),
];
