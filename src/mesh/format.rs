//! The one mesh file format enum: what the readers take ([`crate::mesh::io`]: OBJ, PLY,
//! OFF, STL) and what the service and the CLI write (binary PLY, OBJ, GLB, USDZ).
//! Imports: `mesh`.

use std::path::Path;

use super::Mesh;

/// A mesh file format, read ([`MeshFormat::can_read`]), written
/// ([`MeshFormat::can_write`]) or both.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Wavefront OBJ (text), read and written (with normals).
    Obj,
    /// Stanford PLY: read ascii, binary little-endian or binary big-endian; written
    /// binary little-endian with normals. The default output format.
    #[default]
    Ply,
    /// Geomview / Princeton OFF (text), read only.
    Off,
    /// STL, ascii or binary, read only.
    Stl,
    /// glTF 2.0 binary, written only.
    Glb,
    /// USDZ (a zip-packed USD stage, for AR Quick Look and RealityKit), written only.
    Usdz,
}

impl MeshFormat {
    /// All formats.
    pub const ALL: [MeshFormat; 6] = [
        MeshFormat::Obj,
        MeshFormat::Ply,
        MeshFormat::Off,
        MeshFormat::Stl,
        MeshFormat::Glb,
        MeshFormat::Usdz,
    ];

    /// The formats the readers take, in the order a directory scan prefers them.
    pub const READABLE: [MeshFormat; 4] = [
        MeshFormat::Obj,
        MeshFormat::Ply,
        MeshFormat::Off,
        MeshFormat::Stl,
    ];

    /// The output formats (of the service and the CLI).
    pub const WRITABLE: [MeshFormat; 4] = [
        MeshFormat::Ply,
        MeshFormat::Obj,
        MeshFormat::Glb,
        MeshFormat::Usdz,
    ];

    /// Whether [`crate::mesh::io`] reads this format (all but GLB and USDZ).
    pub fn can_read(self) -> bool {
        !matches!(self, MeshFormat::Glb | MeshFormat::Usdz)
    }

    /// Whether [`MeshFormat::encode`] writes this format (PLY, OBJ, GLB, USDZ).
    pub fn can_write(self) -> bool {
        matches!(
            self,
            MeshFormat::Ply | MeshFormat::Obj | MeshFormat::Glb | MeshFormat::Usdz
        )
    }

    /// Parses a name or extension (`obj`, `ply`, `off`, `stl`, `glb`, `usdz`;
    /// case-insensitive, without the dot).
    pub fn from_name(name: &str) -> Option<Self> {
        MeshFormat::ALL
            .into_iter()
            .find(|f| name.eq_ignore_ascii_case(f.name()))
    }

    /// The format of a path, by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        path.extension()
            .and_then(|e| e.to_str())
            .and_then(Self::from_name)
    }

    /// The lower-case name, which is also the usual file extension (without the dot).
    pub fn name(self) -> &'static str {
        match self {
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
            MeshFormat::Off => "off",
            MeshFormat::Stl => "stl",
            MeshFormat::Glb => "glb",
            MeshFormat::Usdz => "usdz",
        }
    }

    /// The HTTP content type of a file in this format.
    pub fn content_type(self) -> &'static str {
        match self {
            MeshFormat::Ply | MeshFormat::Stl => "application/octet-stream",
            MeshFormat::Obj | MeshFormat::Off => "text/plain; charset=utf-8",
            MeshFormat::Glb => "model/gltf-binary",
            MeshFormat::Usdz => "model/vnd.usdz+zip",
        }
    }

    /// Encodes a mesh in this format.
    ///
    /// # Panics
    ///
    /// For OFF and STL, which are read only ([`MeshFormat::can_write`] is false); the
    /// service and the CLI accept only the output formats.
    pub fn encode(self, mesh: &Mesh) -> Vec<u8> {
        match self {
            MeshFormat::Ply => super::io::encode_ply_binary(mesh),
            MeshFormat::Obj => super::io::encode_obj(mesh),
            MeshFormat::Glb => super::io::glb::encode_glb(mesh),
            MeshFormat::Usdz => super::io::usdz::encode_usdz(mesh),
            MeshFormat::Off | MeshFormat::Stl => {
                panic!("{self} is read only: it cannot be written")
            }
        }
    }
}

/// The upper-case name (`OBJ`, `PLY`, …), as in the readers' error messages.
impl std::fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            MeshFormat::Obj => "OBJ",
            MeshFormat::Ply => "PLY",
            MeshFormat::Off => "OFF",
            MeshFormat::Stl => "STL",
            MeshFormat::Glb => "GLB",
            MeshFormat::Usdz => "USDZ",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_paths_and_encodings() {
        for f in MeshFormat::ALL {
            assert_eq!(MeshFormat::from_name(f.name()), Some(f));
            assert_eq!(
                MeshFormat::from_path(Path::new(&format!("a/b.{}", f.name()))),
                Some(f)
            );
            assert_eq!(f.can_read(), MeshFormat::READABLE.contains(&f));
            assert_eq!(f.can_write(), MeshFormat::WRITABLE.contains(&f));
        }
        assert_eq!(MeshFormat::from_name("GLB"), Some(MeshFormat::Glb));
        assert_eq!(MeshFormat::from_name("gltf"), None);
        assert_eq!(MeshFormat::from_path(Path::new("x")), None);
        let mesh = crate::shapes::generate("table", 3).unwrap();
        let ply = MeshFormat::Ply.encode(&mesh);
        assert!(ply.starts_with(b"ply\nformat binary_little_endian"));
        assert!(MeshFormat::Glb.encode(&mesh).starts_with(b"glTF"));
        assert!(MeshFormat::Usdz.encode(&mesh).starts_with(b"PK\x03\x04"));
        assert_eq!(MeshFormat::from_name("USDZ"), Some(MeshFormat::Usdz));
        assert!(!MeshFormat::Usdz.can_read() && MeshFormat::Usdz.can_write());
        let obj = String::from_utf8(MeshFormat::Obj.encode(&mesh)).unwrap();
        assert_eq!(
            obj.lines().filter(|l| l.starts_with("f ")).count(),
            mesh.triangles.len()
        );
    }
}
