//! Closed, outward-oriented triangle-mesh primitives for the procedural shape classes,
//! plus transforms and a [`Builder`] that assembles parts into one [`Mesh`].
//!
//! All coordinates are in arbitrary world units (the classes use metres), y up, front
//! facing +z. Every primitive returns a *closed* mesh (every edge is shared by exactly two
//! triangles, vertices welded by index) whose triangles are counter-clockwise seen from
//! outside (positive [`signed_volume`]). Parts of a shape may interpenetrate: shapes are
//! unions of closed parts, which is what the distance-field and ray-casting stages need.
//!
//! Primitives never panic on degenerate parameters: non-positive sizes, too few profile
//! points or too few segments are clamped to the nearest sensible value, or, where nothing
//! sensible exists (e.g. a polyline of one point), an empty mesh is returned, which
//! [`Builder::add`] simply ignores.
//!
//! # Overview
//!
//! | primitive | function |
//! |---|---|
//! | axis-aligned box | [`cuboid`], [`cuboid_centered`] |
//! | oriented box | [`oriented_box`], [`beam`] |
//! | rounded box | [`rounded_box`] |
//! | cylinder / frustum / cone between two points | [`cylinder`], [`frustum`], [`cone`] |
//! | sphere / ellipsoid | [`sphere`], [`ellipsoid`] |
//! | capsule | [`capsule`] |
//! | torus / partial torus | [`torus`], [`torus_arc`] |
//! | tube along a polyline | [`tube`], [`tube_radii`], [`tube_loop`] |
//! | surface of revolution | [`lathe`], [`lathe_loop`] |
//! | extruded polygon | [`extrude`] |
//! | loft between cross-sections | [`loft`] with [`superellipse`], [`circle_section`] |
//! | transforms | [`MeshExt`] (translate, scale, rotate, mirror) |

use std::collections::HashMap;
use std::f32::consts::{FRAC_PI_4, PI, TAU};

use crate::mesh::Mesh;

/// A 3D point or vector.
pub type V3 = [f32; 3];

/// Small 3-vector helpers used by the primitives and the shape classes.
pub mod vec3 {
    use super::V3;

    /// `a + b`.
    #[inline]
    pub fn add(a: V3, b: V3) -> V3 {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
    /// `a − b`.
    #[inline]
    pub fn sub(a: V3, b: V3) -> V3 {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    /// `a · s`.
    #[inline]
    pub fn scale(a: V3, s: f32) -> V3 {
        [a[0] * s, a[1] * s, a[2] * s]
    }
    /// `a + b · s`.
    #[inline]
    pub fn add_scaled(a: V3, b: V3, s: f32) -> V3 {
        [a[0] + b[0] * s, a[1] + b[1] * s, a[2] + b[2] * s]
    }
    /// Dot product.
    #[inline]
    pub fn dot(a: V3, b: V3) -> f32 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    /// Cross product.
    #[inline]
    pub fn cross(a: V3, b: V3) -> V3 {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }
    /// Euclidean length.
    #[inline]
    pub fn length(a: V3) -> f32 {
        dot(a, a).sqrt()
    }
    /// Distance between two points.
    #[inline]
    pub fn distance(a: V3, b: V3) -> f32 {
        length(sub(a, b))
    }
    /// `a` scaled to unit length, or `fallback` when `a` is (nearly) zero.
    #[inline]
    pub fn normalize_or(a: V3, fallback: V3) -> V3 {
        let l = length(a);
        if l > 1e-12 && l.is_finite() {
            scale(a, 1.0 / l)
        } else {
            fallback
        }
    }
    /// `a` scaled to unit length (`[0, 1, 0]` for a zero vector).
    #[inline]
    pub fn normalize(a: V3) -> V3 {
        normalize_or(a, [0.0, 1.0, 0.0])
    }
    /// Linear interpolation `a + (b − a) t`.
    #[inline]
    pub fn lerp(a: V3, b: V3, t: f32) -> V3 {
        [
            a[0] + (b[0] - a[0]) * t,
            a[1] + (b[1] - a[1]) * t,
            a[2] + (b[2] - a[2]) * t,
        ]
    }
    /// A unit vector perpendicular to `a` (any one).
    pub fn any_perpendicular(a: V3) -> V3 {
        let n = normalize(a);
        let helper = if n[0].abs() < 0.6 {
            [1.0, 0.0, 0.0]
        } else if n[1].abs() < 0.6 {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        };
        normalize(cross(n, helper))
    }
    /// Rotates `v` about the unit `axis` through the origin by `angle` radians
    /// (right-hand rule, Rodrigues' formula).
    pub fn rotate(v: V3, axis: V3, angle: f32) -> V3 {
        let k = normalize(axis);
        let (s, c) = angle.sin_cos();
        let kv = cross(k, v);
        let kd = dot(k, v) * (1.0 - c);
        [
            v[0] * c + kv[0] * s + k[0] * kd,
            v[1] * c + kv[1] * s + k[1] * kd,
            v[2] * c + kv[2] * s + k[2] * kd,
        ]
    }
}

use vec3::*;

/// Smallest size any primitive dimension is clamped to (world units).
const MIN_SIZE: f32 = 1e-4;

fn clamp_size(x: f32) -> f32 {
    if x.is_finite() && x > MIN_SIZE {
        x
    } else {
        MIN_SIZE
    }
}

fn clamp_segments(n: usize, min: usize) -> usize {
    n.clamp(min, 512)
}

fn finite(p: V3) -> bool {
    p.iter().all(|v| v.is_finite())
}

// ---------------------------------------------------------------------------------------
// Mesh analysis
// ---------------------------------------------------------------------------------------

/// Signed volume enclosed by a mesh (positive when its triangles face outward).
pub fn signed_volume(mesh: &Mesh) -> f64 {
    let mut v = 0.0f64;
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize].map(f64::from));
        v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    v / 6.0
}

/// Whether the mesh is closed and consistently oriented: every directed edge `(a, b)`
/// occurs exactly once and its reverse `(b, a)` exactly once, and no triangle repeats a
/// vertex. (Each closed part of a union of parts satisfies this independently.)
pub fn is_closed(mesh: &Mesh) -> bool {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.triangles.len() * 3);
    for t in &mesh.triangles {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return false;
        }
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    edges
        .iter()
        .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
}

/// Reverses the winding of every triangle in place.
pub fn flip_winding(mesh: &mut Mesh) {
    for t in &mut mesh.triangles {
        t.swap(1, 2);
    }
    mesh.normals.clear();
}

/// Makes a closed mesh face outward: flips every triangle when the signed volume is
/// negative.
pub fn orient_outward(mesh: &mut Mesh) {
    if signed_volume(mesh) < 0.0 {
        flip_winding(mesh);
    }
}

/// Drops all triangles (and vertices) when any position is not finite, so that a
/// primitive fed with NaN parameters yields an empty mesh instead of invalid geometry.
fn sanitize(mut mesh: Mesh) -> Mesh {
    if mesh.positions.iter().any(|p| !finite(*p)) {
        mesh.positions.clear();
        mesh.triangles.clear();
        mesh.normals.clear();
    }
    mesh
}

/// Finishes a primitive: sanitises and orients outward.
fn finish(mesh: Mesh) -> Mesh {
    let mut m = sanitize(mesh);
    orient_outward(&mut m);
    m
}

// ---------------------------------------------------------------------------------------
// Transforms and assembly
// ---------------------------------------------------------------------------------------

/// Chainable transforms on meshes (consume and return the mesh; normals are dropped).
pub trait MeshExt: Sized {
    /// Translates by `t`.
    fn translated(self, t: V3) -> Mesh;
    /// Scales about the origin by per-axis factors; an odd number of negative factors
    /// flips the winding so the mesh stays outward-oriented.
    fn scaled(self, s: V3) -> Mesh;
    /// Scales about the origin uniformly.
    fn scaled_uniform(self, s: f32) -> Mesh {
        self.scaled([s, s, s])
    }
    /// Rotates about an axis through the origin (right-hand rule, radians).
    fn rotated(self, axis: V3, angle: f32) -> Mesh;
    /// Rotates about an axis through `pivot`.
    fn rotated_about(self, pivot: V3, axis: V3, angle: f32) -> Mesh;
    /// Rotates about the x axis through the origin.
    fn rotated_x(self, angle: f32) -> Mesh {
        self.rotated([1.0, 0.0, 0.0], angle)
    }
    /// Rotates about the y axis through the origin.
    fn rotated_y(self, angle: f32) -> Mesh {
        self.rotated([0.0, 1.0, 0.0], angle)
    }
    /// Rotates about the z axis through the origin.
    fn rotated_z(self, angle: f32) -> Mesh {
        self.rotated([0.0, 0.0, 1.0], angle)
    }
    /// Mirrors in the plane x = 0 (x → −x), flipping the winding to stay outward.
    fn mirrored_x(self) -> Mesh {
        self.scaled([-1.0, 1.0, 1.0])
    }
    /// Mirrors in the plane z = 0 (z → −z), flipping the winding to stay outward.
    fn mirrored_z(self) -> Mesh {
        self.scaled([1.0, 1.0, -1.0])
    }
}

impl MeshExt for Mesh {
    fn translated(mut self, t: V3) -> Mesh {
        self.transform(|p| add(p, t));
        self
    }

    fn scaled(mut self, s: V3) -> Mesh {
        self.transform(|p| [p[0] * s[0], p[1] * s[1], p[2] * s[2]]);
        if s[0] * s[1] * s[2] < 0.0 {
            flip_winding(&mut self);
        }
        self
    }

    fn rotated(mut self, axis: V3, angle: f32) -> Mesh {
        self.transform(|p| rotate(p, axis, angle));
        self
    }

    fn rotated_about(mut self, pivot: V3, axis: V3, angle: f32) -> Mesh {
        self.transform(|p| add(rotate(sub(p, pivot), axis, angle), pivot));
        self
    }
}

/// Assembles a shape from parts. Each part should be a closed primitive; the result is
/// their union (overlapping parts are kept as they are).
#[derive(Debug, Clone, Default)]
pub struct Builder {
    mesh: Mesh,
}

impl Builder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a part (empty parts are ignored).
    pub fn add(&mut self, part: Mesh) -> &mut Self {
        if !part.is_empty() {
            self.mesh.append(&part);
        }
        self
    }

    /// Adds a part and its mirror image in x (x → −x), for left/right symmetric parts.
    pub fn add_mirrored_x(&mut self, part: Mesh) -> &mut Self {
        let mirror = part.clone().mirrored_x();
        self.add(part);
        self.add(mirror)
    }

    /// Adds one copy of `part` translated by each of `offsets` (the untranslated part is
    /// not added unless an offset is zero).
    pub fn add_copies(&mut self, part: Mesh, offsets: &[V3]) -> &mut Self {
        for &o in offsets {
            self.add(part.clone().translated(o));
        }
        self
    }

    /// Adds every part of another builder.
    pub fn add_builder(&mut self, other: &Builder) -> &mut Self {
        if !other.mesh.is_empty() {
            self.mesh.append(&other.mesh);
        }
        self
    }

    /// Triangles so far.
    pub fn triangle_count(&self) -> usize {
        self.mesh.triangle_count()
    }

    /// The mesh assembled so far.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The assembled mesh (world units, not normalised).
    pub fn finish(self) -> Mesh {
        self.mesh
    }
}

// ---------------------------------------------------------------------------------------
// Boxes
// ---------------------------------------------------------------------------------------

/// A welded box surface on the lattice `xs × ys × zs` (sorted coordinates), each vertex
/// mapped through `map` (lattice point → world point). Faces are CCW seen from outside
/// in lattice space; callers re-orient after a mirroring map.
fn lattice_box(xs: &[f32], ys: &[f32], zs: &[f32], map: impl Fn(V3) -> V3) -> Mesh {
    let axes: [&[f32]; 3] = [xs, ys, zs];
    let n = [xs.len() - 1, ys.len() - 1, zs.len() - 1];
    let mut mesh = Mesh::new();
    let mut index: HashMap<[usize; 3], u32> = HashMap::new();
    let mut vertex = |mesh: &mut Mesh, ijk: [usize; 3]| -> u32 {
        *index.entry(ijk).or_insert_with(|| {
            let q = [axes[0][ijk[0]], axes[1][ijk[1]], axes[2][ijk[2]]];
            mesh.push_vertex(map(q))
        })
    };
    for a in 0..3 {
        let b = (a + 1) % 3;
        let c = (a + 2) % 3;
        for side in [0, n[a]] {
            for jb in 0..n[b] {
                for jc in 0..n[c] {
                    let corner = |db: usize, dc: usize| {
                        let mut ijk = [0usize; 3];
                        ijk[a] = side;
                        ijk[b] = jb + db;
                        ijk[c] = jc + dc;
                        ijk
                    };
                    let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
                    let v = q.map(|ijk| vertex(&mut mesh, ijk));
                    // (e_b, e_c) is CCW seen from +e_a.
                    if side == n[a] {
                        mesh.push_triangle(v[0], v[1], v[2]);
                        mesh.push_triangle(v[0], v[2], v[3]);
                    } else {
                        mesh.push_triangle(v[0], v[2], v[1]);
                        mesh.push_triangle(v[0], v[3], v[2]);
                    }
                }
            }
        }
    }
    mesh
}

/// Axis-aligned box from corner `min` to corner `max` (12 triangles). Corners are sorted
/// per axis; zero extents are clamped to a tiny thickness.
pub fn cuboid(min: V3, max: V3) -> Mesh {
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for a in 0..3 {
        lo[a] = min[a].min(max[a]);
        hi[a] = min[a].max(max[a]);
        if hi[a] - lo[a] < MIN_SIZE {
            hi[a] = lo[a] + MIN_SIZE;
        }
    }
    finish(lattice_box(
        &[lo[0], hi[0]],
        &[lo[1], hi[1]],
        &[lo[2], hi[2]],
        |p| p,
    ))
}

/// Axis-aligned box with centre `center` and full `size`.
pub fn cuboid_centered(center: V3, size: V3) -> Mesh {
    let h = size.map(|s| 0.5 * clamp_size(s.abs()));
    cuboid(sub(center, h), add(center, h))
}

/// Oriented box: centre, half extents along the three `axes` (normalised internally; they
/// should be mutually perpendicular).
pub fn oriented_box(center: V3, half_extents: V3, axes: [V3; 3]) -> Mesh {
    let h = half_extents.map(|s| clamp_size(s.abs()));
    let ax = axes.map(normalize);
    let m = lattice_box(&[-h[0], h[0]], &[-h[1], h[1]], &[-h[2], h[2]], |q| {
        add(
            add(add_scaled(center, ax[0], q[0]), scale(ax[1], q[1])),
            scale(ax[2], q[2]),
        )
    });
    finish(m)
}

/// A rectangular bar from point `a` to point `b` with cross-section `width` × `depth`:
/// `depth` is measured along the direction of `up` made perpendicular to the bar, `width`
/// along the remaining axis. Good for slats, rails, rectangular legs.
pub fn beam(a: V3, b: V3, width: f32, depth: f32, up: V3) -> Mesh {
    let d = sub(b, a);
    let len = length(d);
    let dir = normalize_or(d, [0.0, 1.0, 0.0]);
    let mut side = cross(up, dir);
    if length(side) < 1e-6 {
        side = any_perpendicular(dir);
    }
    let side = normalize(side);
    let up2 = cross(dir, side);
    oriented_box(
        lerp(a, b, 0.5),
        [0.5 * clamp_size(len), 0.5 * width, 0.5 * depth],
        [dir, side, up2],
    )
}

/// Per-axis lattice coordinates of a rounded box: flat middle ±`inner`, then `arc`
/// samples whose tangents spread the 45° of the rounding owned by this face evenly.
fn rounded_axis(inner: f32, r: f32, arc: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(2 * arc + 2);
    for k in (1..=arc).rev() {
        v.push(-inner - r * (k as f32 * FRAC_PI_4 / arc as f32).tan());
    }
    if inner > 1e-6 {
        v.push(-inner);
        v.push(inner);
    } else {
        v.push(0.0);
    }
    for k in 1..=arc {
        v.push(inner + r * (k as f32 * FRAC_PI_4 / arc as f32).tan());
    }
    v
}

/// Box with rounded edges and corners: centre, full `size`, corner `radius` (clamped to
/// half the smallest side) and `arc_segments` per quarter round (1–8 sensible).
pub fn rounded_box(center: V3, size: V3, radius: f32, arc_segments: usize) -> Mesh {
    let h = size.map(|s| 0.5 * clamp_size(s.abs()));
    let r = radius.max(0.0).min(h[0].min(h[1]).min(h[2]));
    if r.is_nan() || r <= MIN_SIZE {
        return cuboid_centered(center, size);
    }
    let arc = clamp_segments(arc_segments, 1).min(16);
    let inner = h.map(|x| (x - r).max(0.0));
    let xs = rounded_axis(inner[0], r, arc);
    let ys = rounded_axis(inner[1], r, arc);
    let zs = rounded_axis(inner[2], r, arc);
    let m = lattice_box(&xs, &ys, &zs, |q| {
        let c = [0, 1, 2].map(|a| q[a].clamp(-inner[a], inner[a]));
        let d = normalize(sub(q, c));
        add(center, add_scaled(c, d, r))
    });
    finish(m)
}

// ---------------------------------------------------------------------------------------
// Surfaces of revolution
// ---------------------------------------------------------------------------------------

/// An orthonormal frame `(u, v, w)` with `w` along `axis`.
fn axis_frame(axis: V3) -> (V3, V3, V3) {
    let w = normalize(axis);
    let u = any_perpendicular(w);
    let v = cross(w, u);
    (u, v, w)
}

/// Adds a ring of `n` vertices of radius `r` at height `h` on the axis frame.
fn push_ring(mesh: &mut Mesh, base: V3, frame: (V3, V3, V3), r: f32, h: f32, n: usize) -> u32 {
    let first = mesh.positions.len() as u32;
    let (u, v, w) = frame;
    let c = add_scaled(base, w, h);
    for k in 0..n {
        let a = TAU * k as f32 / n as f32;
        let (s, co) = a.sin_cos();
        mesh.push_vertex(add(c, add(scale(u, r * co), scale(v, r * s))));
    }
    first
}

/// Connects ring `a` to ring `b` (both `n` vertices) with quads.
fn bridge(mesh: &mut Mesh, a: u32, b: u32, n: usize) {
    let n32 = n as u32;
    for k in 0..n32 {
        let k1 = (k + 1) % n32;
        mesh.push_triangle(a + k, a + k1, b + k1);
        mesh.push_triangle(a + k, b + k1, b + k);
    }
}

/// Fans ring `ring` (`n` vertices) to vertex `apex`, closing the start of a chain of
/// rings joined by [`bridge`].
fn fan(mesh: &mut Mesh, ring: u32, apex: u32, n: usize) {
    let n32 = n as u32;
    for k in 0..n32 {
        mesh.push_triangle(ring + k, apex, ring + (k + 1) % n32);
    }
}

/// Like [`fan`] with the opposite winding, closing the end of a chain of rings.
fn fan_end(mesh: &mut Mesh, ring: u32, apex: u32, n: usize) {
    let n32 = n as u32;
    for k in 0..n32 {
        mesh.push_triangle(ring + k, ring + (k + 1) % n32, apex);
    }
}

/// Surface of revolution around the line through `base` along `axis`. `profile` lists
/// `(radius, height)` points along the axis (height measured from `base` along the unit
/// axis), from one end to the other. An end point with radius ≈ 0 becomes a pole; an end
/// with radius > 0 is closed by a flat cap. Interior radii must be positive (they are
/// clamped to a tiny minimum). `segments` is the number of points around (≥ 3).
/// Fewer than 2 profile points give an empty mesh.
pub fn lathe(base: V3, axis: V3, profile: &[[f32; 2]], segments: usize) -> Mesh {
    let pts: Vec<[f32; 2]> = profile
        .iter()
        .copied()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    if pts.len() < 2 {
        return Mesh::new();
    }
    let n = clamp_segments(segments, 3);
    let frame = axis_frame(axis);
    let mut mesh = Mesh::new();
    let pole_eps = 1e-6;
    let last = pts.len() - 1;
    // Start: pole or cap centre.
    let start_apex = mesh.push_vertex(add_scaled(base, frame.2, pts[0][1]));
    let mut prev: Option<u32> = None;
    for (i, p) in pts.iter().enumerate() {
        let is_end = i == 0 || i == last;
        if is_end && p[0].abs() <= pole_eps {
            continue;
        }
        let r = p[0].abs().max(MIN_SIZE);
        let ring = push_ring(&mut mesh, base, frame, r, p[1], n);
        match prev {
            None => fan(&mut mesh, ring, start_apex, n),
            Some(pr) => bridge(&mut mesh, pr, ring, n),
        }
        prev = Some(ring);
    }
    let Some(last_ring) = prev else {
        return Mesh::new();
    };
    let end_apex = mesh.push_vertex(add_scaled(base, frame.2, pts[last][1]));
    fan_end(&mut mesh, last_ring, end_apex, n);
    finish(mesh)
}

/// Surface of revolution of a closed 2D loop of `(radius, height)` points that does not
/// touch the axis (radii > 0): gives ring-shaped solids such as a torus with an arbitrary
/// cross-section, a lamp shade with wall thickness, a wheel rim. Loops of fewer than 3
/// points give an empty mesh.
pub fn lathe_loop(base: V3, axis: V3, profile: &[[f32; 2]], segments: usize) -> Mesh {
    let pts: Vec<[f32; 2]> = profile
        .iter()
        .copied()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    if pts.len() < 3 {
        return Mesh::new();
    }
    let n = clamp_segments(segments, 3);
    let frame = axis_frame(axis);
    let mut mesh = Mesh::new();
    let rings: Vec<u32> = pts
        .iter()
        .map(|p| push_ring(&mut mesh, base, frame, p[0].abs().max(MIN_SIZE), p[1], n))
        .collect();
    for i in 0..rings.len() {
        bridge(&mut mesh, rings[i], rings[(i + 1) % rings.len()], n);
    }
    finish(mesh)
}

/// Frustum (truncated cone) from `a` (radius `ra`) to `b` (radius `rb`), capped. A zero
/// radius gives a cone apex.
pub fn frustum(a: V3, b: V3, ra: f32, rb: f32, segments: usize) -> Mesh {
    let len = distance(a, b).max(MIN_SIZE);
    let axis = normalize_or(sub(b, a), [0.0, 1.0, 0.0]);
    lathe(a, axis, &[[ra.max(0.0), 0.0], [rb.max(0.0), len]], segments)
}

/// Cylinder from `a` to `b` with radius `r`, capped.
pub fn cylinder(a: V3, b: V3, r: f32, segments: usize) -> Mesh {
    frustum(a, b, clamp_size(r), clamp_size(r), segments)
}

/// Cone with base centre `base`, base radius `r` and apex `apex`.
pub fn cone(base: V3, apex: V3, r: f32, segments: usize) -> Mesh {
    frustum(base, apex, clamp_size(r), 0.0, segments)
}

/// Ellipsoid with centre and semi-axes `radii` along x, y, z; `segments` around the
/// y axis, `segments / 2` rings from pole to pole.
pub fn ellipsoid(center: V3, radii: V3, segments: usize) -> Mesh {
    let n = clamp_segments(segments, 4);
    let rings = (n / 2).max(2);
    let profile: Vec<[f32; 2]> = (0..=rings)
        .map(|k| {
            let t = PI * k as f32 / rings as f32;
            [t.sin(), -t.cos()]
        })
        .collect();
    let r = radii.map(|x| clamp_size(x.abs()));
    let unit = lathe([0.0; 3], [0.0, 1.0, 0.0], &profile, n);
    finish(unit.scaled(r).translated(center))
}

/// Sphere with centre and radius.
pub fn sphere(center: V3, radius: f32, segments: usize) -> Mesh {
    let r = clamp_size(radius.abs());
    ellipsoid(center, [r, r, r], segments)
}

/// Capsule: a cylinder of radius `r` from `a` to `b` with hemispherical ends.
pub fn capsule(a: V3, b: V3, r: f32, segments: usize) -> Mesh {
    let n = clamp_segments(segments, 4);
    let r = clamp_size(r.abs());
    let len = distance(a, b);
    let axis = normalize_or(sub(b, a), [0.0, 1.0, 0.0]);
    let q = (n / 4).max(2);
    let mut profile = Vec::with_capacity(2 * q + 2);
    for k in 0..=q {
        let t = 0.5 * PI * k as f32 / q as f32;
        profile.push([r * t.sin(), -r * t.cos()]);
    }
    for k in 0..=q {
        let t = 0.5 * PI * k as f32 / q as f32;
        profile.push([r * t.cos(), len + r * t.sin()]);
    }
    lathe(a, axis, &profile, n)
}

// ---------------------------------------------------------------------------------------
// Tubes
// ---------------------------------------------------------------------------------------

/// Removes consecutive (and, for loops, wrap-around) duplicate points.
fn dedup_path(path: &[V3], radii: &[f32], closed: bool) -> (Vec<V3>, Vec<f32>) {
    let mut pts: Vec<V3> = Vec::with_capacity(path.len());
    let mut rs: Vec<f32> = Vec::with_capacity(path.len());
    for (i, &p) in path.iter().enumerate() {
        if !finite(p) {
            continue;
        }
        let r = radii.get(i).or(radii.last()).copied().unwrap_or(MIN_SIZE);
        if pts.last().is_some_and(|&q| distance(p, q) < 1e-6) {
            continue;
        }
        pts.push(p);
        rs.push(clamp_size(r.abs()));
    }
    if closed {
        while pts.len() > 1 && distance(pts[0], *pts.last().unwrap()) < 1e-6 {
            pts.pop();
            rs.pop();
        }
    }
    (pts, rs)
}

/// Rotates `x` by the minimal rotation taking unit `from` to unit `to`.
fn transport(x: V3, from: V3, to: V3) -> V3 {
    let axis = cross(from, to);
    let s = length(axis);
    let c = dot(from, to);
    if s < 1e-9 {
        return x;
    }
    rotate(x, scale(axis, 1.0 / s), s.atan2(c))
}

/// Core of the tube primitives: rings at every path point (mitred at bends), bridged,
/// capped at the ends of an open path.
fn tube_impl(path: &[V3], radii: &[f32], segments: usize, closed: bool) -> Mesh {
    let (pts, rs) = dedup_path(path, radii, closed);
    let np = pts.len();
    if np < 2 || (closed && np < 3) {
        return Mesh::new();
    }
    let n = clamp_segments(segments, 3);
    let nseg = if closed { np } else { np - 1 };
    let tangents: Vec<V3> = (0..nseg)
        .map(|s| normalize(sub(pts[(s + 1) % np], pts[s])))
        .collect();
    // Parallel-transported normal per segment.
    let mut normals = Vec::with_capacity(nseg);
    normals.push(any_perpendicular(tangents[0]));
    for s in 1..nseg {
        let prev: V3 = normals[s - 1];
        let t = transport(prev, tangents[s - 1], tangents[s]);
        // Re-orthogonalise against drift.
        let t = normalize(sub(t, scale(tangents[s], dot(t, tangents[s]))));
        normals.push(t);
    }
    if closed {
        // Distribute the holonomy twist so the loop closes smoothly.
        let back = transport(normals[nseg - 1], tangents[nseg - 1], tangents[0]);
        let b0 = cross(tangents[0], normals[0]);
        let twist = dot(back, b0).atan2(dot(back, normals[0]));
        for (s, nrm) in normals.iter_mut().enumerate() {
            *nrm = rotate(*nrm, tangents[s], -twist * s as f32 / nseg as f32);
        }
    }
    let mut mesh = Mesh::new();
    let mut rings = Vec::with_capacity(np);
    for i in 0..np {
        // Incoming segment (its frame defines the ring) and the mitre plane normal.
        let (seg_in, plane) = if closed {
            let si = (i + nseg - 1) % nseg;
            (si, normalize(add(tangents[si], tangents[i % nseg])))
        } else if i == 0 {
            (0, tangents[0])
        } else if i == np - 1 {
            (nseg - 1, tangents[nseg - 1])
        } else {
            (i - 1, normalize(add(tangents[i - 1], tangents[i])))
        };
        let t_in = tangents[seg_in];
        let n1 = normals[seg_in];
        let n2 = cross(t_in, n1);
        let denom = dot(t_in, plane).max(0.2);
        let c = pts[i];
        let first = mesh.positions.len() as u32;
        for k in 0..n {
            let a = TAU * k as f32 / n as f32;
            let (s, co) = a.sin_cos();
            let d = add(scale(n1, rs[i] * co), scale(n2, rs[i] * s));
            let off = dot(d, plane) / denom;
            mesh.push_vertex(add(c, sub(d, scale(t_in, off))));
        }
        rings.push(first);
    }
    for i in 0..nseg {
        bridge(&mut mesh, rings[i], rings[(i + 1) % np], n);
    }
    if !closed {
        let a0 = mesh.push_vertex(pts[0]);
        fan(&mut mesh, rings[0], a0, n);
        let a1 = mesh.push_vertex(pts[np - 1]);
        fan_end(&mut mesh, rings[np - 1], a1, n);
    }
    finish(mesh)
}

/// Round tube of constant radius swept along an open polyline, with flat end caps
/// (bent legs, lamp arms, railings). Bends are mitred; smooth curves need a finely
/// sampled path. Fewer than 2 distinct points give an empty mesh.
pub fn tube(path: &[V3], radius: f32, segments: usize) -> Mesh {
    tube_impl(path, &[radius], segments, false)
}

/// Like [`tube`] with a radius per path point (missing entries repeat the last one).
pub fn tube_radii(path: &[V3], radii: &[f32], segments: usize) -> Mesh {
    tube_impl(path, radii, segments, false)
}

/// Round tube along a closed polyline (the last point connects back to the first).
/// Fewer than 3 distinct points give an empty mesh.
pub fn tube_loop(path: &[V3], radius: f32, segments: usize) -> Mesh {
    tube_impl(path, &[radius], segments, true)
}

/// Torus around `axis` through `center`: ring radius `major`, tube radius `minor`.
pub fn torus(center: V3, axis: V3, major: f32, minor: f32, segments: usize) -> Mesh {
    let n = clamp_segments(segments, 6);
    let m = (n / 2).max(4);
    let major = clamp_size(major.abs());
    let minor = clamp_size(minor.abs()).min(0.99 * major);
    let profile: Vec<[f32; 2]> = (0..m)
        .map(|k| {
            let t = TAU * k as f32 / m as f32;
            [major + minor * t.cos(), minor * t.sin()]
        })
        .collect();
    lathe_loop(center, axis, &profile, n)
}

/// Partial torus (a bent round bar): the arc of radius `major` around `axis` through
/// `center`, starting in direction `start` (projected perpendicular to the axis) and
/// sweeping `angle` radians (right-hand rule about `axis`), with tube radius `minor` and
/// flat caps.
#[allow(clippy::too_many_arguments)]
pub fn torus_arc(
    center: V3,
    axis: V3,
    start: V3,
    major: f32,
    minor: f32,
    angle: f32,
    segments: usize,
) -> Mesh {
    let w = normalize(axis);
    let s0 = normalize_or(sub(start, scale(w, dot(start, w))), any_perpendicular(w));
    let major = clamp_size(major.abs());
    let steps = ((angle.abs() / TAU * segments as f32).ceil() as usize).clamp(2, 256);
    let path: Vec<V3> = (0..=steps)
        .map(|k| {
            let a = angle * k as f32 / steps as f32;
            add_scaled(center, rotate(s0, w, a), major)
        })
        .collect();
    tube(&path, minor, (segments / 2).max(6))
}

// ---------------------------------------------------------------------------------------
// Extrusion
// ---------------------------------------------------------------------------------------

/// The coordinate plane of an extruded polygon; the extrusion runs along the third axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// Polygon in (x, y), extruded along z.
    XY,
    /// Polygon in (y, z), extruded along x.
    YZ,
    /// Polygon in (x, z), extruded along y.
    XZ,
}

impl Plane {
    fn embed(self, p: [f32; 2], w: f32) -> V3 {
        match self {
            Plane::XY => [p[0], p[1], w],
            Plane::YZ => [w, p[0], p[1]],
            Plane::XZ => [p[0], w, p[1]],
        }
    }
}

fn area2(poly: &[[f32; 2]]) -> f32 {
    let mut a = 0.0;
    for i in 0..poly.len() {
        let p = poly[i];
        let q = poly[(i + 1) % poly.len()];
        a += p[0] * q[1] - q[0] * p[1];
    }
    a
}

fn cross2(o: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn in_triangle(p: [f32; 2], a: [f32; 2], b: [f32; 2], c: [f32; 2]) -> bool {
    cross2(a, b, p) >= 0.0 && cross2(b, c, p) >= 0.0 && cross2(c, a, p) >= 0.0
}

/// Ear-clipping triangulation of a simple CCW polygon; returns index triples (CCW).
/// Falls back to a fan for numerically difficult remainders.
pub fn triangulate_polygon(poly: &[[f32; 2]]) -> Vec<[usize; 3]> {
    let mut idx: Vec<usize> = (0..poly.len()).collect();
    let mut out = Vec::with_capacity(poly.len().saturating_sub(2));
    let mut guard = 0usize;
    while idx.len() > 3 && guard < 4 * poly.len() * poly.len() + 16 {
        guard += 1;
        let m = idx.len();
        let mut clipped = false;
        for k in 0..m {
            let (ia, ib, ic) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
            let (a, b, c) = (poly[ia], poly[ib], poly[ic]);
            if cross2(a, b, c) <= 1e-12 {
                continue;
            }
            let blocked = idx.iter().any(|&j| {
                j != ia
                    && j != ib
                    && j != ic
                    && poly[j] != a
                    && poly[j] != b
                    && poly[j] != c
                    && in_triangle(poly[j], a, b, c)
            });
            if !blocked {
                out.push([ia, ib, ic]);
                idx.remove(k);
                clipped = true;
                break;
            }
        }
        if !clipped {
            break;
        }
    }
    if idx.len() >= 3 {
        for k in 1..idx.len() - 1 {
            out.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    out
}

/// Cleans a 2D polygon: drops non-finite, repeated and collinear points; makes it CCW.
fn clean_polygon(polygon: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut pts: Vec<[f32; 2]> = Vec::with_capacity(polygon.len());
    for &p in polygon {
        if !(p[0].is_finite() && p[1].is_finite()) {
            continue;
        }
        if pts
            .last()
            .is_some_and(|q: &[f32; 2]| (q[0] - p[0]).abs() + (q[1] - p[1]).abs() < 1e-7)
        {
            continue;
        }
        pts.push(p);
    }
    while pts.len() > 1 {
        let (a, b) = (pts[0], *pts.last().unwrap());
        if (a[0] - b[0]).abs() + (a[1] - b[1]).abs() < 1e-7 {
            pts.pop();
        } else {
            break;
        }
    }
    // Remove collinear points.
    let mut changed = true;
    while changed && pts.len() > 3 {
        changed = false;
        let m = pts.len();
        for k in 0..m {
            let (a, b, c) = (pts[(k + m - 1) % m], pts[k], pts[(k + 1) % m]);
            let scale2 = ((c[0] - a[0]).abs() + (c[1] - a[1]).abs()).max(1e-12);
            if cross2(a, b, c).abs() < 1e-9 * scale2 * scale2 {
                pts.remove(k);
                changed = true;
                break;
            }
        }
    }
    if area2(&pts) < 0.0 {
        pts.reverse();
    }
    pts
}

/// Prism: the simple polygon `polygon` (2D, any orientation, convex or not) in `plane`,
/// extruded along the plane's third axis from `lo` to `hi`. For wing plan-forms, side
/// panels, gables. Fewer than 3 usable points give an empty mesh.
pub fn extrude(polygon: &[[f32; 2]], plane: Plane, lo: f32, hi: f32) -> Mesh {
    let pts = clean_polygon(polygon);
    if pts.len() < 3 || area2(&pts).abs() < 1e-12 {
        return Mesh::new();
    }
    let (mut lo, mut hi) = (lo.min(hi), lo.max(hi));
    if hi - lo < MIN_SIZE {
        hi = lo + MIN_SIZE;
    }
    if !(lo.is_finite() && hi.is_finite()) {
        lo = 0.0;
        hi = MIN_SIZE;
    }
    let n = pts.len() as u32;
    let mut mesh = Mesh::new();
    for &p in &pts {
        mesh.push_vertex(plane.embed(p, lo));
    }
    for &p in &pts {
        mesh.push_vertex(plane.embed(p, hi));
    }
    for t in triangulate_polygon(&pts) {
        let [a, b, c] = t.map(|i| i as u32);
        mesh.push_triangle(a + n, b + n, c + n);
        mesh.push_triangle(a, c, b);
    }
    for k in 0..n {
        let k1 = (k + 1) % n;
        mesh.push_triangle(k, k1, k1 + n);
        mesh.push_triangle(k, k1 + n, k + n);
    }
    finish(mesh)
}

// ---------------------------------------------------------------------------------------
// Lofts
// ---------------------------------------------------------------------------------------

/// A closed cross-section: `n` points of the superellipse
/// `|x/a|^e + |y/b|^e = 1` in the plane spanned by `u` (semi-axis `a`) and `v` (semi-axis
/// `b`) around `center`. `exponent` 2 is an ellipse, larger values approach a rectangle
/// with rounded corners (4–6 suits car bodies and hulls), values below 2 a diamond.
pub fn superellipse(center: V3, u: V3, v: V3, a: f32, b: f32, exponent: f32, n: usize) -> Vec<V3> {
    let n = clamp_segments(n, 3);
    let e = if exponent.is_finite() {
        exponent.clamp(0.5, 50.0)
    } else {
        2.0
    };
    let p = 2.0 / e;
    let (u, v) = (normalize(u), normalize(v));
    (0..n)
        .map(|k| {
            let t = TAU * k as f32 / n as f32;
            let (s, c) = t.sin_cos();
            let x = a * c.signum() * c.abs().powf(p);
            let y = b * s.signum() * s.abs().powf(p);
            add(center, add(scale(u, x), scale(v, y)))
        })
        .collect()
}

/// A circular cross-section of `n` points with normal `axis`.
pub fn circle_section(center: V3, axis: V3, r: f32, n: usize) -> Vec<V3> {
    let (u, v, _) = axis_frame(axis);
    superellipse(center, u, v, r, r, 2.0, n)
}

/// Resamples a closed polyline to `n` points evenly spaced by arc length, starting at its
/// first point.
pub fn resample_closed(points: &[V3], n: usize) -> Vec<V3> {
    let m = points.len();
    if m == 0 || n == 0 {
        return Vec::new();
    }
    if m == 1 {
        return vec![points[0]; n];
    }
    let mut cum = Vec::with_capacity(m + 1);
    cum.push(0.0f32);
    for i in 0..m {
        let l = distance(points[i], points[(i + 1) % m]);
        cum.push(cum[i] + l);
    }
    let total = cum[m];
    if total <= 0.0 {
        return vec![points[0]; n];
    }
    let mut out = Vec::with_capacity(n);
    let mut seg = 0;
    for k in 0..n {
        let s = total * k as f32 / n as f32;
        while seg + 1 < m && cum[seg + 1] <= s {
            seg += 1;
        }
        let l = cum[seg + 1] - cum[seg];
        let t = if l > 0.0 { (s - cum[seg]) / l } else { 0.0 };
        out.push(lerp(points[seg], points[(seg + 1) % m], t));
    }
    out
}

/// Loft (skin) through a sequence of closed cross-sections, in order, closed at both
/// ends: fuselages, hulls, car bodies, cushions. Sections with more than one point are
/// resampled by arc length to a common count (the largest) when their counts differ;
/// corresponding points should start at a corresponding place (e.g. all at the top) and
/// run in the same rotational sense. A first or last section of a single point is an
/// apex (nose / tail); otherwise the ends are closed by fans around the section
/// centroid, which suits sections that are star-shaped about their centroid. Fewer than
/// two usable sections give an empty mesh.
pub fn loft(sections: &[Vec<V3>]) -> Mesh {
    let secs: Vec<&Vec<V3>> = sections
        .iter()
        .filter(|s| !s.is_empty() && s.iter().all(|p| finite(*p)))
        .collect();
    if secs.len() < 2 {
        return Mesh::new();
    }
    let last = secs.len() - 1;
    // Interior single-point sections cannot be skinned: skip them.
    let secs: Vec<&Vec<V3>> = secs
        .iter()
        .enumerate()
        .filter(|(i, s)| s.len() >= 3 || ((*i == 0 || *i == last) && s.len() == 1))
        .map(|(_, s)| *s)
        .collect();
    let rings: Vec<&Vec<V3>> = secs.iter().copied().filter(|s| s.len() >= 3).collect();
    if rings.is_empty() || secs.len() < 2 {
        return Mesh::new();
    }
    let n = rings.iter().map(|s| s.len()).max().unwrap_or(3).min(1024);
    let mut mesh = Mesh::new();
    let mut prev: Option<u32> = None;
    let mut start_apex: Option<u32> = None;
    let mut first_ring: Option<u32> = None;
    let nsec = secs.len();
    for (i, s) in secs.iter().enumerate() {
        if s.len() == 1 {
            let v = mesh.push_vertex(s[0]);
            if i == 0 {
                start_apex = Some(v);
            } else if let Some(pr) = prev {
                fan_end(&mut mesh, pr, v, n);
            }
            continue;
        }
        let pts = if s.len() == n {
            (*s).clone()
        } else {
            resample_closed(s, n)
        };
        let ring = mesh.positions.len() as u32;
        mesh.positions.extend_from_slice(&pts);
        match prev {
            None => {
                first_ring = Some(ring);
                if let Some(a) = start_apex {
                    fan(&mut mesh, ring, a, n);
                }
            }
            Some(pr) => bridge(&mut mesh, pr, ring, n),
        }
        prev = Some(ring);
    }
    // Flat caps where no apex closes an end.
    let centroid = |mesh: &Mesh, ring: u32| -> V3 {
        let mut c = [0.0f32; 3];
        for k in 0..n {
            c = add(c, mesh.positions[ring as usize + k]);
        }
        scale(c, 1.0 / n as f32)
    };
    if start_apex.is_none()
        && let Some(r0) = first_ring
    {
        let c = centroid(&mesh, r0);
        let v = mesh.push_vertex(c);
        fan(&mut mesh, r0, v, n);
    }
    if secs[nsec - 1].len() != 1
        && let Some(rl) = prev
    {
        let c = centroid(&mesh, rl);
        let v = mesh.push_vertex(c);
        fan_end(&mut mesh, rl, v, n);
    }
    if rings.len() == 1 && start_apex.is_none() && secs[nsec - 1].len() != 1 {
        // A single ring with flat caps on both sides would be a zero-volume sheet.
        return Mesh::new();
    }
    finish(mesh)
}

// ---------------------------------------------------------------------------------------
// Composite parts shared by the furniture classes
// ---------------------------------------------------------------------------------------

/// Cross-section and profile style of a furniture leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegStyle {
    /// Constant square section.
    Square,
    /// Square section tapering from top to bottom width.
    TaperedSquare,
    /// Constant round section.
    Round,
    /// Round section tapering from top to bottom width.
    TaperedRound,
    /// Lathe-turned profile with beads and a bulb.
    Turned,
}

impl LegStyle {
    /// All styles, for random choice.
    pub const ALL: [LegStyle; 5] = [
        LegStyle::Square,
        LegStyle::TaperedSquare,
        LegStyle::Round,
        LegStyle::TaperedRound,
        LegStyle::Turned,
    ];
}

/// Horizontal square cross-section (4 points, consistent start and sense) of half side `h`.
fn square_section(c: V3, h: f32) -> Vec<V3> {
    vec![
        add(c, [-h, 0.0, -h]),
        add(c, [h, 0.0, -h]),
        add(c, [h, 0.0, h]),
        add(c, [-h, 0.0, h]),
    ]
}

/// A slanted prism with horizontal `wx × wz` rectangular sections from `bottom` to
/// `top` (sheared, not rotated: both end faces stay horizontal, so a post standing on the
/// floor touches it with its whole foot).
pub fn slanted_prism(bottom: V3, top: V3, wx: f32, wz: f32) -> Mesh {
    let (hx, hz) = (0.5 * clamp_size(wx), 0.5 * clamp_size(wz));
    let rect = |c: V3| {
        vec![
            add(c, [-hx, 0.0, -hz]),
            add(c, [hx, 0.0, -hz]),
            add(c, [hx, 0.0, hz]),
            add(c, [-hx, 0.0, hz]),
        ]
    };
    loft(&[rect(bottom), rect(top)])
}

/// A leg from `top` to `bottom` (usually the floor point) of the given style; widths are
/// full side lengths / diameters at the two ends (the non-tapered styles use
/// `top_width`). Square legs keep horizontal sections, so splayed legs stay upright
/// prisms in plan.
pub fn leg(style: LegStyle, top: V3, bottom: V3, top_width: f32, bottom_width: f32) -> Mesh {
    let wt = clamp_size(top_width);
    let wb = clamp_size(bottom_width);
    match style {
        LegStyle::Square => loft(&[
            square_section(bottom, 0.5 * wt),
            square_section(top, 0.5 * wt),
        ]),
        LegStyle::TaperedSquare => loft(&[
            square_section(bottom, 0.5 * wb),
            square_section(top, 0.5 * wt),
        ]),
        LegStyle::Round | LegStyle::TaperedRound | LegStyle::Turned => {
            let (rt, rb) = if style == LegStyle::Round {
                (0.5 * wt, 0.5 * wt)
            } else {
                (0.5 * wt, 0.5 * wb)
            };
            let h = top[1] - bottom[1];
            if h.abs() < 0.05 * distance(top, bottom) || h.abs() < MIN_SIZE {
                // A (nearly) horizontal leg: plain round bar along its axis.
                return frustum(bottom, top, rb, rt, 12);
            }
            let len = h.abs();
            let profile: Vec<[f32; 2]> = if style == LegStyle::Turned {
                let rb = rb.min(rt);
                vec![
                    [rb * 0.85, 0.0],
                    [rb, 0.04 * len],
                    [rb * 0.75, 0.1 * len],
                    [rb * 0.8, 0.3 * len],
                    [rt * 0.95, 0.45 * len],
                    [rt * 1.1, 0.55 * len],
                    [rt * 0.7, 0.68 * len],
                    [rt * 0.9, 0.76 * len],
                    [rt * 0.75, 0.82 * len],
                    [rt, 0.86 * len],
                    [rt, len],
                ]
            } else {
                vec![[rb, 0.0], [rt, len]]
            };
            // Built upright, then sheared so both end faces stay horizontal.
            let upright = lathe([0.0; 3], [0.0, 1.0, 0.0], &profile, 12);
            let (dx, dz) = (top[0] - bottom[0], top[2] - bottom[2]);
            // Profile height 0 is the `bottom` end; a leg whose `top` is lower is built
            // mirrored in y (winding flipped to stay outward).
            let sign = h.signum();
            let mut m = upright;
            m.transform(|p| {
                let u = p[1] / len;
                [
                    bottom[0] + p[0] + dx * u,
                    bottom[1] + sign * p[1],
                    bottom[2] + p[2] + dz * u,
                ]
            });
            if sign < 0.0 {
                flip_winding(&mut m);
            }
            m
        }
    }
}

/// A bar handle on a front face (facing +z) centred at `center` (on the face): a round
/// bar of `length` (horizontal when `horizontal`, else vertical), standing `offset` in
/// front of the face on two posts.
pub fn bar_handle(center: V3, length: f32, horizontal: bool, offset: f32) -> Mesh {
    let dir = if horizontal {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let half = 0.5 * clamp_size(length);
    let off = clamp_size(offset);
    let r = (0.12 * off).max(0.004).min(0.5 * half);
    let front = add(center, [0.0, 0.0, off]);
    let mut b = Builder::new();
    b.add(cylinder(
        add_scaled(front, dir, -half),
        add_scaled(front, dir, half),
        r,
        8,
    ));
    for s in [-1.0f32, 1.0] {
        let p = add_scaled(center, dir, s * 0.8 * half);
        b.add(cylinder(
            add(p, [0.0, 0.0, -0.5 * off]),
            add(p, [0.0, 0.0, off]),
            0.8 * r,
            6,
        ));
    }
    b.finish()
}

/// A round knob on a front face (facing +z) centred at `center`, of diameter `size`.
pub fn knob(center: V3, size: f32) -> Mesh {
    let s = clamp_size(size);
    let mut b = Builder::new();
    b.add(cylinder(
        add(center, [0.0, 0.0, -0.3 * s]),
        add(center, [0.0, 0.0, 0.5 * s]),
        0.22 * s,
        8,
    ));
    b.add(sphere(add(center, [0.0, 0.0, 0.6 * s]), 0.5 * s, 10));
    b.finish()
}

/// An annular sector in the xz plane extruded along y from `y0` to `y1`: a curved wall
/// (e.g. a shell back) around the vertical axis through `center` (`center[1]` ignored),
/// with mean radius `radius`, `thickness`, spanning angles `a0..a1` measured from +z
/// towards +x (so `a ≈ π` is the back, −z).
#[allow(clippy::too_many_arguments)]
pub fn curved_wall(
    center: V3,
    radius: f32,
    thickness: f32,
    a0: f32,
    a1: f32,
    y0: f32,
    y1: f32,
    segments: usize,
) -> Mesh {
    let n = clamp_segments(segments, 2);
    let ro = clamp_size(radius) + 0.5 * clamp_size(thickness);
    let ri = (clamp_size(radius) - 0.5 * clamp_size(thickness)).max(MIN_SIZE);
    let mut poly = Vec::with_capacity(2 * n + 2);
    for k in 0..=n {
        let a = a0 + (a1 - a0) * k as f32 / n as f32;
        poly.push([center[0] + ro * a.sin(), center[2] + ro * a.cos()]);
    }
    for k in (0..=n).rev() {
        let a = a0 + (a1 - a0) * k as f32 / n as f32;
        poly.push([center[0] + ri * a.sin(), center[2] + ri * a.cos()]);
    }
    extrude(&poly, Plane::XZ, y0, y1)
}

/// Points of a rounded rectangle (corner radius `r`, `arc` points per corner) of size
/// `w × h` centred at the origin, counter-clockwise: 2D outlines for [`extrude`].
pub fn rounded_rect(w: f32, h: f32, r: f32, arc: usize) -> Vec<[f32; 2]> {
    let (hw, hh) = (0.5 * clamp_size(w), 0.5 * clamp_size(h));
    let r = r.max(0.0).min(hw.min(hh) * 0.999);
    let arc = arc.clamp(1, 32);
    let mut pts = Vec::with_capacity(4 * (arc + 1));
    let corners = [
        [hw - r, hh - r],
        [-(hw - r), hh - r],
        [-(hw - r), -(hh - r)],
        [hw - r, -(hh - r)],
    ];
    for (ci, c) in corners.iter().enumerate() {
        for k in 0..=arc {
            let a = 0.5 * PI * (ci as f32 + k as f32 / arc as f32);
            pts.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
        }
    }
    pts
}

/// Points of an ellipse with semi-axes `a`, `b` around `(cx, cy)`, counter-clockwise.
pub fn ellipse_2d(cx: f32, cy: f32, a: f32, b: f32, n: usize) -> Vec<[f32; 2]> {
    let n = clamp_segments(n, 3);
    (0..n)
        .map(|k| {
            let t = TAU * k as f32 / n as f32;
            [cx + a * t.cos(), cy + b * t.sin()]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_closed_outward(name: &str, m: &Mesh, expected_volume: Option<f64>) {
        assert!(!m.is_empty(), "{name}: empty");
        m.validate().unwrap();
        assert!(is_closed(m), "{name}: not closed / inconsistently oriented");
        let v = signed_volume(m);
        assert!(v > 0.0, "{name}: signed volume {v} not positive");
        if let Some(e) = expected_volume {
            let rel = (v - e).abs() / e;
            assert!(
                rel < 0.05,
                "{name}: volume {v}, expected {e} (rel err {rel})"
            );
        }
    }

    #[test]
    fn boxes_are_closed_with_exact_volume() {
        let b = cuboid([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]);
        assert_eq!(b.triangle_count(), 12);
        check_closed_outward("cuboid", &b, Some(6.0));
        let b = cuboid([1.0, 2.0, 3.0], [0.0, 0.0, 0.0]);
        check_closed_outward("cuboid reversed corners", &b, Some(6.0));
        let c = cuboid_centered([1.0, 1.0, 1.0], [2.0, 0.5, 1.0]);
        check_closed_outward("cuboid_centered", &c, Some(1.0));
        let (lo, hi) = c.bounds().unwrap();
        assert!((lo[0] - 0.0).abs() < 1e-6 && (hi[1] - 1.25).abs() < 1e-6);
        let o = oriented_box(
            [0.0; 3],
            [1.0, 0.5, 0.25],
            [[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        );
        check_closed_outward("oriented_box", &o, Some(1.0));
        // Left-handed axes still give an outward box.
        let o = oriented_box(
            [0.0; 3],
            [1.0, 0.5, 0.25],
            [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]],
        );
        check_closed_outward("oriented_box left-handed", &o, Some(1.0));
        let bm = beam([0.0, 0.0, 0.0], [0.0, 0.0, 2.0], 0.1, 0.2, [0.0, 1.0, 0.0]);
        check_closed_outward("beam", &bm, Some(0.04));
        let (lo, hi) = bm.bounds().unwrap();
        assert!((hi[1] - lo[1] - 0.2).abs() < 1e-5 && (hi[0] - lo[0] - 0.1).abs() < 1e-5);
    }

    #[test]
    fn rounded_box_volume_and_bounds() {
        let (w, h, d, r) = (2.0f64, 1.0f64, 0.5f64, 0.2f64);
        let m = rounded_box([0.0; 3], [w as f32, h as f32, d as f32], r as f32, 4);
        // Exact volume of a rounded box (Minkowski sum of inner box and sphere).
        let (a, b, c) = (w - 2.0 * r, h - 2.0 * r, d - 2.0 * r);
        let exact = a * b * c
            + 2.0 * r * (a * b + b * c + a * c)
            + std::f64::consts::PI * r * r * (a + b + c)
            + 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        check_closed_outward("rounded_box", &m, Some(exact));
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - 1.0).abs() < 1e-5 && (lo[2] + 0.25).abs() < 1e-5);
        // Radius as large as the thinnest half side still closes.
        let m = rounded_box([0.0; 3], [1.0, 0.2, 1.0], 1.0, 3);
        check_closed_outward("rounded_box full radius", &m, None);
        assert!(m.triangle_count() < 2000);
    }

    #[test]
    fn revolution_primitives() {
        let pi = std::f64::consts::PI;
        let c = cylinder([0.0, 0.0, 0.0], [1.0, 1.0, 0.0], 0.1, 64);
        check_closed_outward("cylinder", &c, Some(pi * 0.01 * 2f64.sqrt()));
        let f = frustum([0.0; 3], [0.0, 0.0, -2.0], 0.5, 0.25, 64);
        check_closed_outward(
            "frustum",
            &f,
            Some(pi * 2.0 / 3.0 * (0.25 + 0.125 + 0.0625)),
        );
        let k = cone([0.0; 3], [0.0, 3.0, 0.0], 1.0, 96);
        check_closed_outward("cone", &k, Some(pi));
        let s = sphere([1.0, 2.0, 3.0], 0.5, 64);
        check_closed_outward("sphere", &s, Some(4.0 / 3.0 * pi * 0.125));
        let e = ellipsoid([0.0; 3], [1.0, 0.5, 0.25], 64);
        check_closed_outward("ellipsoid", &e, Some(4.0 / 3.0 * pi * 0.125));
        let cap = capsule([0.0; 3], [0.0, 0.0, 1.0], 0.2, 48);
        check_closed_outward("capsule", &cap, Some(pi * 0.04 + 4.0 / 3.0 * pi * 0.008));
        let t = torus([0.0; 3], [0.0, 0.0, 1.0], 1.0, 0.25, 64);
        check_closed_outward("torus", &t, Some(2.0 * pi * pi * 1.0 * 0.0625));
        let ta = torus_arc([0.0; 3], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], 1.0, 0.1, PI, 64);
        check_closed_outward("torus_arc", &ta, Some(pi * 0.01 * pi));
        // A lathe profile given top to bottom is still outward.
        let l = lathe(
            [0.0; 3],
            [0.0, 1.0, 0.0],
            &[[0.0, 1.0], [0.5, 0.5], [0.3, 0.0]],
            32,
        );
        check_closed_outward("lathe reversed", &l, None);
        // A thin-walled shade (closed profile loop).
        let shade = lathe_loop(
            [0.0; 3],
            [0.0, 1.0, 0.0],
            &[[0.3, 0.0], [0.15, 0.3], [0.16, 0.3], [0.31, 0.0]],
            32,
        );
        check_closed_outward("lathe_loop", &shade, None);
        assert!(lathe([0.0; 3], [0.0, 1.0, 0.0], &[[1.0, 0.0]], 8).is_empty());
    }

    #[test]
    fn tubes_are_closed_and_keep_their_radius() {
        let pi = std::f64::consts::PI;
        let path = [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 1.0, 1.0],
        ];
        let t = tube(&path, 0.05, 16);
        check_closed_outward(
            "tube",
            &t,
            Some(3.0 * pi * 0.0025 * (16.0 * (pi / 16.0).sin() * (pi / 16.0).cos() / pi)),
        );
        // Every ring vertex of a straight segment lies at the radius from the axis.
        let straight = tube(&[[0.0; 3], [0.0, 0.0, 2.0]], 0.3, 12);
        for p in &straight.positions {
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!(r < 1e-5 || (r - 0.3).abs() < 1e-4, "radius {r}");
        }
        let varying = tube_radii(&path, &[0.1, 0.05, 0.05, 0.02], 12);
        check_closed_outward("tube_radii", &varying, None);
        let square = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
        ];
        let lp = tube_loop(&square, 0.05, 12);
        check_closed_outward("tube_loop", &lp, Some(4.0 * pi * 0.0025 * 0.974));
        // A non-planar closed loop (twist correction).
        let helix: Vec<V3> = (0..24)
            .map(|k| {
                let a = TAU * k as f32 / 24.0;
                [a.cos(), 0.3 * (2.0 * a).sin(), a.sin()]
            })
            .collect();
        check_closed_outward("tube_loop 3d", &tube_loop(&helix, 0.05, 10), None);
        assert!(tube(&[[0.0; 3], [0.0; 3]], 0.1, 8).is_empty());
    }

    #[test]
    fn extrusion_handles_concave_polygons() {
        // An L shape, clockwise.
        let l = [
            [0.0, 0.0],
            [0.0, 2.0],
            [1.0, 2.0],
            [1.0, 1.0],
            [2.0, 1.0],
            [2.0, 0.0],
        ];
        for plane in [Plane::XY, Plane::YZ, Plane::XZ] {
            let m = extrude(&l, plane, 0.0, 0.5);
            check_closed_outward("extrude L", &m, Some(1.5));
        }
        let tri = extrude(
            &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]],
            Plane::XY,
            1.0,
            -1.0,
        );
        check_closed_outward("extrude triangle", &tri, Some(1.0));
        assert!(extrude(&[[0.0, 0.0], [1.0, 0.0]], Plane::XY, 0.0, 1.0).is_empty());
    }

    #[test]
    fn lofts_close_with_caps_or_apexes() {
        let sec = |z: f32, r: f32| circle_section([0.0, 0.0, z], [0.0, 0.0, 1.0], r, 48);
        let m = loft(&[sec(0.0, 1.0), sec(1.0, 1.0), sec(2.0, 1.0)]);
        check_closed_outward(
            "loft cylinder",
            &m,
            Some(2.0 * std::f64::consts::PI * 0.997),
        );
        let m = loft(&[
            vec![[0.0, 0.0, -1.0]],
            sec(0.0, 0.5),
            sec(1.0, 0.3),
            vec![[0.0, 0.0, 2.0]],
        ]);
        check_closed_outward("loft nose/tail", &m, None);
        // Different point counts are resampled.
        let box_sec = superellipse(
            [0.0, 0.0, 3.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            1.0,
            0.5,
            8.0,
            20,
        );
        let m = loft(&[sec(0.0, 0.5), box_sec]);
        check_closed_outward("loft resampled", &m, None);
        assert!(loft(&[sec(0.0, 1.0)]).is_empty());
    }

    #[test]
    fn transforms_keep_orientation() {
        let base = cuboid([0.0; 3], [1.0, 2.0, 3.0]);
        let m = base.clone().mirrored_x();
        check_closed_outward("mirrored", &m, Some(6.0));
        assert!((m.bounds().unwrap().0[0] + 1.0).abs() < 1e-6);
        let m = base.clone().scaled([2.0, -1.0, 1.0]);
        check_closed_outward("scaled negative", &m, Some(12.0));
        let m = base
            .clone()
            .rotated_y(0.7)
            .rotated_about([1.0, 0.0, 0.0], [1.0, 1.0, 0.0], 1.1);
        check_closed_outward("rotated", &m, Some(6.0));
        let m = base
            .clone()
            .rotated_z(FRAC_PI_2_TEST)
            .translated([5.0, 0.0, 0.0]);
        let (lo, hi) = m.bounds().unwrap();
        assert!(
            (lo[0] - 3.0).abs() < 1e-5 && (hi[0] - 5.0).abs() < 1e-5 && (hi[1] - 1.0).abs() < 1e-5
        );
        let mut b = Builder::new();
        b.add_mirrored_x(base.clone().translated([1.0, 0.0, 0.0]));
        b.add(Mesh::new());
        b.add_copies(
            sphere([0.0; 3], 0.1, 8),
            &[[0.0, 5.0, 0.0], [0.0, 6.0, 0.0]],
        );
        let m = b.finish();
        assert!(is_closed(&m));
        assert!(signed_volume(&m) > 12.0);
        let (lo, hi) = m.bounds().unwrap();
        assert!((lo[0] + 2.0).abs() < 1e-6 && (hi[0] - 2.0).abs() < 1e-6);
    }

    const FRAC_PI_2_TEST: f32 = std::f32::consts::FRAC_PI_2;

    #[test]
    fn composite_parts_are_closed_and_outward() {
        for style in LegStyle::ALL {
            let m = leg(style, [0.1, 0.45, 0.1], [0.15, 0.0, 0.12], 0.04, 0.025);
            check_closed_outward("leg", &m, None);
            let (lo, hi) = m.bounds().unwrap();
            assert!(
                lo[1].abs() < 1e-4 && (hi[1] - 0.45).abs() < 1e-4,
                "{style:?}: {lo:?} {hi:?}"
            );
        }
        for style in LegStyle::ALL {
            // Upside down (hanging) legs are outward too.
            let m = leg(style, [0.0, 0.0, 0.0], [0.1, 0.5, 0.0], 0.04, 0.02);
            check_closed_outward("hanging leg", &m, None);
        }
        let m = leg(
            LegStyle::TaperedRound,
            [0.0, 0.3, 0.0],
            [0.0, 0.0, 0.0],
            0.06,
            0.02,
        );
        let pi = std::f64::consts::PI;
        // A frustum over a regular 12-gon: area factor 12 sin(30°) / (2π) = 3/π.
        let exact = 3.0 / pi * pi * 0.3 / 3.0 * (0.03f64 * 0.03 + 0.03 * 0.01 + 0.01 * 0.01);
        check_closed_outward("tapered round leg", &m, Some(exact));
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - 0.03).abs() < 1e-4 && lo[1].abs() < 1e-6);
        // Square legs keep their width exactly; a slanted prism keeps horizontal ends.
        let m = leg(LegStyle::Square, [0.0, 1.0, 0.0], [0.0; 3], 0.1, 0.1);
        check_closed_outward("square leg", &m, Some(0.01));
        let m = slanted_prism([0.0; 3], [0.5, 1.0, 0.0], 0.1, 0.2);
        check_closed_outward("slanted prism", &m, Some(0.02));
        assert!(
            m.positions
                .iter()
                .all(|p| p[1].abs() < 1e-6 || (p[1] - 1.0).abs() < 1e-6)
        );
        check_closed_outward("bar handle", &bar_handle([0.0; 3], 0.2, true, 0.03), None);
        check_closed_outward("knob", &knob([0.0; 3], 0.03), None);
        let pi = std::f64::consts::PI;
        let wall = curved_wall([0.0; 3], 1.0, 0.1, 0.5 * PI, 1.5 * PI, 0.0, 0.5, 32);
        // Annular sector: angle · mean radius · thickness · height.
        check_closed_outward("curved wall", &wall, Some(pi * 1.0 * 0.1 * 0.5 * 0.999));
        let rr = rounded_rect(2.0, 1.0, 0.25, 6);
        let exact = 2.0 - (4.0 - pi) * 0.0625;
        check_closed_outward(
            "rounded rect",
            &extrude(&rr, Plane::XZ, 0.0, 1.0),
            Some(exact),
        );
        let el = extrude(&ellipse_2d(0.0, 0.0, 1.0, 0.5, 64), Plane::XY, 0.0, 1.0);
        check_closed_outward("ellipse", &el, Some(pi * 0.5 * 0.998));
    }

    #[test]
    fn degenerate_parameters_do_not_panic() {
        assert!(cylinder([0.0; 3], [0.0; 3], 0.0, 0).validate().is_ok());
        assert!(sphere([f32::NAN; 3], 1.0, 8).is_empty());
        assert!(
            rounded_box([0.0; 3], [0.0, 0.0, 0.0], 1.0, 0)
                .validate()
                .is_ok()
        );
        assert!(loft(&[]).is_empty());
        assert!(tube_loop(&[[0.0; 3], [1.0, 0.0, 0.0]], 0.1, 8).is_empty());
        let m = cylinder([0.0; 3], [0.0; 3], 0.0, 0);
        assert!(is_closed(&m));
    }
}
