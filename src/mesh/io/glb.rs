//! Binary glTF 2.0 (`.glb`) output: one mesh, one node, one scene.
//!
//! Layout (glTF 2.0 §4.4): a 12-byte header (`glTF`, version 2, total length), a JSON
//! chunk padded with spaces to 4 bytes, and a BIN chunk padded with zeros. The BIN
//! chunk holds, in this order, the positions (`VEC3` float, with `min`/`max`), the
//! normals when the mesh has one per vertex (`VEC3` float, normalised), the colours
//! when it has one per vertex (`COLOR_0`, `VEC3` float, linear RGB as glTF wants it:
//! the 8-bit sRGB colours through the sRGB curve), and the triangle indices (`SCALAR`
//! `u32`). Coordinates are written as they are (the object
//! frame is y up, like glTF).

use std::path::Path;

use serde_json::json;

use super::{
    MeshIoError, has_vertex_colors, has_vertex_normals, srgb_to_linear, unit_normal, write_encoded,
};
use crate::mesh::Mesh;

/// `glTF` in little-endian.
pub const GLB_MAGIC: u32 = 0x4654_6C67;
/// The JSON chunk type (`JSON`).
pub const CHUNK_JSON: u32 = 0x4E4F_534A;
/// The binary chunk type (`BIN\0`).
pub const CHUNK_BIN: u32 = 0x004E_4942;

const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const TRIANGLES: u32 = 4;

/// Encodes the mesh as a binary glTF 2.0 file. A mesh without triangles gives a valid
/// file with an empty node and no mesh (glTF forbids empty accessors).
///
/// The mesh should pass [`Mesh::validate`] (finite positions, indices in range);
/// [`write_glb`] checks that.
pub fn encode_glb(mesh: &Mesh) -> Vec<u8> {
    let (json, bin) = if mesh.triangles.is_empty() || mesh.positions.is_empty() {
        (empty_document(), Vec::new())
    } else {
        mesh_document(mesh)
    };
    let mut json_bytes = serde_json::to_vec(&json).expect("a serde_json::Value always serialises");
    pad_to_4(&mut json_bytes, b' ');
    let mut bin = bin;
    pad_to_4(&mut bin, 0);

    let bin_chunk = if bin.is_empty() { 0 } else { 8 + bin.len() };
    let total = 12 + 8 + json_bytes.len() + bin_chunk;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&GLB_MAGIC.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&json_bytes);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&bin);
    }
    debug_assert_eq!(out.len(), total);
    out
}

/// Writes the mesh as a `.glb` file (see [`encode_glb`]). Fails on an invalid mesh or an
/// I/O error, naming the file.
pub fn write_glb(path: impl AsRef<Path>, mesh: &Mesh) -> Result<(), MeshIoError> {
    write_encoded(path.as_ref(), mesh, encode_glb)
}

fn pad_to_4(v: &mut Vec<u8>, with: u8) {
    while !v.len().is_multiple_of(4) {
        v.push(with);
    }
}

fn asset() -> serde_json::Value {
    json!({ "version": "2.0", "generator": concat!("shapecomplete ", env!("CARGO_PKG_VERSION")) })
}

fn empty_document() -> serde_json::Value {
    json!({
        "asset": asset(),
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "name": "shapecomplete" }],
    })
}

fn mesh_document(mesh: &Mesh) -> (serde_json::Value, Vec<u8>) {
    let n = mesh.positions.len();
    let with_normals = has_vertex_normals(mesh);
    let mut bin =
        Vec::with_capacity(n * if with_normals { 24 } else { 12 } + mesh.triangles.len() * 12);

    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for a in 0..3 {
            min[a] = min[a].min(p[a]);
            max[a] = max[a].max(p[a]);
            bin.extend_from_slice(&p[a].to_le_bytes());
        }
    }
    let pos_len = bin.len();

    let mut views = vec![
        json!({ "buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": ARRAY_BUFFER }),
    ];
    let mut accessors = vec![json!({
        "bufferView": 0, "componentType": FLOAT, "count": n, "type": "VEC3",
        "min": min, "max": max,
    })];
    let mut attributes = serde_json::Map::new();
    attributes.insert("POSITION".into(), json!(0));

    if with_normals {
        let start = bin.len();
        for m in &mesh.normals {
            for v in unit_normal(*m) {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        views.push(json!({ "buffer": 0, "byteOffset": start, "byteLength": bin.len() - start, "target": ARRAY_BUFFER }));
        accessors
            .push(json!({ "bufferView": 1, "componentType": FLOAT, "count": n, "type": "VEC3" }));
        attributes.insert("NORMAL".into(), json!(1));
    }
    if has_vertex_colors(mesh) {
        let start = bin.len();
        for c in &mesh.colors {
            for v in srgb_to_linear(*c) {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        let view = views.len();
        views.push(json!({ "buffer": 0, "byteOffset": start, "byteLength": bin.len() - start, "target": ARRAY_BUFFER }));
        attributes.insert("COLOR_0".into(), json!(accessors.len()));
        accessors.push(
            json!({ "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC3" }),
        );
    }

    let start = bin.len();
    for t in &mesh.triangles {
        for v in t {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    let index_view = views.len();
    views.push(json!({
        "buffer": 0, "byteOffset": start, "byteLength": bin.len() - start, "target": ELEMENT_ARRAY_BUFFER,
    }));
    let index_accessor = accessors.len();
    accessors.push(json!({
        "bufferView": index_view, "componentType": UNSIGNED_INT,
        "count": mesh.triangles.len() * 3, "type": "SCALAR",
    }));

    let doc = json!({
        "asset": asset(),
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "shapecomplete" }],
        "meshes": [{ "primitives": [{ "attributes": attributes, "indices": index_accessor, "mode": TRIANGLES }] }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": accessors,
    });
    (doc, bin)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u32_at(b: &[u8], o: usize) -> u32 {
        u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
    }

    /// Splits a GLB into (JSON, BIN), checking the header and chunk framing.
    fn split(glb: &[u8]) -> (serde_json::Value, Vec<u8>) {
        assert_eq!(u32_at(glb, 0), GLB_MAGIC);
        assert_eq!(u32_at(glb, 4), 2);
        assert_eq!(u32_at(glb, 8) as usize, glb.len());
        assert_eq!(glb.len() % 4, 0);
        let jlen = u32_at(glb, 12) as usize;
        assert_eq!(jlen % 4, 0);
        assert_eq!(u32_at(glb, 16), CHUNK_JSON);
        let jbytes = &glb[20..20 + jlen];
        let text = std::str::from_utf8(jbytes).unwrap();
        // Padding is spaces, fewer than 4 of them, after a complete JSON document.
        let end = text.trim_end_matches(' ').len();
        assert!(jlen - end < 4);
        let json: serde_json::Value = serde_json::from_str(&text[..end]).unwrap();
        let rest = &glb[20 + jlen..];
        if rest.is_empty() {
            return (json, Vec::new());
        }
        let blen = u32_at(rest, 0) as usize;
        assert_eq!(blen % 4, 0);
        assert_eq!(u32_at(rest, 4), CHUNK_BIN);
        assert_eq!(rest.len(), 8 + blen, "BIN is the last chunk");
        let bin = rest[8..].to_vec();
        let used = json["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
        assert!(used <= blen && blen - used < 4);
        assert!(bin[used..].iter().all(|&b| b == 0), "BIN padding is zeros");
        (json, bin)
    }

    use crate::mesh::io::{check_writer, test_tetra as tetra};

    fn f32s(b: &[u8]) -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    #[test]
    fn glb_without_normals_has_position_min_max_and_indices() {
        let m = tetra();
        let glb = encode_glb(&m);
        let (json, bin) = split(&glb);
        assert_eq!(json["asset"]["version"], "2.0");
        assert_eq!(
            json["buffers"][0]["byteLength"].as_u64().unwrap() as usize,
            4 * 12 + 12 * 4
        );
        assert!(bin.len() >= 4 * 12 + 12 * 4 && bin.len() < 4 * 12 + 12 * 4 + 4);
        let prim = &json["meshes"][0]["primitives"][0];
        assert!(prim["attributes"].get("NORMAL").is_none());
        let pos = &json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize];
        assert_eq!(pos["count"], 4);
        assert_eq!(pos["componentType"], 5126);
        assert_eq!(pos["type"], "VEC3");
        assert_eq!(pos["min"], json!([0.0, 0.0, -4.0]));
        assert_eq!(pos["max"], json!([2.0, 3.0, 0.0]));
        let idx = &json["accessors"][prim["indices"].as_u64().unwrap() as usize];
        assert_eq!(idx["count"], 12);
        assert_eq!(idx["componentType"], 5125);
        // Read the data back through the buffer views.
        let view = |a: &serde_json::Value| {
            let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
            let o = v["byteOffset"].as_u64().unwrap() as usize;
            let l = v["byteLength"].as_u64().unwrap() as usize;
            assert_eq!(o % 4, 0);
            bin[o..o + l].to_vec()
        };
        let p = f32s(&view(pos));
        assert_eq!(p.len(), 12);
        assert_eq!(&p[9..12], &[0.0, 0.0, -4.0]);
        let i: Vec<u32> = view(idx)
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(i, vec![0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]);
        assert_eq!(json["nodes"][0]["mesh"], 0);
        assert_eq!(
            json["scenes"][json["scene"].as_u64().unwrap() as usize]["nodes"],
            json!([0])
        );
    }

    #[test]
    fn glb_with_normals_stores_unit_normals() {
        let mut m = tetra();
        m.compute_normals();
        m.normals[0] = [0.0, 0.0, 5.0]; // not unit: must be normalised on output
        let (json, bin) = split(&encode_glb(&m));
        let prim = &json["meshes"][0]["primitives"][0];
        let acc = &json["accessors"][prim["attributes"]["NORMAL"].as_u64().unwrap() as usize];
        assert_eq!(acc["count"], 4);
        let v = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let o = v["byteOffset"].as_u64().unwrap() as usize;
        let l = v["byteLength"].as_u64().unwrap() as usize;
        assert_eq!((o, l), (48, 48));
        let n = f32s(&bin[o..o + l]);
        assert_eq!(&n[0..3], &[0.0, 0.0, 1.0]);
        for k in 0..4 {
            let len = (n[3 * k].powi(2) + n[3 * k + 1].powi(2) + n[3 * k + 2].powi(2)).sqrt();
            assert!((len - 1.0).abs() < 1e-5);
        }
        let idx = &json["accessors"][prim["indices"].as_u64().unwrap() as usize];
        let iv = &json["bufferViews"][idx["bufferView"].as_u64().unwrap() as usize];
        assert_eq!(iv["byteOffset"], 96);
        assert_eq!(iv["target"], 34963);
    }

    #[test]
    fn empty_mesh_gives_a_valid_file_without_a_mesh() {
        let (json, bin) = split(&encode_glb(&Mesh::new()));
        assert!(bin.is_empty());
        assert!(json.get("meshes").is_none());
        assert!(json.get("buffers").is_none());
        assert_eq!(json["scenes"][0]["nodes"], json!([0]));
    }

    #[test]
    fn glb_with_colors_has_color_0_in_linear_rgb() {
        let mut m = tetra();
        m.colors = vec![[255, 0, 0], [0, 128, 0], [10, 20, 250], [200, 200, 200]];
        let (json, bin) = split(&encode_glb(&m));
        let prim = &json["meshes"][0]["primitives"][0];
        let acc = &json["accessors"][prim["attributes"]["COLOR_0"].as_u64().unwrap() as usize];
        assert_eq!(acc["count"], 4);
        assert_eq!(acc["type"], "VEC3");
        assert_eq!(acc["componentType"], FLOAT);
        let v = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let o = v["byteOffset"].as_u64().unwrap() as usize;
        let l = v["byteLength"].as_u64().unwrap() as usize;
        assert_eq!((o % 4, l), (0, 48));
        let c = f32s(&bin[o..o + l]);
        assert!(c.iter().all(|v| (0.0..=1.0).contains(v)));
        // sRGB 128 is linear 0.2158.
        assert!((c[4] - 0.2158).abs() < 1e-3, "{}", c[4]);
        let back: Vec<[u8; 3]> = c
            .chunks_exact(3)
            .map(|k| crate::mesh::io::linear_to_srgb([k[0], k[1], k[2]]))
            .collect();
        assert_eq!(back, m.colors);
        // The indices still come last and a mesh without colours has no COLOR_0.
        let idx = &json["accessors"][prim["indices"].as_u64().unwrap() as usize];
        assert_eq!(
            json["bufferViews"][idx["bufferView"].as_u64().unwrap() as usize]["byteOffset"],
            96
        );
        let (plain, _) = split(&encode_glb(&tetra()));
        assert!(
            plain["meshes"][0]["primitives"][0]["attributes"]
                .get("COLOR_0")
                .is_none()
        );
    }

    #[test]
    fn write_glb_refuses_invalid_meshes() {
        check_writer(|p, m| write_glb(p, m), encode_glb, "glb");
    }
}
