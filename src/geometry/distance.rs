//! Exact point–triangle distances and exact truncated unsigned distance fields.
//!
//! [`exact_df`] computes, for every voxel centre of a `dim³` grid over the object-frame
//! cube `[0, 32]³`, the Euclidean distance to the nearest point of the mesh surface (not
//! to a voxelisation of it), in voxel units of that grid, truncated at
//! [`TRUNCATION`]: a value of exactly [`TRUNCATION`] means "at least that far".
//!
//! # Algorithm
//!
//! Only voxels within the truncation radius `r` of a triangle's bounding box can get a
//! value below the truncation, so the work is driven by the triangles:
//!
//! 1. The triangles are put in Morton order of their centroids and a binary hierarchy
//!    of bounding boxes is built over that order (once per mesh, shared by all levels
//!    in [`exact_df_levels`]).
//! 2. Per level, the hierarchy is cut into *clusters*: single triangles, or nodes of at
//!    most 16 triangles whose box is at most 2 voxels long. Clusters are bucketed by
//!    the z-planes their boxes grown by `r` touch (a counting sort, deterministic).
//! 3. The z-planes are processed in parallel (rayon), each owning its slice of the
//!    output and keeping per-voxel minima of squared distances. A single triangle
//!    visits the rows and x-runs of voxels within `r` of both its box and its plane;
//!    a cluster visits those within `r` of its box and, where the box can beat a
//!    voxel's current minimum, tests its triangles.
//! 4. Before a triangle gets an exact test it must pass lower bounds — its bounding
//!    box, its plane and its bounding sphere must all be nearer than the current
//!    minimum. Each plane is swept twice, first with a quarter of `r`, so that voxels
//!    near the surface have a tight minimum before the full sweep and the bounds skip
//!    most triangles.
//!
//! Every value below the truncation is the distance to the nearest triangle (the
//! bounds only skip triangles that cannot be nearer), and the result is deterministic:
//! each plane is computed by one thread in a fixed order, whatever the thread count.
//!
//! # Precision
//!
//! Inputs are `f32` and converted exactly to `f64`; all distance arithmetic runs in
//! `f64`. A triangle is measured in its own orthonormal frame (in-plane axes and unit
//! normal): the squared distance is the squared height above its plane plus the squared
//! in-plane distance to the 2D triangle — zero inside, else the nearest of the three
//! edge segments. This gives the same closest points as Ericson's Voronoi-region test
//! (*Real-Time Collision Detection*, §5.1.5, which the tests use as a reference), but
//! its inside test is a 2D edge test in orthonormal coordinates, well conditioned for
//! needles and slivers, where the region test's differences of products lose their
//! sign. Triangles with (numerically) zero area are measured to their three edge
//! segments, which is exact for collinear or coincident corners.

use rayon::prelude::*;

use crate::conventions::{FRAME_SIZE, TRUNCATION, voxel_center, voxel_size};
use crate::grid::Grid;
use crate::mesh::{Mesh, MeshError};

/// The largest resolution (voxels per side) [`exact_df`] accepts: 1024³ `f32` values are
/// already 4 GiB.
pub const MAX_DF_DIM: usize = 1024;

/// Why a distance field could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum ExactDfError {
    /// The mesh failed [`Mesh::validate`].
    #[error("cannot compute a distance field of an invalid mesh: {0}")]
    InvalidMesh(#[from] MeshError),
    /// The requested resolution is zero or larger than [`MAX_DF_DIM`].
    #[error("distance field resolution {0} is out of range (1..={MAX_DF_DIM} voxels per side)")]
    Resolution(usize),
}

/// Squared Euclidean distance from `p` to the closest point of the triangle `tri`
/// (interior, edges and corners included).
///
/// Exact up to `f64` rounding of the `f32` inputs' arithmetic; robust for needles,
/// slivers and fully degenerate triangles (collinear or coincident corners, where the
/// triangle is the segment or point they span).
pub fn point_triangle_distance_sq(p: [f32; 3], tri: &[[f32; 3]; 3]) -> f32 {
    PreparedTriangle::new(tri).distance_sq(widen(p)) as f32
}

/// The exact unsigned distance field of `mesh` (object frame) on the `dim³` grid,
/// in voxel units of that grid, truncated at [`TRUNCATION`].
///
/// Voxel `(i, j, k)` holds the distance from its centre
/// ([`voxel_center`]`(dim, i, j, k)`) to the nearest triangle, divided by
/// [`voxel_size`]`(dim)`; values at or above [`TRUNCATION`] are stored as exactly
/// [`TRUNCATION`]. A mesh without triangles gives an all-[`TRUNCATION`] grid.
///
/// Fails when the mesh is invalid ([`Mesh::validate`]) or `dim` is not in
/// `1..=`[`MAX_DF_DIM`].
pub fn exact_df(mesh: &Mesh, dim: usize) -> Result<Grid<f32>, ExactDfError> {
    check_dim(dim)?;
    mesh.validate()?;
    Ok(PreparedMesh::new(mesh).df(dim))
}

/// [`exact_df`] at several resolutions (e.g. [`crate::conventions::LEVELS`]), in the
/// order given. The mesh is validated, and its triangles prepared and organised in a
/// hierarchy, once.
pub fn exact_df_levels(mesh: &Mesh, dims: &[usize]) -> Result<Vec<Grid<f32>>, ExactDfError> {
    for &d in dims {
        check_dim(d)?;
    }
    mesh.validate()?;
    let prepared = PreparedMesh::new(mesh);
    Ok(dims.iter().map(|&d| prepared.df(d)).collect())
}

fn check_dim(dim: usize) -> Result<(), ExactDfError> {
    if dim == 0 || dim > MAX_DF_DIM {
        Err(ExactDfError::Resolution(dim))
    } else {
        Ok(())
    }
}

/// Clusters are the largest hierarchy nodes whose bounding box is at most this many
/// voxels on its longest side (and that hold at most [`MAX_CLUSTER`] triangles); a
/// voxel tests a cluster's triangles only when the cluster's box is nearer than its
/// current minimum.
const CLUSTER_EXTENT_VOXELS: f64 = 2.0;
/// The most triangles a cluster holds.
const MAX_CLUSTER: u32 = 16;

/// Each plane is swept in passes over the voxels within these fractions of the
/// truncation radius of each cluster: the first, short pass gives voxels near the
/// surface a tight minimum early, so that the lower bounds skip most triangles in the
/// full pass.
const PASSES: [f64; 2] = [0.25, 1.0];

/// Margin, in voxels, by which every index range is widened so that rounding in the
/// range computation never drops a voxel that is within the truncation radius.
const RANGE_MARGIN: f64 = 1e-3;

/// The triangles of a mesh, prepared for distance tests, in Morton order of their
/// centroids, with a binary hierarchy of bounding boxes over them.
struct PreparedMesh {
    tris: Vec<PreparedTriangle>,
    /// Depth-first; `nodes[0]` is the root (when there are triangles).
    nodes: Vec<Node>,
}

/// A node of the hierarchy: triangles `first..first + count`, their bounding box, and
/// (when `count > 1`) two children.
#[derive(Debug, Clone)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    first: u32,
    count: u32,
    children: [u32; 2],
}

impl PreparedMesh {
    fn new(mesh: &Mesh) -> Self {
        let Some((lo, hi)) = mesh.bounds() else {
            return PreparedMesh {
                tris: Vec::new(),
                nodes: Vec::new(),
            };
        };
        // Morton cells over the mesh's box, clipped to the object cube grown by the
        // coarse truncation (far-away triangles share the border cells).
        let margin = TRUNCATION as f64 * voxel_size(crate::conventions::COARSE_DIM) as f64;
        let mut origin = [0.0f64; 3];
        let mut scale = [0.0f64; 3];
        for a in 0..3 {
            let (mut l, mut h) = (lo[a] as f64, hi[a] as f64);
            let (cl, ch) = (fmax(l, -margin), fmin(h, FRAME_SIZE as f64 + margin));
            if cl < ch {
                (l, h) = (cl, ch);
            }
            origin[a] = l;
            scale[a] = if h > l { 1023.0 / (h - l) } else { 0.0 };
        }
        let mut keyed: Vec<(u32, u32)> = (0..mesh.triangle_count())
            .into_par_iter()
            .map(|i| {
                let t = mesh.triangle(i);
                let mut cell = [0u32; 3];
                for a in 0..3 {
                    let c = (t[0][a] as f64 + t[1][a] as f64 + t[2][a] as f64) / 3.0;
                    cell[a] = ((c - origin[a]) * scale[a]).clamp(0.0, 1023.0) as u32;
                }
                (morton3(cell), i as u32)
            })
            .collect();
        keyed.par_sort_unstable();
        let tris: Vec<PreparedTriangle> = keyed
            .par_iter()
            .map(|&(_, i)| PreparedTriangle::new(&mesh.triangle(i as usize)))
            .collect();
        let codes: Vec<u32> = keyed.iter().map(|&(c, _)| c).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len());
        build_node(&mut nodes, &tris, &codes, 0, tris.len());
        PreparedMesh { tris, nodes }
    }

    /// The hierarchy cut for one level: nodes that are single triangles, or whose box is
    /// at most `max_extent` on its longest side and that hold at most [`MAX_CLUSTER`]
    /// triangles.
    fn clusters(&self, max_extent: f64) -> Vec<u32> {
        let mut out = Vec::new();
        if self.nodes.is_empty() {
            return out;
        }
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i as usize];
            let extent = (0..3).map(|a| n.hi[a] - n.lo[a]).fold(0.0, f64::max);
            if n.count == 1 || (n.count <= MAX_CLUSTER && extent <= max_extent) {
                out.push(i);
            } else {
                stack.push(n.children[1]);
                stack.push(n.children[0]);
            }
        }
        out
    }

    fn df(&self, dim: usize) -> Grid<f32> {
        let level = Level::new(dim);
        let clusters = self.clusters(CLUSTER_EXTENT_VOXELS * level.size);
        let (offsets, bucket) = bucket_by_plane(&self.nodes, &clusters, &level);
        let mut grid = Grid::cube(dim, f32::INFINITY);
        grid.data_mut()
            .par_chunks_mut(dim * dim)
            .enumerate()
            .for_each(|(z, plane)| {
                for reach in PASSES.map(|f| f * level.radius) {
                    for &c in &bucket[offsets[z]..offsets[z + 1]] {
                        let node = &self.nodes[c as usize];
                        let tris =
                            &self.tris[node.first as usize..(node.first + node.count) as usize];
                        if let [t] = tris {
                            splat_triangle(t, z, plane, &level, reach);
                        } else {
                            splat_cluster(node, tris, z, plane, &level, reach);
                        }
                    }
                }
                for v in plane.iter_mut() {
                    *v = level.to_voxels(*v);
                }
            });
        grid
    }
}

/// Builds the subtree over `tris[first..end]` (Morton codes `codes`), splitting at the
/// highest bit in which the range's codes differ (in the middle where all are equal),
/// and returns its index.
fn build_node(
    nodes: &mut Vec<Node>,
    tris: &[PreparedTriangle],
    codes: &[u32],
    first: usize,
    end: usize,
) -> u32 {
    let index = nodes.len();
    if end - first == 1 {
        let t = &tris[first];
        nodes.push(Node {
            lo: t.lo,
            hi: t.hi,
            first: first as u32,
            count: 1,
            children: [0; 2],
        });
        return index as u32;
    }
    nodes.push(Node {
        lo: [0.0; 3],
        hi: [0.0; 3],
        first: 0,
        count: 0,
        children: [0; 2],
    });
    let (a, b) = (codes[first], codes[end - 1]);
    let split = if a == b {
        (first + end) / 2
    } else {
        let bit = 31 - (a ^ b).leading_zeros();
        first + codes[first..end].partition_point(|&c| (c >> bit) & 1 == 0)
    };
    let left = build_node(nodes, tris, codes, first, split);
    let right = build_node(nodes, tris, codes, split, end);
    let (l, r) = (&nodes[left as usize], &nodes[right as usize]);
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for k in 0..3 {
        lo[k] = l.lo[k].min(r.lo[k]);
        hi[k] = l.hi[k].max(r.hi[k]);
    }
    nodes[index] = Node {
        lo,
        hi,
        first: first as u32,
        count: (end - first) as u32,
        children: [left, right],
    };
    index as u32
}

/// Interleaves the low 10 bits of three coordinates (x lowest).
fn morton3(c: [u32; 3]) -> u32 {
    fn spread(v: u32) -> u32 {
        let mut v = v & 0x3ff;
        v = (v | (v << 16)) & 0x0300_00ff;
        v = (v | (v << 8)) & 0x0300_f00f;
        v = (v | (v << 4)) & 0x030c_30c3;
        v = (v | (v << 2)) & 0x0924_9249;
        v
    }
    spread(c[0]) | (spread(c[1]) << 1) | (spread(c[2]) << 2)
}

/// Per-level constants shared by all planes.
struct Level {
    dim: usize,
    /// Object-frame coordinate of voxel centre `i` along any axis.
    centres: Vec<f64>,
    /// Voxel size in object-frame units, and its inverse.
    size: f64,
    inv_size: f64,
    /// Truncation radius in object-frame units, and its square.
    radius: f64,
    radius_sq: f64,
}

impl Level {
    fn new(dim: usize) -> Self {
        let size = voxel_size(dim) as f64;
        let radius = TRUNCATION as f64 * size;
        Level {
            dim,
            centres: (0..dim)
                .map(|i| voxel_center(dim, i, 0, 0)[0] as f64)
                .collect(),
            size,
            inv_size: 1.0 / size,
            radius,
            radius_sq: radius * radius,
        }
    }

    /// Indices of the voxels whose centres may lie in `[lo, hi]` (object frame), widened
    /// by [`RANGE_MARGIN`], clipped to the grid; `None` when empty.
    #[inline]
    fn index_range(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let first = ceil_clamped(lo * self.inv_size - 0.5 - RANGE_MARGIN, self.dim);
        let last = floor_clamped(hi * self.inv_size - 0.5 + RANGE_MARGIN, self.dim);
        if first > last || last < 0 || first >= self.dim as i64 {
            return None;
        }
        Some((
            first.max(0) as usize,
            last.min(self.dim as i64 - 1) as usize,
        ))
    }

    /// Converts a stored squared object-frame distance to truncated voxel units.
    #[inline]
    fn to_voxels(&self, d2: f32) -> f32 {
        if !d2.is_finite() {
            return TRUNCATION;
        }
        let d = ((d2 as f64).sqrt() * self.inv_size) as f32;
        if d >= TRUNCATION { TRUNCATION } else { d }
    }
}

/// Counting sort of cluster node ids by the z-planes their grown bounding boxes touch:
/// plane `z` holds `bucket[offsets[z]..offsets[z + 1]]`, in the order of `clusters`.
fn bucket_by_plane(nodes: &[Node], clusters: &[u32], level: &Level) -> (Vec<usize>, Vec<u32>) {
    let ranges: Vec<Option<(usize, usize)>> = clusters
        .iter()
        .map(|&c| {
            let n = &nodes[c as usize];
            level.index_range(n.lo[2] - level.radius, n.hi[2] + level.radius)
        })
        .collect();
    let mut offsets = vec![0usize; level.dim + 1];
    for &(z0, z1) in ranges.iter().flatten() {
        for z in z0..=z1 {
            offsets[z + 1] += 1;
        }
    }
    for z in 0..level.dim {
        offsets[z + 1] += offsets[z];
    }
    let mut fill = offsets.clone();
    let mut bucket = vec![0u32; offsets[level.dim]];
    for (&c, range) in clusters.iter().zip(&ranges) {
        if let Some((z0, z1)) = *range {
            for z in z0..=z1 {
                bucket[fill[z]] = c;
                fill[z] += 1;
            }
        }
    }
    (offsets, bucket)
}

/// `ceil(v)` as an integer, saturated to `[-1, dim + 1]` (exact in that range; the
/// standard `ceil` is a library call without SSE4.1).
#[inline(always)]
fn ceil_clamped(v: f64, dim: usize) -> i64 {
    let v = fmin(fmax(v, -1.0), dim as f64 + 1.0);
    let t = v as i64; // truncates toward zero
    if (t as f64) < v { t + 1 } else { t }
}

/// `floor(v)` as an integer, saturated to `[-1, dim + 1]`.
#[inline(always)]
fn floor_clamped(v: f64, dim: usize) -> i64 {
    let v = fmin(fmax(v, -1.0), dim as f64 + 1.0);
    let t = v as i64;
    if (t as f64) > v { t - 1 } else { t }
}

/// `min` for values known not to be NaN (a single `minsd`, unlike `f64::min`).
#[inline(always)]
fn fmin(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// `max` for values known not to be NaN.
#[inline(always)]
fn fmax(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// Distance from `c` to the interval `[lo, hi]` (0 inside).
#[inline(always)]
fn outside(c: f64, lo: f64, hi: f64) -> f64 {
    fmax(fmax(lo - c, c - hi), 0.0)
}

/// Squared distance from `p` to the box `[lo, hi]`.
#[inline(always)]
fn box_distance_sq(p: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let d = [
        outside(p[0], lo[0], hi[0]),
        outside(p[1], lo[1], hi[1]),
        outside(p[2], lo[2], hi[2]),
    ];
    dot(d, d)
}

/// Lowers the squared distances of plane `z` (x fastest, then y) to those of triangle
/// `t`, for every voxel that can be within the truncation radius of it.
fn splat_triangle(t: &PreparedTriangle, z: usize, plane: &mut [f32], level: &Level, reach: f64) {
    let dim = level.dim;
    let r2 = level.radius_sq;
    let cz = level.centres[z];
    let dz = outside(cz, t.lo[2], t.hi[2]);
    let rem_z = reach * reach - dz * dz;
    if rem_z <= 0.0 {
        return;
    }
    let hz = rem_z.sqrt();
    let Some((y0, y1)) = level.index_range(t.lo[1] - hz, t.hi[1] + hz) else {
        return;
    };
    for y in y0..=y1 {
        let cy = level.centres[y];
        let dy = outside(cy, t.lo[1], t.hi[1]);
        let rem = rem_z - dy * dy;
        if rem <= 0.0 {
            continue;
        }
        let hx = rem.sqrt();
        let mut xlo = t.lo[0] - hx;
        let mut xhi = t.hi[0] + hx;
        // Signed distance to the supporting plane along the row:
        // n·(p − a) = n.x (x − a.x) + k (identically 0 for a degenerate triangle,
        // whose normal is zero), which must lie in (−r, r).
        let k = t.n[1] * (cy - t.a[1]) + t.n[2] * (cz - t.a[2]);
        let nx = t.n[0];
        if !t.degenerate {
            if t.inv_nx != 0.0 {
                let u = t.a[0] + (-reach - k) * t.inv_nx;
                let v = t.a[0] + (reach - k) * t.inv_nx;
                xlo = fmax(xlo, fmin(u, v));
                xhi = fmin(xhi, fmax(u, v));
            } else if k.abs() >= reach + 1e-9 {
                continue;
            }
        }
        let Some((x0, x1)) = level.index_range(xlo, xhi) else {
            continue;
        };
        let dyz = dy * dy + dz * dz;
        let row = &mut plane[y * dim + x0..=y * dim + x1];
        for (cell, &cx) in row.iter_mut().zip(&level.centres[x0..=x1]) {
            // Lower bounds of the distance: to the bounding box and to the plane. A
            // triangle that cannot beat the voxel's current minimum is skipped (the
            // stored minimum is rounded to f32, and so would any value between it and
            // the bound be).
            let dx = outside(cx, t.lo[0], t.hi[0]);
            let sd = nx * (cx - t.a[0]) + k;
            let bound = fmax(dx * dx + dyz, sd * sd);
            if bound >= fmin(*cell as f64, r2) {
                continue;
            }
            let d2 = t.distance_sq([cx, cy, cz]);
            if d2 < r2 {
                let v = d2 as f32;
                if v < *cell {
                    *cell = v;
                }
            }
        }
    }
}

/// Lowers the squared distances of plane `z` to those of the cluster `node` (triangles
/// `tris`): voxels within the truncation radius of the cluster's box whose current
/// minimum the box can beat test the triangles, each behind its own lower bounds.
fn splat_cluster(
    node: &Node,
    tris: &[PreparedTriangle],
    z: usize,
    plane: &mut [f32],
    level: &Level,
    reach: f64,
) {
    let dim = level.dim;
    let r2 = level.radius_sq;
    let cz = level.centres[z];
    let dz = outside(cz, node.lo[2], node.hi[2]);
    let rem_z = reach * reach - dz * dz;
    if rem_z <= 0.0 {
        return;
    }
    let hz = rem_z.sqrt();
    let Some((y0, y1)) = level.index_range(node.lo[1] - hz, node.hi[1] + hz) else {
        return;
    };
    for y in y0..=y1 {
        let cy = level.centres[y];
        let dy = outside(cy, node.lo[1], node.hi[1]);
        let rem = rem_z - dy * dy;
        if rem <= 0.0 {
            continue;
        }
        let hx = rem.sqrt();
        let Some((x0, x1)) = level.index_range(node.lo[0] - hx, node.hi[0] + hx) else {
            continue;
        };
        let dyz = dy * dy + dz * dz;
        let row = &mut plane[y * dim + x0..=y * dim + x1];
        for (cell, &cx) in row.iter_mut().zip(&level.centres[x0..=x1]) {
            let dx = outside(cx, node.lo[0], node.hi[0]);
            let stored = *cell;
            // Nothing at or beyond the truncation radius is stored, so it caps the
            // minimum a triangle has to beat.
            let mut best = fmin(stored as f64, r2);
            if dx * dx + dyz >= best {
                continue;
            }
            let p = [cx, cy, cz];
            let mut root = best.sqrt();
            for t in tris {
                // Lower bounds: the bounding sphere (|p − c| − ρ ≥ √best skips), then
                // the bounding box and the plane.
                let dc = sub(p, t.centre);
                let reach = root + t.radius;
                if dot(dc, dc) >= reach * reach {
                    continue;
                }
                let sd = dot(sub(p, t.a), t.n);
                if fmax(box_distance_sq(p, t.lo, t.hi), sd * sd) >= best {
                    continue;
                }
                let d2 = t.distance_sq(p);
                if d2 < best {
                    best = d2;
                    root = d2.sqrt();
                }
            }
            if best < r2 {
                let v = best as f32;
                if v < stored {
                    *cell = v;
                }
            }
        }
    }
}

/// A triangle with everything the distance test needs precomputed in `f64`.
///
/// A non-degenerate triangle is measured in its own orthonormal frame: `a` at the
/// origin, `u` along AB, `n` the unit normal and `v = n × u`, in which the corners
/// are `(0, 0)`, `(b1, 0)` and `(c1, c2)` with `c2 > 0`. The squared distance is the
/// squared height above the plane plus the squared in-plane distance to the 2D
/// triangle (zero inside it; otherwise the nearest of its three edges).
#[derive(Debug, Clone)]
struct PreparedTriangle {
    a: [f64; 3],
    /// Unit normal (zero when degenerate), and `1 / n.x` (0 when `|n.x| ≤ 1e-12`).
    n: [f64; 3],
    inv_nx: f64,
    /// In-plane axes.
    u: [f64; 3],
    v: [f64; 3],
    /// 2D corners `B = (b1, 0)`, `C = (c1, c2)`.
    b1: f64,
    c1: f64,
    c2: f64,
    /// `1 / |AB|²`, `1 / |AC|²`, `1 / |BC|²` (0 for a zero-length edge).
    inv_ab: f64,
    inv_ac: f64,
    inv_bc: f64,
    /// 3D edge vectors, for degenerate triangles (measured to their three segments).
    ab: [f64; 3],
    ac: [f64; 3],
    bc: [f64; 3],
    /// Bounding box.
    lo: [f64; 3],
    hi: [f64; 3],
    /// A bounding sphere: the centroid and (slightly more than) its largest distance
    /// to a corner.
    centre: [f64; 3],
    radius: f64,
    /// Zero area (up to rounding): the distance is that to the three edge segments.
    degenerate: bool,
}

/// A triangle counts as degenerate when twice its area is at most this fraction of its
/// longest edge squared (its smallest height is then below `1e-10 ×` its longest edge,
/// which bounds the error of measuring to the edges only, while the normal of any
/// larger triangle is accurate to about `1e-6` rad in `f64`).
const DEGENERATE_RATIO: f64 = 1e-10;

impl PreparedTriangle {
    fn new(tri: &[[f32; 3]; 3]) -> Self {
        let a = widen(tri[0]);
        let b = widen(tri[1]);
        let c = widen(tri[2]);
        let ab = sub(b, a);
        let ac = sub(c, a);
        let bc = sub(c, b);
        let (lab, lac, lbc) = (dot(ab, ab), dot(ac, ac), dot(bc, bc));
        let inv = |l: f64| if l > 0.0 { 1.0 / l } else { 0.0 };
        let cr = cross(ab, ac);
        let len = dot(cr, cr).sqrt();
        let longest = fmax(fmax(lab, lac), lbc);
        let degenerate = len <= DEGENERATE_RATIO * longest;
        let (n, u, v) = if degenerate {
            ([0.0; 3], [0.0; 3], [0.0; 3])
        } else {
            let n = scale(cr, 1.0 / len);
            let u = scale(ab, 1.0 / lab.sqrt());
            (n, u, cross(n, u))
        };
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            lo[k] = fmin(fmin(a[k], b[k]), c[k]);
            hi[k] = fmax(fmax(a[k], b[k]), c[k]);
        }
        let centre = [
            (a[0] + b[0] + c[0]) / 3.0,
            (a[1] + b[1] + c[1]) / 3.0,
            (a[2] + b[2] + c[2]) / 3.0,
        ];
        let far = [a, b, c]
            .iter()
            .map(|&q| dot(sub(q, centre), sub(q, centre)))
            .fold(0.0, fmax);
        PreparedTriangle {
            a,
            n,
            inv_nx: if n[0].abs() > 1e-12 { 1.0 / n[0] } else { 0.0 },
            u,
            v,
            b1: if degenerate { 0.0 } else { lab.sqrt() },
            c1: dot(ac, u),
            c2: dot(ac, v),
            inv_ab: inv(lab),
            inv_ac: inv(lac),
            inv_bc: inv(lbc),
            ab,
            ac,
            bc,
            lo,
            hi,
            centre,
            radius: far.sqrt() * (1.0 + 1e-9),
            degenerate,
        }
    }

    /// Squared distance from `p` to the triangle.
    #[inline(always)]
    fn distance_sq(&self, p: [f64; 3]) -> f64 {
        let ap = sub(p, self.a);
        if self.degenerate {
            return fmin(
                fmin(
                    segment_sq(ap, self.ab, self.inv_ab),
                    segment_sq(ap, self.ac, self.inv_ac),
                ),
                segment_sq(sub(ap, self.ab), self.bc, self.inv_bc),
            );
        }
        let x = dot(ap, self.u);
        let y = dot(ap, self.v);
        let h = dot(ap, self.n);
        let (b1, c1, c2) = (self.b1, self.c1, self.c2);
        // Inside the 2D triangle iff on the left of AB, BC and CA.
        let (ex, ey) = (c1 - b1, c2);
        let left_bc = y * ex - (x - b1) * ey;
        let left_ca = x * c2 - y * c1;
        let inside = fmin(fmin(y, left_bc), left_ca) >= 0.0;
        // Outside, the nearest point is on the boundary: the nearest of the three edges
        // (all three are computed; no unpredictable branches).
        let t = clamp01(x * b1 * self.inv_ab);
        let qx = x - t * b1;
        let d_ab = qx * qx + y * y;
        let t = clamp01((x * c1 + y * c2) * self.inv_ac);
        let (qx, qy) = (x - t * c1, y - t * c2);
        let d_ac = qx * qx + qy * qy;
        let dx = x - b1;
        let t = clamp01((dx * ex + y * ey) * self.inv_bc);
        let (qx, qy) = (dx - t * ex, y - t * ey);
        let d_bc = qx * qx + qy * qy;
        let planar = if inside {
            0.0
        } else {
            fmin(fmin(d_ab, d_ac), d_bc)
        };
        h * h + planar
    }
}

#[inline(always)]
fn clamp01(t: f64) -> f64 {
    fmin(fmax(t, 0.0), 1.0)
}

/// Squared distance from a point at offset `d` from a segment's start to the segment
/// `start + t·e, t ∈ [0, 1]`, with `inv_len_sq = 1/|e|²` (0 for a point segment).
#[inline(always)]
fn segment_sq(d: [f64; 3], e: [f64; 3], inv_len_sq: f64) -> f64 {
    let t = clamp01(dot(d, e) * inv_len_sq);
    let q = [d[0] - t * e[0], d[1] - t * e[1], d[2] - t * e[2]];
    dot(q, q)
}

#[inline(always)]
fn widen(p: [f32; 3]) -> [f64; 3] {
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::linear_index;
    use crate::rng::Rng;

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

    fn box_mesh(lo: [f32; 3], hi: [f32; 3]) -> Mesh {
        let mut m = Mesh::new();
        for i in 0..8 {
            m.push_vertex([
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ]);
        }
        let faces = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        for f in faces {
            m.push_triangle(f[0], f[1], f[2]);
            m.push_triangle(f[0], f[2], f[3]);
        }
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
            ("box", box_mesh([8.2, 10.1, 6.7], [22.9, 19.4, 25.3])),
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
        let mesh = box_mesh([4.0, 5.0, 6.0], [20.0, 27.0, 13.5]);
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
}
