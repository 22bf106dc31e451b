//! App-sized meshes: simplification to a triangle budget under an error bound, and the
//! vertex order that GPUs like, both with meshoptimizer (the `meshopt` crate).
//!
//! * [`optimize`] reorders a mesh for the GPU without changing it: the triangles for
//!   the post-transform vertex cache (`meshopt_optimizeVertexCacheFifo`, by pieces), then the
//!   vertices in the order the triangles first use them (`meshopt_optimizeVertexFetch`,
//!   which also drops vertices no triangle uses). The triangle set is the same, each
//!   triangle keeps its corners in the same cyclic order (so its winding), only the
//!   order of triangles and the numbering of vertices change. The pipeline applies it
//!   to every mesh it returns.
//! * [`simplify`] collapses edges (`meshopt_simplifyWithAttributes`, a quadric-error
//!   edge collapse that keeps a subset of the original vertices where they were) until
//!   the mesh has at most [`Simplification::max_triangles`] triangles or the next
//!   collapse would move the surface by more than [`Simplification::max_error`], then
//!   runs [`optimize`]. The error is relative to the mesh's extent (meshoptimizer's
//!   measure: the largest side of the bounding box), so one default fits the object
//!   frame and any world box: [`DEFAULT_MAX_ERROR`] = 1% of the extent, about one
//!   128³ voxel for an object of the cube. With a bound the caller set
//!   ([`Simplification::new`]) the bound wins: when it stops the collapse first, the
//!   report says so ([`SimplifyReport::reached`] false) and gives the triangle count
//!   reached. Without one ([`Simplification::cap`], what the service does when a request
//!   names only `max_triangles`) the budget is a cap: the collapse goes on past the
//!   default bound, and where the collapse itself can go no lower (borders, non-manifold
//!   edges, flips), meshoptimizer's sloppy simplifier (vertex clustering,
//!   `meshopt_simplifySloppy`) takes it the rest of the way; the report gives the error
//!   reached ([`SimplifyReport::sloppy`] says when clustering was needed).
//!   A mesh with per-vertex normals is simplified attribute-aware (normals weighed by
//!   [`NORMAL_WEIGHT`]), and the kept vertices keep their normals (and their colours,
//!   not weighed: the pipeline colours its answer after simplifying).
//! * Topology: the collapse keeps the mesh's topology where it can (it never collapses
//!   across a border or non-manifold edge in a way that opens a hole, and rejects
//!   collapses that flip a triangle), so a closed, outward-oriented marching-cubes
//!   mesh stays closed and outward in practice; no part is dropped (no pruning), so a
//!   thin part is kept as a few triangles rather than removed.

use meshopt::{SimplifyOptions, SimplifyVertex};

use super::{Mesh, MeshError};

/// Fewest triangles a budget may ask for (a closed box needs 12).
pub const MIN_TRIANGLES: usize = 12;
/// Most triangles a budget may name (well above a 128³ completion, ~75k triangles).
pub const MAX_TRIANGLES: usize = 2_000_000;
/// The error bound unless one is given: 1% of the mesh's extent.
pub const DEFAULT_MAX_ERROR: f32 = 1e-2;
/// Largest error bound accepted (the whole extent).
pub const MAX_ERROR_LIMIT: f32 = 1.0;
/// Weight of the normals' difference against the relative position error when a mesh
/// has normals (meshoptimizer's attribute weight: a normal turned by ~0.1 rad costs as
/// much as a move by 0.1 × this weight of the extent).
pub const NORMAL_WEIGHT: f32 = 0.1;

/// A triangle budget and the error allowed to reach it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Simplification {
    /// At most this many triangles ([`MIN_TRIANGLES`]..=[`MAX_TRIANGLES`]).
    pub max_triangles: usize,
    /// Largest surface deviation allowed, relative to the mesh's extent (in
    /// `(0, MAX_ERROR_LIMIT]`); with [`Self::cap`] only the first try's bound.
    pub max_error: f32,
    /// The budget is a cap ([`Self::cap`]): reached whatever the error.
    pub cap: bool,
}

/// A bad budget.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BudgetError {
    /// The triangle budget is out of range.
    #[error("must be between {MIN_TRIANGLES} and {MAX_TRIANGLES}, got {0}")]
    MaxTriangles(usize),
    /// The error bound is out of range or not a number.
    #[error("must be a number in (0, {MAX_ERROR_LIMIT}] (relative to the mesh's extent), got {0}")]
    MaxError(f32),
}

impl Simplification {
    /// A checked budget under a bound the caller set: the bound wins over the budget.
    pub fn new(max_triangles: usize, max_error: f32) -> Result<Self, BudgetError> {
        let s = Self {
            max_triangles,
            max_error,
            cap: false,
        };
        s.validate()?;
        Ok(s)
    }

    /// A checked budget that is a cap: at most `max_triangles` whatever the error (tried
    /// first under [`DEFAULT_MAX_ERROR`], then without a bound; see the module docs).
    pub fn cap(max_triangles: usize) -> Result<Self, BudgetError> {
        let s = Self {
            max_triangles,
            max_error: DEFAULT_MAX_ERROR,
            cap: true,
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks both fields.
    pub fn validate(&self) -> Result<(), BudgetError> {
        if !(MIN_TRIANGLES..=MAX_TRIANGLES).contains(&self.max_triangles) {
            return Err(BudgetError::MaxTriangles(self.max_triangles));
        }
        if !(self.max_error > 0.0 && self.max_error <= MAX_ERROR_LIMIT) {
            return Err(BudgetError::MaxError(self.max_error));
        }
        Ok(())
    }
}

/// What [`simplify`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimplifyReport {
    /// The budget.
    pub max_triangles: usize,
    /// The error bound (relative to the extent): the caller's, or for a cap the default
    /// the collapse tried first (`error` may then exceed it).
    pub max_error: f32,
    /// Triangles of the input.
    pub triangles_before: usize,
    /// Triangles of the output.
    pub triangles_after: usize,
    /// Vertices of the input.
    pub vertices_before: usize,
    /// Vertices of the output (only those its triangles use).
    pub vertices_after: usize,
    /// The deviation of the output from the input, relative to the extent
    /// (meshoptimizer's estimate; 0 when nothing was collapsed). With normals it also
    /// holds their weighted share, so it bounds the geometric part from above.
    pub error: f32,
    /// The same in the mesh's units (world units when the mesh is in a world box).
    pub error_absolute: f32,
    /// Whether the output fits the budget; false when the caller's error bound stopped
    /// the collapse first (a cap is always reached).
    pub reached: bool,
    /// Whether the normals were weighed (the mesh had normals).
    pub attribute_aware: bool,
    /// Whether a cap needed the sloppy simplifier (vertex clustering) after the edge
    /// collapse could go no lower.
    pub sloppy: bool,
}

/// Reorders `mesh` for the GPU's vertex cache and vertex fetch (see the module docs):
/// the same triangles, each with its corners in the same cyclic order, in another
/// order, over its used vertices renumbered by first use. Normals follow their
/// vertices (dropped when there is not one per vertex).
pub fn optimize(mesh: &Mesh) -> Mesh {
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    compact(mesh, &indices)
}

/// Simplifies `mesh` to the budget (see the module docs) and returns it, optimised,
/// with the report. The mesh must be valid ([`Mesh::validate`]); a mesh already within
/// the budget is only optimised.
pub fn simplify(
    mesh: &Mesh,
    budget: &Simplification,
) -> Result<(Mesh, SimplifyReport), SimplifyError> {
    budget.validate()?;
    mesh.validate()?;
    let normals = mesh.normals.len() == mesh.positions.len()
        && !mesh.normals.is_empty()
        && mesh.normals.iter().flatten().all(|v| v.is_finite());
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let mut error = 0.0f32;
    let mut sloppy = false;
    let kept = if mesh.triangle_count() <= budget.max_triangles {
        indices
    } else {
        let positions = meshopt::typed_to_bytes(&mesh.positions);
        let adapter = meshopt::VertexDataAdapter::new(positions, 12, 0)
            .map_err(|e| SimplifyError::Meshopt(e.to_string()))?;
        let target = budget.max_triangles * 3;
        let attributes: Vec<f32> = if normals {
            mesh.normals.iter().flatten().copied().collect()
        } else {
            Vec::new()
        };
        let collapse = |indices: &[u32], bound: f32, error: &mut f32| {
            if normals {
                // No vertex is locked; the wrapper passes the slice's pointer on, so it
                // must hold one entry per vertex (an empty one is not a null pointer).
                let locks = vec![SimplifyVertex::None; mesh.vertex_count()];
                meshopt::simplify_with_attributes_and_locks(
                    indices,
                    &adapter,
                    &attributes,
                    &[NORMAL_WEIGHT; 3],
                    12,
                    &locks,
                    target,
                    bound,
                    SimplifyOptions::None,
                    Some(error),
                )
            } else {
                meshopt::simplify(
                    indices,
                    &adapter,
                    target,
                    bound,
                    SimplifyOptions::None,
                    Some(error),
                )
            }
        };
        let mut kept = collapse(&indices, budget.max_error, &mut error);
        if budget.cap && kept.len() > target {
            // The default bound stopped it: go on from there without one (errors are
            // relative to the extent, so f32::MAX is no bound); the deviations of the
            // two steps add up to a bound on the total.
            let mut more = 0.0f32;
            kept = collapse(&kept, f32::MAX, &mut more);
            error += more;
        }
        if budget.cap && kept.len() > target {
            // The collapse can go no lower: cluster the rest of the way. Clustering may
            // land above the target when cells cannot merge further; halve the target
            // until it fits (a few rounds at most), never below one triangle.
            let mut goal = target;
            let mut clustered = kept.clone();
            let mut step_error = 0.0f32;
            while clustered.len() > target && goal >= 3 {
                clustered = meshopt::simplify_sloppy(
                    &kept,
                    &adapter,
                    goal,
                    f32::MAX,
                    Some(&mut step_error),
                );
                goal /= 2;
            }
            if !clustered.is_empty() && clustered.len() <= target {
                kept = clustered;
                // Bounded by the sum of the two steps' deviations.
                error += step_error;
                sloppy = true;
            }
        }
        kept
    };
    let out = compact(mesh, &kept);
    let scale = extent(mesh);
    let report = SimplifyReport {
        max_triangles: budget.max_triangles,
        max_error: budget.max_error,
        triangles_before: mesh.triangle_count(),
        triangles_after: out.triangle_count(),
        vertices_before: mesh.vertex_count(),
        vertices_after: out.vertex_count(),
        error,
        error_absolute: error * scale,
        reached: out.triangle_count() <= budget.max_triangles,
        attribute_aware: normals && mesh.triangle_count() > budget.max_triangles,
        sloppy,
    };
    Ok((out, report))
}

/// Errors of [`simplify`]: a bad budget, a bad mesh, or meshoptimizer refusing it.
#[derive(Debug, thiserror::Error)]
pub enum SimplifyError {
    /// The budget is out of range.
    #[error(transparent)]
    Budget(#[from] BudgetError),
    /// The mesh is invalid.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// meshoptimizer refused the data.
    #[error("meshoptimizer: {0}")]
    Meshopt(String),
}

/// The largest side of the bounding box of the vertices (meshoptimizer's scale of the
/// relative error; 0 for a mesh without vertices).
fn extent(mesh: &Mesh) -> f32 {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max)
}

/// Triangles per piece of [`cache_order`]: a piece's order is meshoptimizer's for the
/// piece alone, so only the few triangles at a piece's border lose cache hits, and the
/// pieces are ordered on all cores. A fixed size, so the order does not depend on the
/// thread count.
pub const CACHE_PIECE_TRIANGLES: usize = 16_384;

/// The FIFO cache size [`cache_order`] orders for.
const CACHE_SIZE: u32 = 16;

/// `indices` (whole triangles over `n` vertices) reordered for the post-transform
/// vertex cache: meshoptimizer's FIFO-cache order (`optimizeVertexCacheFifo`, cache 16)
/// of consecutive pieces of [`CACHE_PIECE_TRIANGLES`] triangles, the pieces in parallel
/// and kept in their order. The marching cubes emit triangles sweep by sweep, so a
/// piece is a slab of the surface. Each piece is ordered over the range of vertex
/// numbers it uses (shifted to start at 0), so its cost follows its size, not the
/// mesh's. Measured on a 128³ marching-cubes sphere (126k triangles, dev build): ACMR
/// at cache 16 0.685 against 0.674 for meshoptimizer's `optimizeVertexCache` of the
/// whole mesh (1.085 as the marching cubes emit it), in 3–6 ms against 29–42 ms
/// (tested: within 3 % of the whole mesh's order).
fn cache_order(indices: &[u32], n: usize) -> Vec<u32> {
    use rayon::prelude::*;
    let piece = 3 * CACHE_PIECE_TRIANGLES;
    if indices.len() <= piece {
        return meshopt::optimize_vertex_cache_fifo(indices, n, CACHE_SIZE);
    }
    let mut ordered = vec![0u32; indices.len()];
    ordered
        .par_chunks_mut(piece)
        .zip(indices.par_chunks(piece))
        .for_each(|(out, part)| {
            let lo = part.iter().copied().min().unwrap_or(0);
            let hi = part.iter().copied().max().unwrap_or(0);
            let local: Vec<u32> = part.iter().map(|&v| v - lo).collect();
            let order =
                meshopt::optimize_vertex_cache_fifo(&local, (hi - lo) as usize + 1, CACHE_SIZE);
            for (o, v) in out.iter_mut().zip(order) {
                *o = v + lo;
            }
        });
    ordered
}

/// The mesh of `indices` (triangles over `mesh`'s vertices, degenerate ones dropped)
/// in vertex-cache order, over the vertices they use, renumbered by first use.
fn compact(mesh: &Mesh, indices: &[u32]) -> Mesh {
    let n = mesh.vertex_count();
    let indices: Vec<u32> = indices
        .chunks_exact(3)
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .flatten()
        .copied()
        .collect();
    if indices.is_empty() {
        return Mesh::new();
    }
    let ordered = cache_order(&indices, n);
    // Vertex fetch order: vertices renumbered by first use (what
    // meshopt_optimizeVertexFetchRemap computes; its 0.7.0 wrapper truncates the table
    // to the used count, which breaks for a subset of the vertices).
    let mut remap = vec![u32::MAX; n];
    let mut used = 0usize;
    for &v in &ordered {
        let r = &mut remap[v as usize];
        if *r == u32::MAX {
            *r = used as u32;
            used += 1;
        }
    }
    let keep_normals = mesh.normals.len() == n;
    let keep_colors = mesh.colors.len() == n;
    let mut colors = if keep_colors {
        vec![[0u8; 3]; used]
    } else {
        Vec::new()
    };
    let mut positions = vec![[0f32; 3]; used];
    let mut normals = if keep_normals {
        vec![[0f32; 3]; used]
    } else {
        Vec::new()
    };
    for (old, &new) in remap.iter().enumerate() {
        if new != u32::MAX {
            positions[new as usize] = mesh.positions[old];
            if keep_normals {
                normals[new as usize] = mesh.normals[old];
            }
            if keep_colors {
                colors[new as usize] = mesh.colors[old];
            }
        }
    }
    let triangles = ordered
        .chunks_exact(3)
        .map(|t| {
            [
                remap[t[0] as usize],
                remap[t[1] as usize],
                remap[t[2] as usize],
            ]
        })
        .collect();
    Mesh {
        positions,
        triangles,
        normals,
        colors,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::mesh::isosurface::marching_cubes;
    use crate::mesh::triangle_set;
    use crate::vec3::{cross, dot, sub};

    /// The DF-like field of a box with rounded edges around the cube's centre plus a
    /// thin rod: a closed surface with flat, curved and thin parts.
    fn test_mesh(dim: usize) -> Mesh {
        let s = dim as f32 / 32.0;
        let mut g = Grid::cube(dim, 0.0f32);
        for z in 0..dim {
            for y in 0..dim {
                for x in 0..dim {
                    let p = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5].map(|v| v / s);
                    let q = [p[0] - 16.0, p[1] - 16.0, p[2] - 16.0];
                    let half = [8.0, 5.0, 6.0];
                    let d = [0, 1, 2].map(|a| (q[a].abs() - half[a]).max(0.0));
                    let rounded = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - 1.0;
                    let rod = ((q[0] - 0.0).powi(2) + (q[2] - 0.0).powi(2)).sqrt() - 0.6;
                    let rod = rod.max(q[1] - 12.0).max(-q[1]);
                    *g.get_mut(x, y, z) = rounded.min(rod) * s;
                }
            }
        }
        marching_cubes(&g, 0.0)
    }

    #[test]
    fn optimize_keeps_the_triangle_set_and_winding() {
        let m = test_mesh(64);
        assert!(m.triangle_count() > 5000);
        let o = optimize(&m);
        o.validate().unwrap();
        assert_eq!(o.triangle_count(), m.triangle_count());
        assert_eq!(o.vertex_count(), m.vertex_count());
        assert_eq!(triangle_set(&o), triangle_set(&m));
        assert_ne!(o.triangles, m.triangles, "the order should have changed");
        // Normals follow their vertices.
        let at: std::collections::HashMap<[u32; 3], [f32; 3]> = m
            .positions
            .iter()
            .zip(&m.normals)
            .map(|(p, n)| (p.map(f32::to_bits), *n))
            .collect();
        for (p, n) in o.positions.iter().zip(&o.normals) {
            assert_eq!(at[&p.map(f32::to_bits)], *n);
        }
        // Vertices come in order of first use.
        let mut next = 0u32;
        for &v in o.triangles.iter().flatten() {
            assert!(v <= next, "vertex {v} used before {next}");
            next = next.max(v + 1);
        }
        // The vertex cache is used better (ACMR: vertex shader runs per triangle).
        let acmr = |m: &Mesh| {
            let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
            meshopt::analyze_vertex_cache(&idx, m.vertex_count(), 16, 0, 0).acmr
        };
        assert!(acmr(&o) < acmr(&m), "{} vs {}", acmr(&o), acmr(&m));
        assert!(optimize(&Mesh::new()).is_empty());
    }

    #[test]
    fn the_cache_order_by_pieces_keeps_the_triangles_and_nearly_the_whole_order_acmr() {
        let m = test_mesh(128);
        let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
        let n = m.vertex_count();
        // Several pieces.
        assert!(
            m.triangle_count() > 2 * CACHE_PIECE_TRIANGLES,
            "{} triangles",
            m.triangle_count()
        );
        let pieces = cache_order(&idx, n);
        let whole = meshopt::optimize_vertex_cache(&idx, n);
        // The same triangles, corners in the same cyclic order.
        let set = |i: &[u32]| {
            let mut t: Vec<[u32; 3]> = i
                .chunks_exact(3)
                .map(|t| {
                    let r = (0..3).min_by_key(|&k| t[k]).unwrap();
                    [t[r], t[(r + 1) % 3], t[(r + 2) % 3]]
                })
                .collect();
            t.sort_unstable();
            t
        };
        assert_eq!(set(&pieces), set(&idx));
        let acmr = |i: &[u32]| meshopt::analyze_vertex_cache(i, n, 16, 0, 0).acmr;
        let (p, w, raw) = (acmr(&pieces), acmr(&whole), acmr(&idx));
        assert!(p <= w * 1.03, "pieces {p} vs whole {w}");
        assert!(p < raw, "pieces {p} vs the marching cubes' order {raw}");
        // The order does not depend on the thread count.
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(one.install(|| cache_order(&idx, n)), pieces);
    }

    #[test]
    fn simplify_meets_the_budget_within_the_error() {
        let m = test_mesh(64);
        let before = m.triangle_count();
        let (lo, hi) = m.bounds().unwrap();
        for (target, normals) in [(2000, true), (600, true), (2000, false)] {
            let mut input = m.clone();
            if !normals {
                input.normals.clear();
            }
            let budget = Simplification::new(target, DEFAULT_MAX_ERROR).unwrap();
            let (s, r) = simplify(&input, &budget).unwrap();
            s.validate().unwrap();
            assert!(r.reached, "{r:?}");
            assert_eq!(r.attribute_aware, normals);
            assert!(
                s.triangle_count() <= target && s.triangle_count() > target / 2,
                "{r:?}"
            );
            assert_eq!(
                (r.triangles_before, r.triangles_after),
                (before, s.triangle_count())
            );
            assert_eq!(r.vertices_after, s.vertex_count());
            assert!(r.error > 0.0 && r.error <= DEFAULT_MAX_ERROR, "{r:?}");
            // No degenerate triangle, no NaN, no unused vertex; normals kept per vertex.
            crate::mesh::closed_and_oriented(&s).unwrap();
            let mut used = vec![false; s.vertex_count()];
            for t in &s.triangles {
                assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
                for &v in t {
                    used[v as usize] = true;
                }
            }
            assert!(used.iter().all(|&u| u));
            // A collapse on a flat face can leave three collinear corners: a zero-area
            // triangle that keeps the mesh closed (dropping it would open it). Rare.
            let (zs, zm) = (zero_area(&s), zero_area(&m));
            assert!(zs <= zm + s.triangle_count() / 500, "{zs} vs {zm}");
            assert!(s.positions.iter().flatten().all(|v| v.is_finite()));
            assert_eq!(s.normals.len(), if normals { s.vertex_count() } else { 0 });
            // The kept vertices are original ones, the bounds within the error.
            let (slo, shi) = s.bounds().unwrap();
            for a in 0..3 {
                assert!(slo[a] >= lo[a] && shi[a] <= hi[a]);
                assert!(
                    slo[a] - lo[a] <= r.error_absolute + 1e-4,
                    "{a}: {slo:?} {lo:?} {r:?}"
                );
                assert!(
                    hi[a] - shi[a] <= r.error_absolute + 1e-4,
                    "{a}: {shi:?} {hi:?} {r:?}"
                );
            }
            // Outward: the enclosed volume keeps its sign and size.
            let rel = (signed_volume(&s) - signed_volume(&m)) / signed_volume(&m);
            assert!(
                signed_volume(&s) > 0.0 && rel.abs() < 0.03,
                "volume change {rel}"
            );
        }
    }

    /// Triangles whose corners are distinct vertices but span no area.
    fn zero_area(m: &Mesh) -> usize {
        (0..m.triangle_count())
            .filter(|&i| {
                let [a, b, c] = m.triangle(i);
                let f = cross(sub(b, a), sub(c, a));
                f.iter().all(|&v| v == 0.0)
            })
            .count()
    }

    /// The volume enclosed by a closed mesh, positive when its triangles face outward.
    fn signed_volume(m: &Mesh) -> f32 {
        (0..m.triangle_count())
            .map(|i| {
                let [a, b, c] = m.triangle(i);
                dot(a, cross(b, c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn the_error_bound_can_stop_it_first_and_says_so() {
        let m = test_mesh(64);
        let budget = Simplification::new(MIN_TRIANGLES, 1e-3).unwrap();
        let (s, r) = simplify(&m, &budget).unwrap();
        assert!(!r.reached, "{r:?}");
        assert!(s.triangle_count() > MIN_TRIANGLES && s.triangle_count() < m.triangle_count());
        assert!(r.error <= 1e-3, "{r:?}");
        crate::mesh::closed_and_oriented(&s).unwrap();
        // Within the budget already: optimised only, nothing moved.
        let budget = Simplification::new(m.triangle_count(), DEFAULT_MAX_ERROR).unwrap();
        let (s, r) = simplify(&m, &budget).unwrap();
        assert!(r.reached && r.error == 0.0 && !r.attribute_aware, "{r:?}");
        assert_eq!(triangle_set(&s), triangle_set(&m));
    }

    #[test]
    fn a_cap_holds_where_the_error_bound_would_stop_the_collapse() {
        // A 128³ marching-cubes mesh (~tens of thousands of triangles) with a thin rod.
        let m = test_mesh(128);
        let before = m.triangle_count();
        for n in [MIN_TRIANGLES, 100, 500, 1000, 5000, 20000, 50000] {
            let bounded = simplify(&m, &Simplification::new(n, 1e-3).unwrap())
                .unwrap()
                .1;
            let (s, r) = simplify(&m, &Simplification::cap(n).unwrap()).unwrap();
            s.validate().unwrap();
            assert!(r.reached && s.triangle_count() <= n, "{n}: {r:?}");
            assert!(s.triangle_count() > 0, "{n}: {r:?}");
            assert_eq!(
                (r.triangles_before, r.triangles_after),
                (before, s.triangle_count())
            );
            assert!(r.error.is_finite() && r.error >= 0.0, "{r:?}");
            if n >= before {
                assert_eq!(s.triangle_count(), before);
            }
            // Where the caller's bound is not what stops it, a cap changes nothing.
            if bounded.reached {
                assert!(!r.sloppy, "{n}: {r:?}");
            }
        }
        // The tightest cap on a mesh whose bound stops early: the collapse alone
        // cannot reach it, so it reports the error reached beyond the default bound.
        let (_, r) = simplify(&m, &Simplification::cap(MIN_TRIANGLES).unwrap()).unwrap();
        assert!(r.reached && r.error > DEFAULT_MAX_ERROR, "{r:?}");
        let b = Simplification::cap(5).unwrap_err();
        assert_eq!(b, BudgetError::MaxTriangles(5));
    }

    #[test]
    fn bad_budgets_and_meshes_are_refused() {
        for t in [0, MIN_TRIANGLES - 1, MAX_TRIANGLES + 1] {
            let e = Simplification::new(t, DEFAULT_MAX_ERROR).unwrap_err();
            assert_eq!(e, BudgetError::MaxTriangles(t));
            assert!(e.to_string().contains(&format!("got {t}")), "{e}");
        }
        for x in [0.0, -1e-3, 1.5, f32::NAN, f32::INFINITY] {
            assert!(matches!(
                Simplification::new(100, x),
                Err(BudgetError::MaxError(_))
            ));
        }
        let mut m = test_mesh(32);
        m.positions[3][1] = f32::NAN;
        let b = Simplification::new(100, DEFAULT_MAX_ERROR).unwrap();
        assert!(matches!(simplify(&m, &b), Err(SimplifyError::Mesh(_))));
        let bad = Simplification {
            max_triangles: 3,
            max_error: 0.1,
            cap: false,
        };
        assert!(matches!(
            simplify(&test_mesh(32), &bad),
            Err(SimplifyError::Budget(_))
        ));
    }
}
