//! Stanford PLY: the reader ([`parse_ply`]: ascii, binary little- or big-endian, through
//! `ply-rs-bw`) and the binary little-endian writer ([`encode_ply_binary`],
//! [`write_ply_binary_to`], [`write_ply_binary`]). Imports: `mesh`.

use std::io::{self, Write};
use std::path::Path;

use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult};

use super::{
    MeshFormat, MeshIoError, MeshParseError, check_before_writing, fan, finish, has_vertex_colors,
    has_vertex_normals,
};
use crate::mesh::Mesh;

/// A PLY vertex: position, optional normal and colour, from any scalar type.
#[derive(Default)]
struct Vertex {
    pub p: [f64; 3],
    pub n: [f64; 3],
    pub c: [f64; 3],
}

impl Vertex {
    fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "x" => &mut self.p[0],
            "y" => &mut self.p[1],
            "z" => &mut self.p[2],
            "nx" => &mut self.n[0],
            "ny" => &mut self.n[1],
            "nz" => &mut self.n[2],
            "red" => &mut self.c[0],
            "green" => &mut self.c[1],
            "blue" => &mut self.c[2],
            _ => return None,
        })
    }

    fn set(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        match self.slot(name) {
            Some(s) => {
                *s = v;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::Ignored,
        }
    }
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let v = match property {
            Property::Char(v) => f64::from(v),
            Property::UChar(v) => f64::from(v),
            Property::Short(v) => f64::from(v),
            Property::UShort(v) => f64::from(v),
            Property::Int(v) => f64::from(v),
            Property::UInt(v) => f64::from(v),
            Property::Float(v) => f64::from(v),
            Property::Double(v) => v,
            _ => {
                return if self.slot(name).is_some() {
                    PropertyAccessResult::UnsupportedType
                } else {
                    PropertyAccessResult::Ignored
                };
            }
        };
        self.set(name, v)
    }
    fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_double(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        self.set(name, v)
    }
}

/// A PLY face: its vertex index list, from any integer list type.
#[derive(Default)]
struct Face {
    pub indices: Vec<i64>,
}

fn is_index_list(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if !is_index_list(name) {
            return PropertyAccessResult::Ignored;
        }
        self.indices = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

/// An element this reader does not use (edges, materials, …): read and dropped.
struct Ignored;

impl PropertyAccess for Ignored {
    fn new() -> Self {
        Ignored
    }
}

/// Parses a PLY file (ascii, binary little-endian or binary big-endian): the `vertex`
/// element's `x`, `y`, `z` (any scalar type; `nx`, `ny`, `nz` kept as normals when all
/// three are present; `red`, `green`, `blue` kept as colours when all three are `uchar`)
/// and the `face` element's `vertex_indices` or `vertex_index` list
/// (any integer type; n-gons fanned). Other elements and properties are skipped.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh, MeshParseError> {
    use ply_rs_bw::parser::{Parser, Reader};
    use ply_rs_bw::ply::PropertyType;
    const F: MeshFormat = MeshFormat::Ply;
    let invalid = |message: String| MeshParseError::Syntax {
        format: F,
        line: None,
        message,
    };

    if !bytes.starts_with(b"ply") {
        return Err(invalid(
            "not a PLY file (it does not start with \"ply\")".into(),
        ));
    }
    let mut reader = Reader::new(bytes);
    let header = Parser::<Ignored>::new()
        .read_header(&mut reader)
        .map_err(|e| invalid(format!("bad header: {e}")))?;

    let vdef = header
        .elements
        .get("vertex")
        .ok_or_else(|| invalid("the header has no \"vertex\" element".into()))?;
    for axis in ["x", "y", "z"] {
        match vdef.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(invalid(format!(
                    "vertex property {axis:?} is a list, expected a number"
                )));
            }
            None => {
                return Err(invalid(format!(
                    "the vertex element has no {axis:?} property"
                )));
            }
        }
    }
    let has_normals = ["nx", "ny", "nz"].iter().all(|n| {
        matches!(
            vdef.properties.get(*n).map(|p| &p.data_type),
            Some(PropertyType::Scalar(_))
        )
    });
    let has_colors = ["red", "green", "blue"].iter().all(|n| {
        matches!(
            vdef.properties.get(*n).map(|p| &p.data_type),
            Some(PropertyType::Scalar(ply_rs_bw::ply::ScalarType::UChar))
        )
    });
    let fdef = header.elements.get("face").ok_or_else(|| {
        invalid("the header has no \"face\" element (a point cloud is not a mesh)".into())
    })?;
    let list = fdef
        .properties
        .get("vertex_indices")
        .or_else(|| fdef.properties.get("vertex_index"))
        .ok_or_else(|| invalid("the face element has no \"vertex_indices\" list".into()))?;
    if !matches!(list.data_type, PropertyType::List(..)) {
        return Err(invalid(format!(
            "face property {:?} is not a list",
            list.name
        )));
    }

    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for (name, def) in &header.elements {
        let read_err =
            |e: ply_rs_bw::parser::ParseError| invalid(format!("reading element {name:?}: {e}"));
        match name.as_str() {
            "vertex" => {
                vertices = Parser::<Vertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_err)?;
            }
            "face" => {
                faces = Parser::<Face>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_err)?;
            }
            _ => {
                Parser::<Ignored>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_err)?;
            }
        }
    }

    let nv = vertices.len();
    let mut positions = Vec::with_capacity(nv);
    for (k, v) in vertices.iter().enumerate() {
        let p = v.p.map(|c| c as f32);
        if p.iter().any(|c| !c.is_finite()) {
            return Err(MeshParseError::NonFinite {
                format: F,
                line: None,
                vertex: k,
            });
        }
        positions.push(p);
    }
    let normals = if has_normals {
        vertices.iter().map(|v| v.n.map(|c| c as f32)).collect()
    } else {
        Vec::new()
    };
    let colors: Vec<[u8; 3]> = if has_colors {
        vertices.iter().map(|v| v.c.map(|c| c as u8)).collect()
    } else {
        Vec::new()
    };
    drop(vertices);

    let mut triangles = Vec::with_capacity(faces.len());
    let mut poly = Vec::new();
    for (k, f) in faces.iter().enumerate() {
        if f.indices.len() < 3 {
            return Err(invalid(format!(
                "face {k} has {} vertices, needs at least 3",
                f.indices.len()
            )));
        }
        poly.clear();
        for &i in &f.indices {
            if i < 0 || i as u64 >= nv as u64 {
                return Err(MeshParseError::IndexOutOfRange {
                    format: F,
                    line: None,
                    index: i,
                    vertices: nv,
                });
            }
            poly.push(i as u32);
        }
        fan(&poly, &mut triangles);
    }
    let mut mesh = finish(F, positions, triangles, normals)?;
    mesh.colors = colors;
    Ok(mesh)
}

/// The mesh as a binary little-endian PLY: `float x y z` (then `float nx ny nz` when the
/// mesh has one normal per vertex, then `uchar red green blue` when it has one colour
/// per vertex), faces as `list uchar int vertex_indices`.
///
/// The mesh should pass [`Mesh::validate`]; [`write_ply_binary`] checks that.
pub fn encode_ply_binary(mesh: &Mesh) -> Vec<u8> {
    let per_vertex = if has_vertex_normals(mesh) { 24 } else { 12 }
        + if has_vertex_colors(mesh) { 3 } else { 0 };
    let mut out =
        Vec::with_capacity(256 + mesh.positions.len() * per_vertex + mesh.triangles.len() * 13);
    write_ply_binary_to(&mut out, mesh).expect("writing to a Vec cannot fail");
    out
}

/// Writes the mesh as a binary little-endian PLY (see [`encode_ply_binary`]) to any
/// writer (wrap files in a `BufWriter`).
pub fn write_ply_binary_to<W: Write>(writer: &mut W, mesh: &Mesh) -> io::Result<()> {
    let with_normals = has_vertex_normals(mesh);
    let with_colors = has_vertex_colors(mesh);
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment shapecomplete\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n",
        mesh.positions.len()
    );
    if with_normals {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if with_colors {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    header.push_str(&format!(
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.triangles.len()
    ));
    writer.write_all(header.as_bytes())?;
    let mut buf = Vec::with_capacity(64 * 1024);
    for (i, p) in mesh.positions.iter().enumerate() {
        for v in p {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        if with_normals {
            for v in &mesh.normals[i] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        if with_colors {
            buf.extend_from_slice(&mesh.colors[i]);
        }
        if buf.len() >= 60 * 1024 {
            writer.write_all(&buf)?;
            buf.clear();
        }
    }
    for t in &mesh.triangles {
        buf.push(3);
        for v in t {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        if buf.len() >= 60 * 1024 {
            writer.write_all(&buf)?;
            buf.clear();
        }
    }
    writer.write_all(&buf)?;
    writer.flush()
}

/// Writes the mesh as a binary little-endian PLY file. Fails on an invalid mesh or an
/// I/O error, naming the file.
pub fn write_ply_binary(path: impl AsRef<Path>, mesh: &Mesh) -> Result<(), MeshIoError> {
    let path = path.as_ref();
    check_before_writing(path, mesh)?;
    let io_err = |source| MeshIoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io_err)?;
    let mut w = io::BufWriter::new(file);
    write_ply_binary_to(&mut w, mesh).map_err(io_err)?;
    w.into_inner()
        .map_err(|e| io_err(e.into_error()))?
        .sync_all()
        .map_err(io_err)
}
