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

//!
//! The parts: this file holds the public functions and the triangle hierarchy;
//! [`super::sweep`] the per-plane sweep of one level; [`super::triangle`] the exact
//! point–triangle kernel. Imports `mesh`, `grid`, `conventions` and `vec3`.

use rayon::prelude::*;

use super::sweep::{Level, Node, bucket_by_plane, splat_cluster, splat_triangle};
use super::triangle::{PreparedTriangle, fmax, fmin};
use crate::conventions::{FRAME_SIZE, TRUNCATION, voxel_size};
use crate::grid::Grid;
use crate::mesh::{Mesh, MeshError};
use crate::vec3::widen;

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
pub(super) const CLUSTER_EXTENT_VOXELS: f64 = 2.0;
/// The most triangles a cluster holds.
const MAX_CLUSTER: u32 = 16;

/// Each plane is swept in passes over the voxels within these fractions of the
/// truncation radius of each cluster: the first, short pass gives voxels near the
/// surface a tight minimum early, so that the lower bounds skip most triangles in the
/// full pass.
const PASSES: [f64; 2] = [0.25, 1.0];

/// The triangles of a mesh, prepared for distance tests, in Morton order of their
/// centroids, with a binary hierarchy of bounding boxes over them.
pub(super) struct PreparedMesh {
    tris: Vec<PreparedTriangle>,
    /// Depth-first; `nodes[0]` is the root (when there are triangles).
    pub(super) nodes: Vec<Node>,
}

impl PreparedMesh {
    pub(super) fn new(mesh: &Mesh) -> Self {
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
    pub(super) fn clusters(&self, max_extent: f64) -> Vec<u32> {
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
