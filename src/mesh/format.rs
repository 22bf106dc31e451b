//! The mesh formats the service and the CLI write: binary PLY, OBJ and GLB.

use std::path::Path;

use super::Mesh;

/// An output mesh format.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Binary little-endian PLY with normals.
    #[default]
    Ply,
    /// Wavefront OBJ (text) with normals.
    Obj,
    /// glTF 2.0 binary.
    Glb,
}

impl MeshFormat {
    /// All formats.
    pub const ALL: [MeshFormat; 3] = [MeshFormat::Ply, MeshFormat::Obj, MeshFormat::Glb];

    /// Parses `ply`, `obj` or `glb` (case-insensitive).
    pub fn from_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "ply" => Some(MeshFormat::Ply),
            "obj" => Some(MeshFormat::Obj),
            "glb" => Some(MeshFormat::Glb),
            _ => None,
        }
    }

    /// The format of a path, by its extension.
    pub fn from_path(path: &Path) -> Option<Self> {
        path.extension()
            .and_then(|e| e.to_str())
            .and_then(Self::from_name)
    }

    /// The lower-case name (and file extension).
    pub fn name(self) -> &'static str {
        match self {
            MeshFormat::Ply => "ply",
            MeshFormat::Obj => "obj",
            MeshFormat::Glb => "glb",
        }
    }

    /// The HTTP content type of the encoded mesh.
    pub fn content_type(self) -> &'static str {
        match self {
            MeshFormat::Ply => "application/octet-stream",
            MeshFormat::Obj => "text/plain; charset=utf-8",
            MeshFormat::Glb => "model/gltf-binary",
        }
    }

    /// Encodes a mesh in this format.
    pub fn encode(self, mesh: &Mesh) -> Vec<u8> {
        match self {
            MeshFormat::Ply => super::io::encode_ply_binary(mesh),
            MeshFormat::Obj => super::io::encode_obj(mesh),
            MeshFormat::Glb => super::glb::encode_glb(mesh),
        }
    }
}

impl std::fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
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
        }
        assert_eq!(MeshFormat::from_name("STL"), None);
        assert_eq!(MeshFormat::from_path(Path::new("x")), None);
        let mesh = crate::shapes::generate("table", 3).unwrap();
        let ply = MeshFormat::Ply.encode(&mesh);
        assert!(ply.starts_with(b"ply\nformat binary_little_endian"));
        assert!(MeshFormat::Glb.encode(&mesh).starts_with(b"glTF"));
        let obj = String::from_utf8(MeshFormat::Obj.encode(&mesh)).unwrap();
        assert_eq!(
            obj.lines().filter(|l| l.starts_with("f ")).count(),
            mesh.triangles.len()
        );
    }
}
