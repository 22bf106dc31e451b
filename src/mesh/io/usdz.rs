//! USDZ output (`.usdz`): a USD stage with one mesh, packed the way the USDZ
//! specification (openusd.org, "Usdz File Format Specification") requires, for AR Quick
//! Look and RealityKit on iOS.
//!
//! The package is a zip archive written here: every entry STORED (no compression, no
//! encryption), each entry's data starting at a multiple of 64 bytes in the file (the
//! local header's extra field pads it, a `0x1986` block as USD's own writer does), fixed
//! timestamps (the same mesh gives the same bytes), a central directory and the end
//! record; CRC-32 from `crc32fast`. Its one entry, the package's root layer, is a text
//! layer `shapecomplete.usda`:
//!
//! - stage metadata `metersPerUnit = 1`, `upAxis = "Y"`, `defaultPrim = "shapecomplete"`;
//! - `/shapecomplete` (`Xform`, kind `component`) holding `mesh` (`Mesh`: `points`,
//!   `faceVertexCounts` (all 3), `faceVertexIndices`, `normals` with `vertex`
//!   interpolation when the mesh has one per vertex, `extent`, `subdivisionScheme =
//!   "none"`, the `MaterialBindingAPI` and its `material:binding`) and
//!   `materials/surface`, a `UsdPreviewSurface` material (AR Quick Look wants one);
//! - colour: a mesh with one colour per vertex (a capture with colour images) gets a
//!   `vertex` `primvars:displayColor` (linear RGB: the 8-bit sRGB colours through the
//!   sRGB curve, as USD's colour primvars are linear); a mesh without colours gets one
//!   neutral constant colour, the material's grey diffuse colour (0.7), as a
//!   `constant` `primvars:displayColor`. The material stays the grey
//!   `UsdPreviewSurface` either way: a primvar reader of `displayColor`
//!   (`UsdPrimvarReader_float3`) is outside the shaders ARKit accepts (UsdPreviewSurface,
//!   UsdUVTexture, UsdPrimvarReader_float2): readers of the primvar (Blender's USD
//!   importer makes it a colour attribute, `usd-core` reads it) get the colours, AR Quick
//!   Look shows the material.
//!
//! Conventions match the GLB writer ([`super::glb`]): coordinates as they are, triangles
//! as they are (counter-clockwise seen from outside, which is USD's default
//! `rightHanded` orientation, as in glTF). The stage says metres and y up: true for an
//! answer in the client's world (a request with a box or depth frames, metres, up +y);
//! an answer in the object frame (a TSDF without a box) is in 32³ voxels, so 32 units =
//! 32 m to a viewer, and a client world with another up axis keeps its own axes, as in
//! PLY, OBJ and GLB.

use std::fmt::Write;
use std::path::Path;

use super::{
    MeshIoError, has_vertex_colors, has_vertex_normals, srgb_to_linear, unit_normal, write_encoded,
};
use crate::mesh::Mesh;

/// The name of the package's root layer (its first and only entry).
pub const ROOT_LAYER: &str = "shapecomplete.usda";
/// The alignment of every entry's data in the package.
pub const ALIGNMENT: usize = 64;
/// The extra-field block id used for the alignment padding (as USD's zip writer does).
pub const PADDING_EXTRA_ID: u16 = 0x1986;
/// The neutral grey of the material and the constant display colour.
pub const NEUTRAL_GREY: f32 = 0.7;

const LOCAL_HEADER: u32 = 0x0403_4b50;
const CENTRAL_HEADER: u32 = 0x0201_4b50;
const END_RECORD: u32 = 0x0605_4b50;
/// MS-DOS date of 1980-01-01 (the zip epoch), time 00:00.
const DOS_DATE: u16 = (1 << 5) | 1;

/// Encodes the mesh as a USDZ package (see the module docs). A mesh without triangles
/// gives a valid stage with the `Xform` and the material but no `Mesh` prim.
///
/// The mesh should pass [`Mesh::validate`]; [`write_usdz`] checks that.
///
/// # Panics
///
/// When the layer is 4 GiB or larger (zip32 sizes; a mesh of ~100 million triangles,
/// far beyond what the pipeline makes).
pub fn encode_usdz(mesh: &Mesh) -> Vec<u8> {
    package(&[(ROOT_LAYER, stage_text(mesh).as_bytes())])
}

/// Writes the mesh as a `.usdz` file (see [`encode_usdz`]). Fails on an invalid mesh or
/// an I/O error, naming the file.
pub fn write_usdz(path: impl AsRef<Path>, mesh: &Mesh) -> Result<(), MeshIoError> {
    write_encoded(path.as_ref(), mesh, encode_usdz)
}

/// The root layer's text (`#usda 1.0`).
pub fn stage_text(mesh: &Mesh) -> String {
    let mut s = String::with_capacity(64 + mesh.positions.len() * 60 + mesh.triangles.len() * 40);
    s.push_str(concat!(
        "#usda 1.0\n(\n",
        "    defaultPrim = \"shapecomplete\"\n",
        "    doc = \"shapecomplete ",
        env!("CARGO_PKG_VERSION"),
        "\"\n",
        "    metersPerUnit = 1\n",
        "    upAxis = \"Y\"\n",
        ")\n\n",
        "def Xform \"shapecomplete\" (\n    kind = \"component\"\n)\n{\n",
    ));
    if !mesh.triangles.is_empty() && !mesh.positions.is_empty() {
        mesh_prim(&mut s, mesh);
    }
    let _ = write!(
        s,
        concat!(
            "    def Scope \"materials\"\n    {{\n",
            "        def Material \"surface\"\n        {{\n",
            "            token outputs:surface.connect = ",
            "</shapecomplete/materials/surface/preview.outputs:surface>\n\n",
            "            def Shader \"preview\"\n            {{\n",
            "                uniform token info:id = \"UsdPreviewSurface\"\n",
            "                color3f inputs:diffuseColor = ({g}, {g}, {g})\n",
            "                float inputs:metallic = 0\n",
            "                float inputs:roughness = 0.6\n",
            "                token outputs:surface\n",
            "            }}\n        }}\n    }}\n}}\n",
        ),
        g = NEUTRAL_GREY
    );
    s
}

fn mesh_prim(s: &mut String, mesh: &Mesh) {
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for a in 0..3 {
            min[a] = min[a].min(p[a]);
            max[a] = max[a].max(p[a]);
        }
    }
    s.push_str(
        "    def Mesh \"mesh\" (\n        prepend apiSchemas = [\"MaterialBindingAPI\"]\n    )\n    {\n",
    );
    s.push_str("        float3[] extent = [");
    vec3(s, min);
    s.push_str(", ");
    vec3(s, max);
    s.push_str("]\n        int[] faceVertexCounts = [");
    for i in 0..mesh.triangles.len() {
        s.push_str(if i == 0 { "3" } else { ", 3" });
    }
    s.push_str("]\n        int[] faceVertexIndices = [");
    for (i, t) in mesh.triangles.iter().enumerate() {
        let sep = if i == 0 { "" } else { ", " };
        let _ = write!(s, "{sep}{}, {}, {}", t[0], t[1], t[2]);
    }
    s.push_str("]\n        rel material:binding = </shapecomplete/materials/surface>\n");
    if has_vertex_normals(mesh) {
        s.push_str("        normal3f[] normals = [");
        vec3_list(s, mesh.normals.iter().map(|&n| unit_normal(n)));
        s.push_str("] (\n            interpolation = \"vertex\"\n        )\n");
    }
    s.push_str("        point3f[] points = [");
    vec3_list(s, mesh.positions.iter().copied());
    if has_vertex_colors(mesh) {
        s.push_str("]\n        color3f[] primvars:displayColor = [");
        vec3_list(s, mesh.colors.iter().map(|&c| srgb_to_linear(c)));
        s.push_str("] (\n            interpolation = \"vertex\"\n        )\n");
    } else {
        let _ = write!(
            s,
            concat!(
                "]\n        color3f[] primvars:displayColor = [({g}, {g}, {g})] (\n",
                "            interpolation = \"constant\"\n        )\n",
            ),
            g = NEUTRAL_GREY
        );
    }
    s.push_str("        uniform token subdivisionScheme = \"none\"\n    }\n\n");
}

/// `(x, y, z)` with the shortest decimal that reads back as the same f32.
fn vec3(s: &mut String, v: [f32; 3]) {
    let _ = write!(s, "({}, {}, {})", v[0], v[1], v[2]);
}

fn vec3_list(s: &mut String, items: impl Iterator<Item = [f32; 3]>) {
    for (i, v) in items.enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        vec3(s, v);
    }
}

/// A zip archive of `(name, data)` entries as USDZ wants it: STORED, each entry's data
/// 64-byte aligned (padded with an extra field in its local header), fixed timestamps.
///
/// # Panics
///
/// When an entry or the archive reaches 4 GiB, or there are 65,535 entries or more
/// (zip32).
pub fn package(entries: &[(&str, &[u8])]) -> Vec<u8> {
    let u32_of = |n: usize| u32::try_from(n).expect("a USDZ package is smaller than 4 GiB");
    let mut out = Vec::new();
    let mut central = Vec::new();
    for &(name, data) in entries {
        let offset = out.len();
        let base = offset + 30 + name.len();
        let extra = if base.is_multiple_of(ALIGNMENT) {
            0
        } else {
            4 + (ALIGNMENT - (base + 4) % ALIGNMENT) % ALIGNMENT
        };
        let crc = crc32fast::hash(data);
        let size = u32_of(data.len());
        // The fields both headers share: version needed (1.0, stored), flags, method
        // (stored), time, date, CRC-32, compressed and uncompressed sizes, name length.
        let mut common = Vec::with_capacity(24);
        common.extend_from_slice(&10u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&DOS_DATE.to_le_bytes());
        common.extend_from_slice(&crc.to_le_bytes());
        common.extend_from_slice(&size.to_le_bytes());
        common.extend_from_slice(&size.to_le_bytes());
        common.extend_from_slice(&(name.len() as u16).to_le_bytes());

        out.extend_from_slice(&LOCAL_HEADER.to_le_bytes());
        out.extend_from_slice(&common);
        out.extend_from_slice(&(extra as u16).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        if extra > 0 {
            out.extend_from_slice(&PADDING_EXTRA_ID.to_le_bytes());
            out.extend_from_slice(&((extra - 4) as u16).to_le_bytes());
            out.resize(out.len() + extra - 4, 0);
        }
        debug_assert_eq!(out.len() % ALIGNMENT, 0);
        out.extend_from_slice(data);

        central.extend_from_slice(&CENTRAL_HEADER.to_le_bytes());
        central.extend_from_slice(&10u16.to_le_bytes()); // version made by: 1.0, MS-DOS
        central.extend_from_slice(&common);
        central.extend_from_slice(&0u16.to_le_bytes()); // extra field length
        central.extend_from_slice(&0u16.to_le_bytes()); // comment length
        central.extend_from_slice(&0u16.to_le_bytes()); // disk number
        central.extend_from_slice(&0u16.to_le_bytes()); // internal attributes
        central.extend_from_slice(&0u32.to_le_bytes()); // external attributes
        central.extend_from_slice(&u32_of(offset).to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let count = u16::try_from(entries.len()).expect("fewer than 65,535 entries");
    let central_offset = u32_of(out.len());
    let central_size = u32_of(central.len());
    out.extend_from_slice(&central);
    out.extend_from_slice(&END_RECORD.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes()); // this disk
    out.extend_from_slice(&0u16.to_le_bytes()); // disk of the central directory
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&central_size.to_le_bytes());
    out.extend_from_slice(&central_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes()); // comment length
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u16_at(b: &[u8], o: usize) -> usize {
        u16::from_le_bytes(b[o..o + 2].try_into().unwrap()) as usize
    }

    fn u32_at(b: &[u8], o: usize) -> u32 {
        u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
    }

    /// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320) bit by bit: a reference
    /// apart from `crc32fast`.
    fn crc32_reference(data: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in data {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    /// Reads a package back through its end record and central directory, checking
    /// every rule of a USDZ package on the way; returns `(name, data)` in order.
    fn unpack(zip: &[u8]) -> Vec<(String, Vec<u8>)> {
        let end = zip.len() - 22;
        assert_eq!(u32_at(zip, end), END_RECORD);
        let count = u16_at(zip, end + 10);
        assert_eq!(u16_at(zip, end + 8), count);
        let size = u32_at(zip, end + 12) as usize;
        let mut c = u32_at(zip, end + 16) as usize;
        assert_eq!(
            c + size,
            end,
            "the central directory ends at the end record"
        );
        assert_eq!(u16_at(zip, end + 20), 0, "no comment");
        let mut out = Vec::new();
        let mut next_local = 0;
        for _ in 0..count {
            let c0 = c;
            assert_eq!(u32_at(zip, c), CENTRAL_HEADER);
            assert_eq!(
                u16_at(zip, c + 8),
                0,
                "no flags (no encryption, no data descriptor)"
            );
            assert_eq!(u16_at(zip, c + 10), 0, "stored");
            let crc = u32_at(zip, c + 16);
            let (csize, usize_) = (u32_at(zip, c + 20) as usize, u32_at(zip, c + 24) as usize);
            assert_eq!(csize, usize_, "stored: sizes equal");
            let n = u16_at(zip, c + 28);
            let (e, k) = (u16_at(zip, c + 30), u16_at(zip, c + 32));
            let local = u32_at(zip, c + 42) as usize;
            let name = String::from_utf8(zip[c + 46..c + 46 + n].to_vec()).unwrap();
            c += 46 + n + e + k;

            assert_eq!(local, next_local, "entries are contiguous");
            assert_eq!(u32_at(zip, local), LOCAL_HEADER);
            // Version needed, flags, method, time, date, CRC, sizes, name length.
            assert_eq!(zip[local + 4..local + 28], zip[c0 + 6..c0 + 30]);
            assert_eq!(u16_at(zip, local + 26), n);
            assert_eq!(&zip[local + 30..local + 30 + n], name.as_bytes());
            let extra = u16_at(zip, local + 28);
            let mut x = local + 30 + n;
            let data_at = x + extra;
            while x < data_at {
                // Extra fields are well-formed blocks (id, size, data) that fill it.
                assert_eq!(u16_at(zip, x), PADDING_EXTRA_ID as usize);
                let len = u16_at(zip, x + 2);
                assert!(zip[x + 4..x + 4 + len].iter().all(|&b| b == 0));
                x += 4 + len;
            }
            assert_eq!(x, data_at, "the extra blocks fill the extra field exactly");
            assert_eq!(data_at % ALIGNMENT, 0, "{name}: data at {data_at}");
            let data = zip[data_at..data_at + csize].to_vec();
            assert_eq!(crc, crc32_reference(&data), "{name}: CRC-32");
            next_local = data_at + csize;
            out.push((name, data));
        }
        assert_eq!(next_local, u32_at(zip, end + 16) as usize);
        assert_eq!(c, end);
        out
    }

    /// The writers' tetrahedron, with coordinates that have no short binary form.
    fn tetra() -> Mesh {
        let mut m = crate::mesh::io::test_tetra();
        m.positions[2][2] = 0.1;
        m.positions[3][2] = -4.25;
        m
    }

    #[test]
    fn reference_crc_is_the_zip_crc() {
        assert_eq!(crc32_reference(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn every_entry_is_stored_aligned_and_checksummed() {
        // Names and sizes that put the end of every local header (before padding) at
        // each remainder mod 64 once (entry i after the first at remainder i): no padding
        // at all, and gaps under the 4 bytes of an extra block's header.
        let datas: Vec<Vec<u8>> = (0..70u32)
            .map(|i| (0..29 + 64 * (i % 3)).map(|b| (b * 31 + i) as u8).collect())
            .collect();
        let names: Vec<String> = (0..70).map(|i| format!("{}.usda", "n".repeat(i))).collect();
        let entries: Vec<(&str, &[u8])> = names
            .iter()
            .zip(&datas)
            .map(|(n, d)| (n.as_str(), d.as_slice()))
            .collect();
        let zip = package(&entries);
        let back = unpack(&zip);
        assert_eq!(back.len(), entries.len());
        let mut paddings = std::collections::BTreeSet::new();
        for ((name, data), (n, d)) in back.iter().zip(&entries) {
            assert_eq!((name.as_str(), data.as_slice()), (*n, *d));
        }
        let mut at = 0;
        for (n, d) in &entries {
            let extra = u16_at(&zip, at + 28);
            paddings.insert(extra);
            at += 30 + n.len() + extra + d.len();
        }
        assert!(paddings.contains(&0), "{paddings:?}");
        assert!(paddings.iter().any(|&p| p > 64), "{paddings:?}");
    }

    #[test]
    fn a_coloured_mesh_has_a_display_color_per_vertex_read_by_the_material() {
        let mut m = tetra();
        m.colors = vec![[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128]];
        let text = stage_text(&m);
        let c = array(&text, "primvars:displayColor");
        assert_eq!(c.len(), 12, "one colour per vertex");
        let back: Vec<[u8; 3]> = c
            .chunks_exact(3)
            .map(|k| crate::mesh::io::linear_to_srgb([k[0], k[1], k[2]]))
            .collect();
        assert_eq!(back, m.colors);
        assert!((c[9] - 0.2158).abs() < 1e-3, "linear, not sRGB: {}", c[9]);
        let start = text.find("primvars:displayColor").unwrap();
        assert!(
            text[start..]
                .starts_with("primvars:displayColor = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (")
        );
        assert!(!text.contains("\"constant\""));
        // The shaders stay within ARKit's set: only the grey preview surface.
        assert_eq!(text.matches("def Shader").count(), 1);
        // Without colours: the constant grey.
        let plain = stage_text(&tetra());
        assert!(plain.contains("interpolation = \"constant\""));
    }

    /// The numbers of `name = [ ... ]` in the layer (the array's text between its
    /// brackets, tuples flattened).
    fn array(text: &str, name: &str) -> Vec<f32> {
        let start = text
            .find(&format!(" {name} = ["))
            .unwrap_or_else(|| panic!("{name}"));
        let rest = &text[start + name.len() + 5..];
        let end = rest.find(']').unwrap();
        rest[..end]
            .split(|c: char| c == ',' || c == '(' || c == ')' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .map(|t| t.parse::<f32>().unwrap_or_else(|_| panic!("{name}: {t:?}")))
            .collect()
    }

    #[test]
    fn the_layer_holds_the_mesh_and_its_material() {
        let mut m = tetra();
        m.compute_normals();
        m.normals[1] = [0.0, 0.0, 3.0]; // written normalised
        let zip = encode_usdz(&m);
        let entries = unpack(&zip);
        assert_eq!(entries.len(), 1);
        assert_eq!(
            entries[0].0, ROOT_LAYER,
            "the root layer is the first entry"
        );
        let text = String::from_utf8(entries[0].1.clone()).unwrap();
        assert_eq!(text, stage_text(&m));
        assert!(text.starts_with("#usda 1.0\n("));
        for line in [
            "    defaultPrim = \"shapecomplete\"",
            "    metersPerUnit = 1",
            "    upAxis = \"Y\"",
            "def Xform \"shapecomplete\" (",
            "    def Mesh \"mesh\" (",
            "        prepend apiSchemas = [\"MaterialBindingAPI\"]",
            "        rel material:binding = </shapecomplete/materials/surface>",
            "        def Material \"surface\"",
            "                uniform token info:id = \"UsdPreviewSurface\"",
            "            interpolation = \"vertex\"",
            "            interpolation = \"constant\"",
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "missing {line:?} in\n{text}"
            );
        }
        let depth = text.chars().try_fold(0i32, |d, c| {
            let d = d + match c {
                '{' | '[' | '(' => 1,
                '}' | ']' | ')' => -1,
                _ => 0,
            };
            (d >= 0).then_some(d)
        });
        assert_eq!(depth, Some(0), "brackets balance");

        let points = array(&text, "points");
        let expect: Vec<f32> = m.positions.iter().flatten().copied().collect();
        assert_eq!(points, expect, "points read back exactly");
        let counts = array(&text, "faceVertexCounts");
        assert_eq!(counts, vec![3.0; 4]);
        let idx = array(&text, "faceVertexIndices");
        let expect: Vec<f32> = m.triangles.iter().flatten().map(|&v| v as f32).collect();
        assert_eq!(
            idx, expect,
            "triangles as they are (counter-clockwise, rightHanded)"
        );
        let normals = array(&text, "normals");
        assert_eq!(normals.len(), 12);
        assert_eq!(&normals[3..6], &[0.0, 0.0, 1.0]);
        for n in normals.chunks(3) {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-5, "{n:?}");
        }
        let extent = array(&text, "extent");
        assert_eq!(extent, vec![0.0, 0.0, -4.25, 2.0, 3.0, 0.1]);
        assert_eq!(encode_usdz(&m), zip, "deterministic");
    }

    #[test]
    fn without_normals_or_triangles() {
        let text = stage_text(&tetra());
        assert!(!text.contains("normals"));
        assert_eq!(array(&text, "points").len(), 12);
        let empty = encode_usdz(&Mesh::new());
        let entries = unpack(&empty);
        let text = String::from_utf8(entries[0].1.clone()).unwrap();
        assert!(!text.contains("def Mesh"), "{text}");
        assert!(text.contains("def Material \"surface\""));
        assert!(text.contains("defaultPrim = \"shapecomplete\""));
    }

    #[test]
    fn write_usdz_refuses_invalid_meshes() {
        crate::mesh::io::check_writer(|p, m| write_usdz(p, m), encode_usdz, "usdz");
    }
}
