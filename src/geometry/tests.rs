//! Tests of the exact distance code ([`super::distance`], its sweep and its
//! point–triangle kernel), against Ericson's closest point and a brute-force DF.

use super::distance::*;
use super::triangle::segment_sq;
use crate::conventions::linear_index;
use crate::conventions::{TRUNCATION, voxel_center, voxel_size};
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::rng::Rng;
use crate::shapes::primitives::cuboid;
use crate::vec3::{cross, dot, scale, sub, widen};

fn close(a: f32, b: f64, tol: f64) -> bool {
    (a as f64 - b).abs() <= tol
}

/// Ericson's closest point on a triangle (RTCD §5.1.5), in f64, as an independent
/// reference for well-shaped triangles.
fn ericson_sq(p: [f32; 3], t: &[[f32; 3]; 3]) -> f64 {
    let (p, a, b, c) = (widen(p), widen(t[0]), widen(t[1]), widen(t[2]));
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    let dist = |q: [f64; 3]| {
        let d = sub(p, q);
        dot(d, d)
    };
    let along =
        |o: [f64; 3], e: [f64; 3], s: f64| [o[0] + s * e[0], o[1] + s * e[1], o[2] + s * e[2]];
    if d1 <= 0.0 && d2 <= 0.0 {
        return dist(a);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return dist(b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return dist(along(a, ab, d1 / (d1 - d3)));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return dist(c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return dist(along(a, ac, d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return dist(along(b, sub(c, b), w));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    dist([
        a[0] + ab[0] * v + ac[0] * w,
        a[1] + ab[1] * v + ac[1] * w,
        a[2] + ab[2] * v + ac[2] * w,
    ])
}

#[test]
fn point_triangle_regions_by_hand() {
    let t = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
    let cases: [([f32; 3], f64); 9] = [
        ([1.0, 1.0, 3.0], 9.0),   // face, above
        ([1.0, 2.0, -2.5], 6.25), // face, below
        ([1.0, 1.0, 0.0], 0.0),   // on the face
        ([-1.0, -2.0, 2.0], 9.0), // vertex a
        ([6.0, -1.0, 0.0], 5.0),  // vertex b
        ([-1.0, 6.0, 1.0], 6.0),  // vertex c
        ([2.0, -3.0, 4.0], 25.0), // edge ab
        ([-2.0, 1.0, 0.0], 4.0),  // edge ca
        ([3.0, 3.0, 1.0], 3.0),   // edge bc: closest (2, 2, 0)
    ];
    for (p, want) in cases {
        let got = point_triangle_distance_sq(p, &t);
        assert!(close(got, want, 1e-6), "{p:?}: {got} != {want}");
        // The winding must not matter.
        let flipped = [t[0], t[2], t[1]];
        assert!(close(point_triangle_distance_sq(p, &flipped), want, 1e-6));
    }
    // A tilted triangle: the plane x + y + z = 3 through its corners.
    let tilted = [[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]];
    let got = point_triangle_distance_sq([2.0, 2.0, 2.0], &tilted);
    assert!(close(got, 3.0, 1e-6), "{got}"); // (6 − 3)² / 3
}

#[test]
fn point_triangle_degenerate_cases() {
    // Collinear corners: the segment [0, 5] on the x axis.
    let line = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [5.0, 0.0, 0.0]];
    assert!(close(
        point_triangle_distance_sq([4.0, 3.0, 0.0], &line),
        9.0,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([7.0, 0.0, 0.0], &line),
        4.0,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([-1.0, 0.0, 1.0], &line),
        2.0,
        1e-6
    ));
    // All corners equal: a point.
    let point = [[1.0, 2.0, 3.0]; 3];
    assert!(close(
        point_triangle_distance_sq([1.0, 2.0, 5.0], &point),
        4.0,
        1e-6
    ));
    // Two corners equal: a segment.
    let seg = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]];
    assert!(close(
        point_triangle_distance_sq([1.0, 0.0, 1.0], &seg),
        1.0,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([0.0, 3.0, -4.0], &seg),
        25.0,
        1e-6
    ));
    for t in [line, point, seg] {
        assert!(point_triangle_distance_sq([9.0, -3.0, 0.5], &t).is_finite());
    }
}

#[test]
fn point_triangle_needles_and_slivers() {
    // Needle: long, with a short edge at b–c.
    let needle = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 1e-4, 0.0]];
    assert!(close(
        point_triangle_distance_sq([5.0, -1.0, 0.0], &needle),
        1.0,
        1e-6
    ));
    let want = ((10.0f64 - 5e-4) / (100.0f64 + 1e-8).sqrt()).powi(2);
    assert!(close(
        point_triangle_distance_sq([5.0, 1.0, 0.0], &needle),
        want,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([5.0, 2e-5, 0.3], &needle),
        0.09,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([12.0, 0.0, 0.0], &needle),
        4.0,
        1e-6
    ));
    // Sliver: nearly collinear, one angle close to 180°.
    let sliver = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [5.0, 1e-6, 0.0]];
    assert!(close(
        point_triangle_distance_sq([5.0, 0.0, 2.0], &sliver),
        4.0,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([12.0, 0.0, 0.0], &sliver),
        4.0,
        1e-6
    ));
    assert!(close(
        point_triangle_distance_sq([-3.0, 4.0, 0.0], &sliver),
        25.0,
        1e-5
    ));
    assert!(close(
        point_triangle_distance_sq([5.0, 3.0, 4.0], &sliver),
        25.0,
        1e-4
    ));
    // A point in the sliver's plane far beyond its tip along the common line.
    assert!(close(
        point_triangle_distance_sq([30.0, 0.0, 0.0], &sliver),
        400.0,
        1e-3
    ));
}

#[test]
fn point_triangle_random_slivers_stay_between_edge_bounds() {
    // For a triangle of smallest height `hs`, the distance lies between the
    // distance to its edges minus `hs` and the distance to its edges.
    let mut rng = Rng::new(5);
    for _ in 0..20_000 {
        let a = [
            rng.range(0.0, 32.0),
            rng.range(0.0, 32.0),
            rng.range(0.0, 32.0),
        ];
        let b = [
            rng.range(0.0, 32.0),
            rng.range(0.0, 32.0),
            rng.range(0.0, 32.0),
        ];
        let s = rng.f32();
        let off = *rng.pick(&[0.0f32, 1e-6, 1e-4, 1e-2]);
        let c = [
            a[0] + s * (b[0] - a[0]) + off * rng.range(-1.0, 1.0),
            a[1] + s * (b[1] - a[1]) + off * rng.range(-1.0, 1.0),
            a[2] + s * (b[2] - a[2]) + off * rng.range(-1.0, 1.0),
        ];
        let t = [a, b, c];
        let p = [
            rng.range(-4.0, 36.0),
            rng.range(-4.0, 36.0),
            rng.range(-4.0, 36.0),
        ];
        let (wa, wb, wc, wp) = (widen(a), widen(b), widen(c), widen(p));
        let seg = |s0: [f64; 3], s1: [f64; 3]| {
            let e = sub(s1, s0);
            let l = dot(e, e);
            segment_sq(sub(wp, s0), e, if l > 0.0 { 1.0 / l } else { 0.0 }).sqrt()
        };
        let edges = seg(wa, wb).min(seg(wb, wc)).min(seg(wc, wa));
        let cr = cross(sub(wb, wa), sub(wc, wa));
        let longest = [sub(wb, wa), sub(wc, wb), sub(wa, wc)]
            .iter()
            .map(|e| dot(*e, *e).sqrt())
            .fold(0.0, f64::max);
        let hs = if longest > 0.0 {
            dot(cr, cr).sqrt() / longest
        } else {
            0.0
        };
        let d = (point_triangle_distance_sq(p, &t) as f64).sqrt();
        let tol = 1e-5 * (1.0 + edges);
        assert!(d <= edges + tol, "{t:?} {p:?}: {d} > edges {edges}");
        assert!(
            d >= edges - hs - tol,
            "{t:?} {p:?}: {d} < edges {edges} − {hs}"
        );
    }
}

#[test]
fn point_triangle_just_outside_each_edge() {
    // Points a small in-plane offset `eps` outside an edge (plus a height `h`) are
    // sqrt(eps² + h²) away; the inside test must not swallow them.
    let mut rng = Rng::new(21);
    let mut checked = 0;
    for _ in 0..200 {
        let c0 = [
            rng.range(8.0, 24.0),
            rng.range(8.0, 24.0),
            rng.range(8.0, 24.0),
        ];
        let mut corner = || {
            widen([
                c0[0] + rng.range(-2.0, 2.0),
                c0[1] + rng.range(-2.0, 2.0),
                c0[2] + rng.range(-2.0, 2.0),
            ])
        };
        let (a, b, c) = (corner(), corner(), corner());
        let cr = cross(sub(b, a), sub(c, a));
        let area2 = dot(cr, cr).sqrt();
        let shortest = [sub(b, a), sub(c, b), sub(a, c)]
            .iter()
            .map(|e| dot(*e, *e).sqrt())
            .fold(f64::INFINITY, f64::min);
        if area2 < 0.5 || shortest < 0.3 {
            continue;
        }
        // The angle-free interior of each edge: its middle third.
        let n = scale(cr, 1.0 / area2);
        let tri = [a, b, c].map(|q| [q[0] as f32, q[1] as f32, q[2] as f32]);
        for (p0, p1, other) in [(a, b, c), (b, c, a), (c, a, b)] {
            let e = sub(p1, p0);
            let mut out = cross(e, n);
            if dot(out, sub(other, p0)) > 0.0 {
                out = scale(out, -1.0);
            }
            let out = scale(out, 1.0 / dot(out, out).sqrt());
            for (eps, h) in [
                (1e-4, 0.0),
                (5e-4, 0.0),
                (2e-3, 0.0),
                (1e-2, 0.0),
                (3e-3, 0.5),
            ] {
                let s = rng.range(0.34, 0.66) as f64;
                let q = [0, 1, 2].map(|k| p0[k] + s * e[k] + eps * out[k] + h * n[k]);
                let p = q.map(|v| v as f32);
                let got = (point_triangle_distance_sq(p, &tri) as f64).sqrt();
                let want = (eps * eps + h * h).sqrt();
                assert!((got - want).abs() < 2e-5, "{tri:?} {p:?}: {got} vs {want}");
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}

#[test]
fn point_triangle_matches_ericson_on_random_triangles() {
    let mut rng = Rng::new(11);
    let mut worst = 0.0f64;
    for _ in 0..20_000 {
        let mut v = || {
            [
                rng.range(-5.0, 5.0),
                rng.range(-5.0, 5.0),
                rng.range(-5.0, 5.0),
            ]
        };
        let t = [v(), v(), v()];
        let p = v();
        let want = ericson_sq(p, &t);
        let got = point_triangle_distance_sq(p, &t) as f64;
        worst = worst.max((got - want).abs() / want.max(1.0));
    }
    assert!(worst < 1e-6, "worst relative difference {worst}");
}

fn brute_force(mesh: &Mesh, dim: usize) -> Grid<f32> {
    let size = voxel_size(dim) as f64;
    let mut g = Grid::cube(dim, 0.0f32);
    for z in 0..dim {
        for y in 0..dim {
            for x in 0..dim {
                let c = voxel_center(dim, x, y, z);
                let d2 = (0..mesh.triangle_count())
                    .map(|t| point_triangle_distance_sq(c, &mesh.triangle(t)))
                    .fold(f32::INFINITY, f32::min);
                let d = ((d2 as f64).sqrt() / size) as f32;
                *g.get_mut(x, y, z) = d.min(TRUNCATION);
            }
        }
    }
    g
}

fn max_abs_diff(a: &Grid<f32>, b: &Grid<f32>) -> f32 {
    assert_eq!(a.dims(), b.dims());
    a.data()
        .iter()
        .zip(b.data())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn tilted_triangle() -> Mesh {
    let mut m = Mesh::new();
    let a = m.push_vertex([5.3, 7.1, 9.2]);
    let b = m.push_vertex([24.7, 11.0, 13.9]);
    let c = m.push_vertex([12.2, 26.3, 21.5]);
    m.push_triangle(a, b, c);
    m
}

/// Triangles of mixed sizes (tiny to larger than the cube), some reaching outside
/// the cube, plus degenerate ones.
fn triangle_soup(seed: u64, count: usize) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut m = Mesh::new();
    for _ in 0..count {
        let centre = [
            rng.range(-2.0, 34.0),
            rng.range(-2.0, 34.0),
            rng.range(-2.0, 34.0),
        ];
        let spread = *rng.pick(&[0.05f32, 1.0, 4.0, 20.0]);
        let base = m.vertex_count() as u32;
        for _ in 0..3 {
            m.push_vertex([
                centre[0] + spread * rng.range(-1.0, 1.0),
                centre[1] + spread * rng.range(-1.0, 1.0),
                centre[2] + spread * rng.range(-1.0, 1.0),
            ]);
        }
        m.push_triangle(base, base + 1, base + 2);
    }
    // Collinear corners and a repeated corner.
    let a = m.push_vertex([10.0, 12.5, 14.0]);
    let b = m.push_vertex([14.0, 14.5, 15.0]);
    let c = m.push_vertex([22.0, 18.5, 17.0]);
    m.push_triangle(a, b, c);
    m.push_triangle(a, a, c);
    m
}

/// A latitude–longitude sphere: thin triangles near the poles, and degenerate ones
/// at them (the pole row repeats the pole vertex).
fn uv_sphere(centre: [f32; 3], r: f32, lat: usize, lon: usize) -> Mesh {
    let mut m = Mesh::new();
    for i in 0..=lat {
        let th = std::f32::consts::PI * i as f32 / lat as f32;
        for j in 0..lon {
            let ph = 2.0 * std::f32::consts::PI * j as f32 / lon as f32;
            m.push_vertex([
                centre[0] + r * th.sin() * ph.cos(),
                centre[1] + r * th.cos(),
                centre[2] + r * th.sin() * ph.sin(),
            ]);
        }
    }
    let v = |i: usize, j: usize| (i * lon + j % lon) as u32;
    for i in 0..lat {
        for j in 0..lon {
            m.push_triangle(v(i, j), v(i + 1, j), v(i + 1, j + 1));
            m.push_triangle(v(i, j), v(i + 1, j + 1), v(i, j + 1));
        }
    }
    m
}

/// A wavy height field y = 12 + 2 sin(x/2) cos(z/3) of small triangles.
fn wavy_patch(n: usize) -> Mesh {
    let mut m = Mesh::new();
    for i in 0..=n {
        for j in 0..=n {
            let x = 6.0 + 20.0 * i as f32 / n as f32;
            let z = 5.0 + 21.0 * j as f32 / n as f32;
            m.push_vertex([x, 12.0 + 2.0 * (x / 2.0).sin() * (z / 3.0).cos(), z]);
        }
    }
    let v = |i: usize, j: usize| (i * (n + 1) + j) as u32;
    for i in 0..n {
        for j in 0..n {
            m.push_triangle(v(i, j), v(i + 1, j), v(i + 1, j + 1));
            m.push_triangle(v(i, j), v(i + 1, j + 1), v(i, j + 1));
        }
    }
    m
}

/// Many small, randomly oriented triangles packed in a small region: clusters whose
/// nearest points are often corners and edges.
fn dense_soup(seed: u64, count: usize) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut m = Mesh::new();
    for _ in 0..count {
        let c = [
            rng.range(10.0, 22.0),
            rng.range(10.0, 22.0),
            rng.range(10.0, 22.0),
        ];
        let size = rng.range(0.2, 1.2);
        let base = m.vertex_count() as u32;
        for _ in 0..3 {
            m.push_vertex([
                c[0] + size * rng.range(-1.0, 1.0),
                c[1] + size * rng.range(-1.0, 1.0),
                c[2] + size * rng.range(-1.0, 1.0),
            ]);
        }
        m.push_triangle(base, base + 1, base + 2);
    }
    m
}

#[test]
fn exact_df_matches_brute_force_on_fine_meshes() {
    let meshes = [
        ("uv sphere", uv_sphere([15.3, 16.9, 16.2], 9.0, 24, 48)),
        ("wavy patch", wavy_patch(36)),
        ("dense soup", dense_soup(17, 600)),
    ];
    for (name, mesh) in &meshes {
        let prepared = PreparedMesh::new(mesh);
        for dim in [16, 20] {
            // These meshes must exercise the cluster path, not only single triangles.
            let clusters = prepared.clusters(CLUSTER_EXTENT_VOXELS * voxel_size(dim) as f64);
            let grouped = clusters
                .iter()
                .filter(|&&c| prepared.nodes[c as usize].count > 1)
                .count();
            assert!(
                grouped > 10,
                "{name} at {dim}³: only {grouped} multi-triangle clusters"
            );
            let fast = exact_df(mesh, dim).unwrap();
            let slow = brute_force(mesh, dim);
            let diff = max_abs_diff(&fast, &slow);
            assert!(diff < 1e-4, "{name} at {dim}³: max |diff| {diff}");
        }
    }
}

#[test]
fn exact_df_matches_brute_force() {
    let meshes = [
        ("tilted triangle", tilted_triangle()),
        ("box", cuboid([8.2, 10.1, 6.7], [22.9, 19.4, 25.3])),
        ("soup", triangle_soup(7, 40)),
    ];
    for (name, mesh) in &meshes {
        let dims: &[usize] = if mesh.triangle_count() <= 12 {
            &[16, 21, 32, 64]
        } else {
            &[16, 21, 32]
        };
        for &dim in dims {
            let fast = exact_df(mesh, dim).unwrap();
            let slow = brute_force(mesh, dim);
            let diff = max_abs_diff(&fast, &slow);
            assert!(diff < 1e-4, "{name} at {dim}³: max |diff| {diff}");
            let near = fast.data().iter().filter(|&&v| v < TRUNCATION).count();
            assert!(near > 0, "{name} at {dim}³ has no voxel near the surface");
        }
    }
}

#[test]
fn truncation_is_exact_far_away() {
    let mut mesh = Mesh::new();
    let a = mesh.push_vertex([2.0, 2.0, 2.0]);
    let b = mesh.push_vertex([6.0, 2.0, 2.0]);
    let c = mesh.push_vertex([2.0, 6.0, 2.5]);
    mesh.push_triangle(a, b, c);
    let g = exact_df(&mesh, 32).unwrap();
    let slow = brute_force(&mesh, 32);
    for (i, (&v, &w)) in g.data().iter().zip(slow.data()).enumerate() {
        assert!((0.0..=TRUNCATION).contains(&v));
        if w >= TRUNCATION {
            assert_eq!(v, TRUNCATION, "voxel {i}");
        }
    }
    assert_eq!(*g.get(31, 31, 31), TRUNCATION);
    assert_eq!(*g.get(20, 3, 2), TRUNCATION);
    // Centre (2.5, 2.5, 2.5) is 0.5 − (small tilt) above the plane through z ≈ 2.
    let v = *g.get(2, 2, 2);
    assert!(v > 0.3 && v < 0.5, "{v}");
    // (9.5, 2.5, 2.5) is 3.57 from the nearest corner (6, 2, 2); (8.5, 2.5, 2.5) 2.6.
    assert_eq!(*g.get(9, 2, 2), TRUNCATION);
    assert!(*g.get(8, 2, 2) < TRUNCATION);
}

#[test]
fn empty_and_invalid_meshes() {
    let empty = Mesh::new();
    let g = exact_df(&empty, 16).unwrap();
    assert_eq!(g.dims(), [16, 16, 16]);
    assert!(g.data().iter().all(|&v| v == TRUNCATION));

    let mut bad = tilted_triangle();
    bad.triangles.push([0, 1, 9]);
    assert!(matches!(
        exact_df(&bad, 16),
        Err(ExactDfError::InvalidMesh(_))
    ));
    let mut nan = tilted_triangle();
    nan.positions[1][2] = f32::NAN;
    assert!(matches!(
        exact_df(&nan, 16),
        Err(ExactDfError::InvalidMesh(_))
    ));
    assert!(matches!(
        exact_df(&empty, 0),
        Err(ExactDfError::Resolution(0))
    ));
    assert!(matches!(
        exact_df_levels(&empty, &[32, MAX_DF_DIM + 1]),
        Err(ExactDfError::Resolution(_))
    ));
    let msg = exact_df(&bad, 16).unwrap_err().to_string();
    assert!(msg.contains("vertex 9"), "{msg}");
}

/// A square in the plane z = x + 1 that spans the whole cube.
fn slanted_plane() -> Mesh {
    let mut m = Mesh::new();
    let a = m.push_vertex([-10.0, -10.0, -9.0]);
    let b = m.push_vertex([42.0, -10.0, 43.0]);
    let c = m.push_vertex([42.0, 42.0, 43.0]);
    let d = m.push_vertex([-10.0, 42.0, -9.0]);
    m.push_triangle(a, b, c);
    m.push_triangle(a, c, d);
    m
}

#[test]
fn finer_levels_measure_in_their_own_voxels() {
    // The distance to the plane z = x + 1 is |z − x − 1| / √2; the 32³ centre
    // (i + .5, j + .5, k + .5) and the 64³ centre of voxel (2i, 2j, 2k), at
    // (i + .25, j + .25, k + .25), are the same distance from it, which is twice as
    // many 64³ voxels as 32³ voxels.
    let mesh = slanted_plane();
    let levels = exact_df_levels(&mesh, &[32, 64, 128]).unwrap();
    let (g32, g64, g128) = (&levels[0], &levels[1], &levels[2]);
    let mut compared = 0;
    for k in 0..32 {
        for j in 0..32 {
            for i in 0..32 {
                let want = ((k as f64 - i as f64 - 1.0).abs() / 2f64.sqrt()) as f32;
                let d32 = *g32.get(i, j, k);
                let d64 = *g64.get(2 * i, 2 * j, 2 * k);
                let d128 = *g128.get(4 * i, 4 * j, 4 * k);
                assert!(
                    (d32 - want.min(3.0)).abs() < 1e-5,
                    "{i} {j} {k}: {d32} vs {want}"
                );
                assert!(
                    (d64 - (2.0 * d32).min(3.0)).abs() < 1e-5,
                    "{d64} vs 2·{d32}"
                );
                assert!(
                    (d128 - (4.0 * d32).min(3.0)).abs() < 1e-5,
                    "{d128} vs 4·{d32}"
                );
                if d64 < 3.0 && d64 > 0.0 {
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 1000, "{compared}");
}

#[test]
fn result_does_not_depend_on_thread_count() {
    let mut mesh = uv_sphere([16.0, 15.0, 17.0], 8.0, 16, 32);
    mesh.append(&triangle_soup(3, 30));
    let default = exact_df_levels(&mesh, &[32, 48]).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let single = pool.install(|| exact_df_levels(&mesh, &[32, 48]).unwrap());
    assert_eq!(default, single);
}

#[test]
fn levels_equal_single_calls() {
    let mesh = cuboid([4.0, 5.0, 6.0], [20.0, 27.0, 13.5]);
    let levels = exact_df_levels(&mesh, &[16, 32, 48]).unwrap();
    for (g, dim) in levels.iter().zip([16, 32, 48]) {
        assert_eq!(g, &exact_df(&mesh, dim).unwrap());
    }
    // The 16³ centre of voxel (4, 3, 6) is (9, 7, 13), inside the box; its nearest
    // face is z = 13.5, 0.5 away: 0.25 voxels of 16³.
    let g16 = &levels[0];
    let i = linear_index([16; 3], 4, 3, 6);
    assert!((g16.data()[i] - 0.25).abs() < 1e-6, "{}", g16.data()[i]);
}
