//! Tests of the mesh readers and writers: each format's syntax and corner cases,
//! round trips through the writers, and garbage that must never make a reader panic.

use super::*;
use crate::rng::Rng;

fn approx(a: [f32; 3], b: [f32; 3]) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6)
}

// ----- OBJ -----

#[test]
fn obj_polygons_negative_indices_objects_and_continuations() {
    let text = "# a comment\r\n\
        mtllib x.mtl\r\n\
        o first\r\n\
        v 0 0 0\r\n\
        v 1 0 0 # trailing comment\r\n\
        v 1 1 0\r\n\
        v 0 1 0\r\n\
        vt 0 0\r\n\
        f 1/1 2/1 3/1 4/1\r\n\
        o second\r\n\
        g part\r\n\
        v 0 0 2.5\r\n\
        v 1 0 2.5\r\n\
        v 0 1 \\\r\n\
        2.5\r\n\
        usemtl red\r\n\
        f -3 -2 -1\r\n\
        l 1 2\r\n\
        p 3\r\n";
    let m = parse_obj(text.as_bytes()).unwrap();
    assert_eq!(m.vertex_count(), 7);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6]]);
    assert!(approx(m.positions[6], [0.0, 1.0, 2.5]));
    assert!(m.normals.is_empty());
}

#[test]
fn obj_normals_are_kept_when_every_corner_has_one() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3/5/2\n";
    let m = parse_obj(text.as_bytes()).unwrap();
    assert_eq!(
        m.normals,
        vec![[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
    );
    let partial = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2 3\n";
    assert!(parse_obj(partial.as_bytes()).unwrap().normals.is_empty());
}

#[test]
fn obj_errors_say_what_and_where() {
    let err = |t: &str| parse_obj(t.as_bytes()).unwrap_err();
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n");
    assert!(
        matches!(
            e,
            MeshParseError::IndexOutOfRange {
                line: Some(5),
                index: 9,
                vertices: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("line 5"), "{e}");
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999\n");
    assert!(
        matches!(
            e,
            MeshParseError::IndexOutOfRange {
                line: Some(4),
                index: 99999999999,
                ..
            }
        ),
        "{e}"
    );
    let e = err("v 0 0 0\nv 1 0 0\nf -1 -2 -3\n");
    assert!(
        matches!(
            e,
            MeshParseError::IndexOutOfRange {
                line: Some(3),
                index: -3,
                ..
            }
        ),
        "{e}"
    );
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
    assert!(
        e.to_string().contains("line 4") && e.to_string().contains("index 0"),
        "{e}"
    );
    let e = err("v 0 0 0\nv 1 zero 0\n");
    assert!(
        e.to_string().contains("line 2") && e.to_string().contains("\"zero\""),
        "{e}"
    );
    let e = err("v 0 0 0\nv 1 0\n");
    assert!(e.to_string().contains("line 2"), "{e}");
    let e = err("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(
        matches!(
            e,
            MeshParseError::NonFinite {
                line: Some(2),
                vertex: 1,
                ..
            }
        ),
        "{e}"
    );
    let e = err("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(matches!(e, MeshParseError::NonFinite { .. }), "{e}");
    let e = err("v 0 0 0\nv 1 0 0\nf 1 2\n");
    assert!(e.to_string().contains("at least 3"), "{e}");
    let e = err("v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n");
    assert!(matches!(e, MeshParseError::NoTriangles { .. }), "{e}");
    assert!(matches!(err(""), MeshParseError::NoTriangles { .. }));
    let e = err("v 0 0 0\nf 1/2/3/4 1 1\n");
    assert!(e.to_string().contains("line 2"), "{e}");
}

// ----- PLY -----

const PLY_ASCII: &str = "ply\n\
    format ascii 1.0\n\
    comment made by hand\n\
    element vertex 5\n\
    property float x\n\
    property double y\n\
    property float z\n\
    property uchar red\n\
    element face 2\n\
    property list uchar uint vertex_indices\n\
    property int flags\n\
    element edge 1\n\
    property int vertex1\n\
    property int vertex2\n\
    end_header\n\
    0 0 0 255\n\
    1 0 0 0\n\
    1 1 0.5 0\n\
    0 1 0.25 0\n\
    0.5 0.5 3 0\n\
    4 0 1 2 3 7\n\
    3 0 1 4 0\n\
    0 1\n";

#[test]
fn ply_ascii_with_extra_properties_and_elements() {
    let m = parse_ply(PLY_ASCII.as_bytes()).unwrap();
    assert_eq!(m.vertex_count(), 5);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
    assert!(approx(m.positions[3], [0.0, 1.0, 0.25]));
    assert!(approx(m.positions[4], [0.5, 0.5, 3.0]));
    assert!(m.normals.is_empty());
}

/// A binary PLY built by hand: 4 double vertices with normals, a quad as
/// `list <count> <index> <name>`.
fn binary_ply(big_endian: bool, count_ty: &str, index_ty: &str, name: &str) -> Vec<u8> {
    let format = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = format!(
        "ply\nformat {format} 1.0\nelement vertex 4\nproperty double x\nproperty double y\n\
         property double z\nproperty float nx\nproperty float ny\nproperty float nz\n\
         element face 1\nproperty list {count_ty} {index_ty} {name}\nend_header\n"
    )
    .into_bytes();
    let pts = [
        [0.0f64, 0.0, 1.5],
        [2.0, 0.0, 1.5],
        [2.0, 3.0, 1.5],
        [0.0, 3.0, 1.5],
    ];
    for p in pts {
        for v in p {
            b.extend_from_slice(&if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        }
        for v in [0.0f32, 0.0, 1.0] {
            b.extend_from_slice(&if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        }
    }
    let int = |v: u32, ty: &str| -> Vec<u8> {
        let (le, be): (Vec<u8>, Vec<u8>) = match ty {
            "uchar" | "char" => (vec![v as u8], vec![v as u8]),
            "ushort" | "short" => (
                (v as u16).to_le_bytes().to_vec(),
                (v as u16).to_be_bytes().to_vec(),
            ),
            _ => (v.to_le_bytes().to_vec(), v.to_be_bytes().to_vec()),
        };
        if big_endian { be } else { le }
    };
    b.extend(int(4, count_ty));
    for i in [0, 1, 2, 3] {
        b.extend(int(i, index_ty));
    }
    b
}

#[test]
fn ply_binary_both_endiannesses_any_int_types() {
    for (be, ct, it, name) in [
        (false, "uchar", "int", "vertex_indices"),
        (true, "uchar", "int", "vertex_indices"),
        (false, "int", "uint", "vertex_index"),
        (true, "ushort", "short", "vertex_index"),
        (false, "uchar", "uchar", "vertex_indices"),
    ] {
        let m = parse_ply(&binary_ply(be, ct, it, name))
            .unwrap_or_else(|e| panic!("{be} {ct} {it}: {e}"));
        assert_eq!(m.vertex_count(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[2], [2.0, 3.0, 1.5]);
        assert_eq!(m.normals, vec![[0.0, 0.0, 1.0]; 4]);
    }
}

#[test]
fn ply_errors() {
    let err = |b: &[u8]| parse_ply(b).unwrap_err().to_string();
    let points = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                  property float z\nend_header\n0 0 0\n";
    assert!(err(points.as_bytes()).contains("no \"face\" element"));
    let no_z = PLY_ASCII.replace("property float z\n", "");
    assert!(err(no_z.as_bytes()).contains("\"z\""));
    let bad_index = PLY_ASCII.replace("3 0 1 4 0", "3 0 1 5 0");
    let e = parse_ply(bad_index.as_bytes()).unwrap_err();
    assert!(
        matches!(
            e,
            MeshParseError::IndexOutOfRange {
                index: 5,
                vertices: 5,
                ..
            }
        ),
        "{e}"
    );
    let short = PLY_ASCII.replace("0.5 0.5 3 0\n", "");
    assert!(err(short.as_bytes()).starts_with("PLY"));
    let nan = PLY_ASCII.replace("0.5 0.5 3 0", "0.5 nan 3 0");
    assert!(
        err(nan.as_bytes()).contains("Line 20"),
        "ascii NaN is a syntax error"
    );
    let mut nan = binary_ply(false, "uchar", "int", "vertex_indices");
    let body = nan.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let second_vertex_z = body + 36 + 16;
    nan[second_vertex_z..second_vertex_z + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = parse_ply(&nan).unwrap_err();
    assert!(
        matches!(e, MeshParseError::NonFinite { vertex: 1, .. }),
        "{e}"
    );
    assert!(err(b"plyx").contains("PLY"));
    assert!(err(b"not a ply").contains("does not start with"));
    let bin = binary_ply(false, "uchar", "int", "vertex_indices");
    for cut in [bin.len() - 1, bin.len() - 5, bin.len() / 2, 200] {
        assert!(parse_ply(&bin[..cut]).is_err(), "cut at {cut}");
    }
    let huge = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n\
                property float y\nproperty float z\nelement face 4000000000\n\
                property list uchar int vertex_indices\nend_header\n\x00\x00";
    assert!(parse_ply(huge.as_bytes()).is_err());
}

// ----- OFF -----

#[test]
fn off_variants() {
    let text = "OFF\n# a cube corner\n\n4 2 0\n0 0 0\n1 0 0 # c\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n3 0 1 3\n";
    let m = parse_off(text.as_bytes()).unwrap();
    assert_eq!(m.vertex_count(), 4);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]);
    assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
    // No keyword, counts on the first line.
    let m = parse_off(b"3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    // ModelNet's glued header, CRLF, colours on vertices.
    let m = parse_off(b"OFF3 1 0\r\n0 0 0 1 1 1\r\n1 0 0 1 1 1\r\n0 -1.5e1 0 1 1 1\r\n3 2 1 0\r\n")
        .unwrap();
    assert_eq!(m.triangles, vec![[2, 1, 0]]);
    assert_eq!(m.positions[2], [0.0, -15.0, 0.0]);
    assert!(m.normals.is_empty());
    // Keyword and counts on one line; normals from NOFF.
    let m = parse_off(b"NOFF 3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n").unwrap();
    assert_eq!(m.normals, vec![[0.0, 0.0, 1.0]; 3]);
    let m =
        parse_off(b"COFF\n3 1 0\n0 0 0 9 9 9 9\n1 0 0 9 9 9 9\n0 1 0 9 9 9 9\n3 0 1 2\n").unwrap();
    assert!(m.normals.is_empty());
}

#[test]
fn off_errors() {
    let err = |t: &str| parse_off(t.as_bytes()).unwrap_err();
    let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
    assert!(
        matches!(
            e,
            MeshParseError::IndexOutOfRange {
                line: Some(6),
                index: 3,
                vertices: 3,
                ..
            }
        ),
        "{e}"
    );
    let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n");
    assert!(e.to_string().contains("after 2 of 3 vertices"), "{e}");
    let e = err("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    assert!(e.to_string().contains("after 1 of 2 faces"), "{e}");
    let e = err("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n");
    assert!(e.to_string().contains("line 4"), "{e}");
    let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
    assert!(
        e.to_string().contains("line 6") && e.to_string().contains("lists 3"),
        "{e}"
    );
    assert!(err("4OFF\n1 0 0\n0 0 0 0\n").to_string().contains("3D"));
    assert!(err("OFF BINARY\n").to_string().contains("binary"));
    assert!(err("hello\n").to_string().contains("OFF keyword"));
    assert!(matches!(
        err("OFF\n0 0 0\n"),
        MeshParseError::NoTriangles { .. }
    ));
    assert!(err("OFF\n").to_string().contains("counts"));
    assert!(err("").to_string().contains("empty"));
    let e = err("OFF\n4000000000 4000000000 0\n0 0 0\n");
    assert!(e.to_string().contains("vertices"), "{e}");
    let e = err("OFF\n3 1 0\n0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n");
    assert!(
        matches!(
            e,
            MeshParseError::NonFinite {
                line: Some(5),
                vertex: 2,
                ..
            }
        ),
        "{e}"
    );
}

// ----- STL -----

const STL_ASCII: &str = "solid square\n\
      facet normal 0 0 1\n\
        outer loop\n\
          vertex 0 0 0\n\
          vertex 1 0 0\n\
          vertex 1 1 0\n\
        endloop\n\
      endfacet\n\
      facet normal 0 0 1\n\
        outer loop\n\
          vertex 0 0 0\n\
          vertex 1 1 0\n\
          vertex 0 1 -0\n\
        endloop\n\
      endfacet\n\
    endsolid square\n\
    solid second\n\
      facet normal 0 0 0\n\
        outer loop\n\
          vertex 0 0 0\n\
          vertex 1 0 0\n\
          vertex 0 0 1e1\n\
        endloop\n\
      endfacet\n\
    endsolid second\n";

fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b[..header.len()].copy_from_slice(header);
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for p in t {
            for v in p {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

#[test]
fn stl_ascii_welds_and_merges_solids() {
    let m = parse_stl(STL_ASCII.as_bytes()).unwrap();
    assert_eq!(m.triangle_count(), 3);
    assert_eq!(m.vertex_count(), 5, "shared corners welded (0 and -0 too)");
    assert_eq!(m.triangles[0], [0, 1, 2]);
    assert_eq!(m.triangles[1], [0, 2, 3]);
    assert_eq!(m.positions[4], [0.0, 0.0, 10.0]);
}

#[test]
fn stl_binary_also_with_a_solid_header() {
    let tris = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.5]],
    ];
    for header in [&b"binary stl"[..], &b"solid but actually binary"[..]] {
        let b = binary_stl(header, &tris);
        let m = parse_stl(&b).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[3], [0.0, 1.0, 0.5]);
        // Truncated binary files are errors, with the sizes in the message.
        for cut in [b.len() - 1, b.len() - 50, 100, 84, 83, 10] {
            let e = parse_stl(&b[..cut]).unwrap_err().to_string();
            assert!(e.starts_with("STL"), "{e}");
        }
    }
    let e = parse_stl(&binary_stl(b"x", &tris)[..120])
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 triangles") && e.contains("120 bytes"), "{e}");
    // Trailing bytes after a binary body are tolerated.
    let mut b = binary_stl(b"x", &tris);
    b.extend_from_slice(&[0; 7]);
    assert_eq!(parse_stl(&b).unwrap().triangle_count(), 2);
    let mut nan = binary_stl(b"x", &tris);
    nan[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(
        parse_stl(&nan)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
    assert!(matches!(
        parse_stl(&binary_stl(b"x", &[])).unwrap_err(),
        MeshParseError::NoTriangles { .. }
    ));
}

#[test]
fn stl_ascii_errors_have_lines() {
    let e = parse_stl(
        STL_ASCII
            .replace("vertex 1 1 0\n", "vertex 1 one 0\n")
            .as_bytes(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("line 6"), "{e}");
    let e = parse_stl(STL_ASCII.replacen("endloop\n", "", 1).as_bytes()).unwrap_err();
    assert!(
        e.to_string().contains("line 7") && e.to_string().contains("endloop"),
        "{e}"
    );
    let e = parse_stl(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n").unwrap_err();
    assert!(e.to_string().contains("line 3"), "{e}");
    let e = parse_stl(
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nendloop\n",
    )
    .unwrap_err();
    assert!(e.to_string().contains("at least 3"), "{e}");
    let e = parse_stl(b"solid x\nbanana\n").unwrap_err();
    assert!(
        e.to_string().contains("line 2") && e.to_string().contains("banana"),
        "{e}"
    );
    assert!(matches!(
        parse_stl(b"solid x\nendsolid x\n").unwrap_err(),
        MeshParseError::NoTriangles { .. }
    ));
    assert!(
        parse_stl(b"hello")
            .unwrap_err()
            .to_string()
            .contains("neither")
    );
}

// ----- Writers and round trips -----

fn random_mesh(seed: u64, normals: bool) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut m = Mesh::new();
    let n = rng.int(3, 200) as u32;
    for _ in 0..n {
        m.push_vertex([
            rng.range(-1e3, 1e3),
            rng.normal() * 1e-3,
            rng.range(0.0, 32.0),
        ]);
    }
    for _ in 0..rng.int(1, 400) {
        let t = [0, 1, 2].map(|_| rng.int(0, n as i64 - 1) as u32);
        m.push_triangle(t[0], t[1], t[2]);
    }
    if normals {
        m.normals = (0..n)
            .map(|_| [rng.normal(), rng.normal(), rng.normal()])
            .collect();
    }
    m
}

#[test]
fn obj_writer_round_trips_exactly() {
    for seed in 0..20 {
        let m = random_mesh(seed, seed % 2 == 0);
        let back = parse_obj(&encode_obj(&m)).unwrap();
        assert_eq!(back, m, "seed {seed}");
    }
}

#[test]
fn ply_writer_round_trips_exactly() {
    for seed in 0..20 {
        let m = random_mesh(seed, seed % 2 == 1);
        let bytes = encode_ply_binary(&m);
        let back = parse_ply(&bytes).unwrap();
        assert_eq!(back, m, "seed {seed}");
        // Binary size: header + 12 (or 24) bytes per vertex + 13 per triangle.
        let header = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        let per_vertex = if m.normals.is_empty() { 12 } else { 24 };
        assert_eq!(
            bytes.len(),
            header + per_vertex * m.vertex_count() + 13 * m.triangle_count()
        );
    }
}

#[test]
fn ply_writer_adds_red_green_blue_and_reads_them_back() {
    for seed in 0..6 {
        let mut m = random_mesh(seed, seed % 2 == 1);
        let mut rng = Rng::new(100 + seed);
        m.colors = (0..m.vertex_count())
            .map(|_| [0, 1, 2].map(|_| rng.int(0, 255) as u8))
            .collect();
        let bytes = encode_ply_binary(&m);
        let text = String::from_utf8_lossy(&bytes[..bytes.len().min(400)]).to_string();
        assert!(
            text.contains(
                "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face"
            ),
            "{text}"
        );
        let back = parse_ply(&bytes).unwrap();
        assert_eq!(back, m, "seed {seed}");
        let header = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        let per_vertex = if m.normals.is_empty() { 15 } else { 27 };
        assert_eq!(
            bytes.len(),
            header + per_vertex * m.vertex_count() + 13 * m.triangle_count()
        );
        // OBJ: `v x y z r g b` with the colour in [0, 1].
        let obj = String::from_utf8(encode_obj(&m)).unwrap();
        let c = m.colors[0].map(|v| f32::from(v) / 255.0);
        let p = m.positions[0];
        let first = format!("v {} {} {} {} {} {}", p[0], p[1], p[2], c[0], c[1], c[2]);
        assert!(obj.lines().any(|l| l == first), "{first}");
    }
    // A colour list of the wrong length is refused before writing.
    let mut m = random_mesh(1, false);
    m.colors = vec![[1, 2, 3]];
    assert!(m.validate().is_err());
}

#[test]
fn files_load_by_extension_and_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let m = random_mesh(7, true);
    let obj = dir.path().join("a.OBJ");
    write_obj(&obj, &m).unwrap();
    assert_eq!(load_mesh(&obj).unwrap(), m);
    let ply = dir.path().join("b.ply");
    write_ply_binary(&ply, &m).unwrap();
    assert_eq!(load_mesh(&ply).unwrap(), m);
    let mut via_writer = Vec::new();
    write_ply_binary_to(&mut via_writer, &m).unwrap();
    assert_eq!(via_writer, std::fs::read(&ply).unwrap());
    let off = dir.path().join("c.Off");
    std::fs::write(&off, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    assert_eq!(load_mesh(&off).unwrap().triangle_count(), 1);
    let stl = dir.path().join("d.stl");
    std::fs::write(&stl, STL_ASCII).unwrap();
    assert_eq!(load_mesh(&stl).unwrap().triangle_count(), 3);

    let e = load_mesh(dir.path().join("x.fbx")).unwrap_err().to_string();
    assert!(
        e.contains("x.fbx") && e.contains("unknown mesh file extension"),
        "{e}"
    );
    let e = load_mesh(dir.path().join("noext")).unwrap_err();
    assert!(matches!(e, MeshIoError::UnknownExtension { .. }));
    let e = load_mesh(dir.path().join("missing.obj"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.obj"), "{e}");
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nf 1 1 7\n").unwrap();
    let e = load_mesh(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.obj") && e.contains("OBJ line 2"), "{e}");

    let mut invalid = m.clone();
    invalid.triangles.push([0, 0, 10_000]);
    let e = write_obj(dir.path().join("inv.obj"), &invalid)
        .unwrap_err()
        .to_string();
    assert!(e.contains("inv.obj") && e.contains("invalid"), "{e}");
    assert!(write_ply_binary(dir.path().join("inv.ply"), &invalid).is_err());
    assert!(write_obj(dir.path().join("no/such/dir.obj"), &m).is_err());
}

#[test]
fn formats_by_extension() {
    assert_eq!(
        MeshFormat::from_path(Path::new("a/b.PlY")),
        Some(MeshFormat::Ply)
    );
    assert_eq!(
        MeshFormat::from_path(Path::new("a/b.stl")),
        Some(MeshFormat::Stl)
    );
    assert_eq!(MeshFormat::from_path(Path::new("a/obj")), None);
    assert_eq!(MeshFormat::from_name("OFF"), Some(MeshFormat::Off));
    for f in MeshFormat::READABLE {
        assert_eq!(MeshFormat::from_name(f.name()), Some(f));
    }
}

// ----- Garbage never panics -----

fn samples() -> Vec<(MeshFormat, Vec<u8>)> {
    let m = random_mesh(3, true);
    vec![
        (MeshFormat::Obj, encode_obj(&m)),
        (MeshFormat::Ply, encode_ply_binary(&m)),
        (MeshFormat::Ply, PLY_ASCII.as_bytes().to_vec()),
        (
            MeshFormat::Ply,
            binary_ply(true, "ushort", "short", "vertex_index"),
        ),
        (
            MeshFormat::Off,
            b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 1 3\n".to_vec(),
        ),
        (MeshFormat::Stl, STL_ASCII.as_bytes().to_vec()),
        (
            MeshFormat::Stl,
            binary_stl(
                b"solid",
                &[[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]; 3],
            ),
        ),
    ]
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng::new(99);
    for round in 0..400 {
        let len = rng.int(0, 600) as usize;
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.int(0, 255) as u8).collect();
        // Give some inputs a plausible start so the parsers get past the magic.
        match round % 5 {
            1 => bytes
                .splice(
                    0..0,
                    b"ply\nformat binary_little_endian 1.0\n".iter().copied(),
                )
                .for_each(drop),
            2 => bytes
                .splice(0..0, b"OFF\n3 1 0\n".iter().copied())
                .for_each(drop),
            3 => bytes
                .splice(0..0, b"solid x\n".iter().copied())
                .for_each(drop),
            4 => bytes
                .splice(0..0, b"v 1 2 3\nf ".iter().copied())
                .for_each(drop),
            _ => {}
        }
        for f in MeshFormat::ALL {
            if let Ok(m) = parse_mesh(&bytes, f) {
                m.validate().unwrap();
                assert!(!m.is_empty());
            }
        }
    }
}

#[test]
fn truncated_and_corrupted_files_never_panic() {
    let mut rng = Rng::new(5);
    for (f, bytes) in samples() {
        assert!(parse_mesh(&bytes, f).is_ok(), "{f} sample parses");
        let step = (bytes.len() / 150).max(1);
        for cut in (0..bytes.len()).step_by(step) {
            if let Ok(m) = parse_mesh(&bytes[..cut], f) {
                m.validate().unwrap();
            }
        }
        for _ in 0..150 {
            let mut b = bytes.clone();
            for _ in 0..rng.int(1, 8) {
                let i = rng.int(0, b.len() as i64 - 1) as usize;
                b[i] = rng.int(0, 255) as u8;
            }
            if let Ok(m) = parse_mesh(&b, f) {
                m.validate().unwrap();
            }
        }
    }
    // Binary formats: every strict prefix is an error.
    let ply = encode_ply_binary(&random_mesh(4, false));
    for cut in (0..ply.len()).step_by(7) {
        assert!(parse_ply(&ply[..cut]).is_err(), "cut {cut}");
    }
}
