//! The per-plane sweep of one level of the exact DF: the level's constants
//! ([`Level`]), the clusters of the triangle hierarchy bucketed by the z-planes they
//! reach, and the splats that lower a plane's squared distances to those of one
//! triangle or one cluster, behind the box, plane and sphere lower bounds. Imports
//! `conventions` and `vec3`.

use super::triangle::{PreparedTriangle, fmax, fmin};
use crate::conventions::{TRUNCATION, voxel_center, voxel_size};
use crate::vec3::{dot, sub};

/// Margin, in voxels, by which every index range is widened so that rounding in the
/// range computation never drops a voxel that is within the truncation radius.
const RANGE_MARGIN: f64 = 1e-3;

/// A node of the hierarchy: triangles `first..first + count`, their bounding box, and
/// (when `count > 1`) two children.
#[derive(Debug, Clone)]
pub(super) struct Node {
    pub(super) lo: [f64; 3],
    pub(super) hi: [f64; 3],
    pub(super) first: u32,
    pub(super) count: u32,
    pub(super) children: [u32; 2],
}

/// Per-level constants shared by all planes.
pub(super) struct Level {
    pub(super) dim: usize,
    /// Object-frame coordinate of voxel centre `i` along any axis.
    pub(super) centres: Vec<f64>,
    /// Voxel size in object-frame units, and its inverse.
    pub(super) size: f64,
    pub(super) inv_size: f64,
    /// Truncation radius in object-frame units, and its square.
    pub(super) radius: f64,
    pub(super) radius_sq: f64,
}

impl Level {
    pub(super) fn new(dim: usize) -> Self {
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
    pub(super) fn to_voxels(&self, d2: f32) -> f32 {
        if !d2.is_finite() {
            return TRUNCATION;
        }
        let d = ((d2 as f64).sqrt() * self.inv_size) as f32;
        if d >= TRUNCATION { TRUNCATION } else { d }
    }
}

/// Counting sort of cluster node ids by the z-planes their grown bounding boxes touch:
/// plane `z` holds `bucket[offsets[z]..offsets[z + 1]]`, in the order of `clusters`.
pub(super) fn bucket_by_plane(
    nodes: &[Node],
    clusters: &[u32],
    level: &Level,
) -> (Vec<usize>, Vec<u32>) {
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
pub(super) fn splat_triangle(
    t: &PreparedTriangle,
    z: usize,
    plane: &mut [f32],
    level: &Level,
    reach: f64,
) {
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
pub(super) fn splat_cluster(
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
