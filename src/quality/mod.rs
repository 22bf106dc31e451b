//! Surface metrics of a completion beside the paper's ℓ1 (docs/design.md §5a): how close
//! is the answer's surface to the truth, in the observed region and everywhere, and
//! does it keep what the scan saw?
//!
//! Everything is measured at one level (the evaluation uses 128³) in voxels of that
//! level. The **truth** is the test shape's own mesh where it can be made again
//! ([`Reference::from_mesh`], `eval` regenerates it with [`crate::datagen::regenerate`]);
//! otherwise (a library model without its library) the isosurface of the true DF at the
//! pipeline's mesh level ([`Reference::new`]; that is the shape offset by the level, 2
//! voxels at 128³, and flattering to an answer meshed at the same level). The output is
//! a mesh in voxels of the level ([`Reference::score_mesh`]; `eval` scores the mesh the
//! pipeline returned) or a DF meshed at the level ([`Reference::score`]).
//!
//! * **Sampling**: [`sample_surface`] draws points evenly by area (triangles picked with
//!   probability proportional to their area, a uniform point inside each) from a
//!   [`Rng`] seeded with a fixed seed per metric, [`SAMPLES`] points per surface.
//! * **Distances**: point-to-mesh distances are exact (point-to-triangle, over the
//!   triangles of a uniform grid of cells around the point) and clamped at
//!   [`TRUNCATION`] voxels (the DFs carry no information beyond it).
//! * **`f1_1`, `f1_2`**: F-score at τ = 1 and 2 voxels; precision = share of output
//!   samples within τ of the true surface, recall = share of true samples within τ of
//!   the output surface, F = 2PR / (P + R) (0 when both are 0).
//! * **`chamfer`**: the mean of the two directions' mean clamped distance.
//! * **`observed_precision`, `observed_recall`, `observed_chamfer`**: the same at τ = 1
//!   voxel, restricted to the observed region: only output samples (for the precision)
//!   and true samples (for the recall) whose voxel the scan observed count. Against the
//!   true mesh, this is what the observation constraint cannot fake: it says how far
//!   the kept observation itself lies from the object.
//! * **`fidelity`** (a construction check): the share of observed-surface samples
//!   (the isosurface at the level of the observed front distance,
//!   [`ObservedLevel::front_distance_grid`]) within [`FIDELITY_TAU`] (2 voxels) of the
//!   output surface. Only samples whose 8 surrounding voxels are all observed in front
//!   of the surface count, which drops the sheet the one-sided observation leaves at its
//!   border with the unknown. 1 when nothing was observed. An output the observation
//!   constraint wrote scores 1 by construction.
//! * **`free_violation`** (a construction check): the share of output samples lying
//!   where the fused grid says empty space (all 8 voxels around the sample observed
//!   free: [`ObservedLevel::cell_free`]). A constrained output scores 0 by
//!   construction; the ray test against the depth frames themselves is
//!   [`points::ray_violation`].
//!
//! An empty surface has no samples: its precision and its share of violations are 0,
//! the recall of (and the fidelity to) anything against it 0, its chamfer the
//! truncation.
//!
//! [`points`] has the point-set metrics (kd-tree distances, F-score, chamfer, the ray
//! test) these build on, in any unit.

pub mod points;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::conventions::TRUNCATION;
use crate::geometry::distance::point_triangle_distance_sq;
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::mesh::isosurface::marching_cubes;
use crate::observation::ObservedLevel;
use crate::rng::Rng;

use points::{chamfer, fscore, share_within};

/// Points sampled on each surface.
pub const SAMPLES: usize = 8192;
/// τ of the fidelity (voxels of the level).
pub const FIDELITY_TAU: f32 = 2.0;

/// The surface metrics of one output; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurfaceScores {
    /// F-score at τ = 1 voxel.
    pub f1_1: f32,
    /// F-score at τ = 2 voxels.
    pub f1_2: f32,
    /// Symmetric chamfer distance (voxels, clamped at the truncation).
    pub chamfer: f32,
    /// Precision at τ = 1 voxel of the output samples in observed voxels.
    pub observed_precision: f32,
    /// Recall at τ = 1 voxel of the true samples in observed voxels.
    pub observed_recall: f32,
    /// Chamfer distance over those samples (voxels, clamped at the truncation).
    pub observed_chamfer: f32,
    /// Construction check: share of the observed surface within 2 voxels of the output.
    pub fidelity: f32,
    /// Construction check: share of the output surface in observed free space.
    pub free_violation: f32,
}

/// Points drawn evenly by area on `mesh`, deterministic from `seed`. An empty mesh (or
/// one of zero area) gives none.
pub fn sample_surface(mesh: &Mesh, count: usize, seed: u64) -> Vec<[f32; 3]> {
    let tri = |t: &[u32; 3]| t.map(|i| mesh.positions[i as usize]);
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for i in 0..mesh.triangles.len() {
        total += f64::from(mesh.triangle_area(i));
        cumulative.push(total);
    }
    if total <= 0.0 || count == 0 {
        return Vec::new();
    }
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|_| {
            let r = f64::from(rng.f32()) * total;
            let k = cumulative
                .partition_point(|&c| c <= r)
                .min(cumulative.len() - 1);
            let [a, b, c] = tri(&mesh.triangles[k]);
            let (mut u, mut v) = (rng.f32(), rng.f32());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            std::array::from_fn(|i| a[i] + u * (b[i] - a[i]) + v * (c[i] - a[i]))
        })
        .collect()
}

/// Exact point-to-mesh distances up to a cap: the triangles bucketed in a uniform grid
/// of cells of side `cap`, so a query looks at the 27 cells around its own.
#[derive(Debug)]
pub struct SurfaceIndex {
    cap: f32,
    origin: [f32; 3],
    cells: [usize; 3],
    /// Start of each cell's triangle list in `items` (`cells` product + 1 entries).
    starts: Vec<u32>,
    items: Vec<u32>,
    triangles: Vec<[[f32; 3]; 3]>,
}

impl SurfaceIndex {
    /// Indexes `mesh` for distances up to `cap` (> 0).
    pub fn new(mesh: &Mesh, cap: f32) -> Self {
        assert!(cap > 0.0, "the cap must be positive");
        let triangles: Vec<[[f32; 3]; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| mesh.positions[i as usize]))
            .collect();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for t in &triangles {
            for p in t {
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        if triangles.is_empty() {
            return Self {
                cap,
                origin: [0.0; 3],
                cells: [0; 3],
                starts: vec![0],
                items: Vec::new(),
                triangles,
            };
        }
        let cells: [usize; 3] =
            std::array::from_fn(|a| (((hi[a] - lo[a]) / cap).floor() as usize + 1).min(4096));
        let cell_of = |p: f32, a: usize| (((p - lo[a]) / cap) as usize).min(cells[a] - 1);
        let n = cells[0] * cells[1] * cells[2];
        let mut counts = vec![0u32; n + 1];
        let mut spans = Vec::with_capacity(triangles.len());
        for t in &triangles {
            let span: [[usize; 2]; 3] = std::array::from_fn(|a| {
                let mn = t[0][a].min(t[1][a]).min(t[2][a]);
                let mx = t[0][a].max(t[1][a]).max(t[2][a]);
                [cell_of(mn, a), cell_of(mx, a)]
            });
            for z in span[2][0]..=span[2][1] {
                for y in span[1][0]..=span[1][1] {
                    for x in span[0][0]..=span[0][1] {
                        counts[(z * cells[1] + y) * cells[0] + x + 1] += 1;
                    }
                }
            }
            spans.push(span);
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[n] as usize];
        for (k, span) in spans.iter().enumerate() {
            for z in span[2][0]..=span[2][1] {
                for y in span[1][0]..=span[1][1] {
                    for x in span[0][0]..=span[0][1] {
                        let c = (z * cells[1] + y) * cells[0] + x;
                        items[fill[c] as usize] = k as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        Self {
            cap,
            origin: lo,
            cells,
            starts: counts,
            items,
            triangles,
        }
    }

    /// No triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The distance from `p` to the mesh, or the cap when it is farther (or the mesh is
    /// empty).
    pub fn distance(&self, p: [f32; 3]) -> f32 {
        if self.triangles.is_empty() {
            return self.cap;
        }
        let mut range = [[0usize; 2]; 3];
        for a in 0..3 {
            let c = ((p[a] - self.origin[a]) / self.cap).floor() as i64;
            let lo = (c - 1).max(0);
            let hi = (c + 1).min(self.cells[a] as i64 - 1);
            if lo > hi {
                return self.cap;
            }
            range[a] = [lo as usize, hi as usize];
        }
        // The point's own cell first; then a cell is looked into only when its box is
        // nearer than the best distance so far.
        let own: [usize; 3] = std::array::from_fn(|a| {
            (((p[a] - self.origin[a]) / self.cap).floor().max(0.0) as usize).min(self.cells[a] - 1)
        });
        let mut best = self.cap * self.cap;
        let scan = |c: [usize; 3], best: &mut f32| {
            let i = (c[2] * self.cells[1] + c[1]) * self.cells[0] + c[0];
            let items = &self.items[self.starts[i] as usize..self.starts[i + 1] as usize];
            for &k in items {
                *best = best.min(point_triangle_distance_sq(p, &self.triangles[k as usize]));
            }
        };
        scan(own, &mut best);
        for z in range[2][0]..=range[2][1] {
            for y in range[1][0]..=range[1][1] {
                for x in range[0][0]..=range[0][1] {
                    let c = [x, y, z];
                    if c == own {
                        continue;
                    }
                    // Squared distance from p to the cell's box.
                    let mut d2 = 0.0f32;
                    for a in 0..3 {
                        let lo = self.origin[a] + c[a] as f32 * self.cap;
                        let hi = lo + self.cap;
                        let e = (lo - p[a]).max(p[a] - hi).max(0.0);
                        d2 += e * e;
                    }
                    if d2 < best {
                        scan(c, &mut best);
                    }
                }
            }
        }
        best.sqrt().min(self.cap)
    }

    /// [`SurfaceIndex::distance`] of every point, in parallel.
    pub fn distances(&self, points: &[[f32; 3]]) -> Vec<f32> {
        points.par_iter().map(|&p| self.distance(p)).collect()
    }
}

/// The connected pieces of `mesh` (triangles joined through vertices at the same
/// position) of which no vertex lies within `tolerance` of the surface `truth` indexes:
/// parts of an answer that the truth lacks (a speck, a ghost part). `tolerance` must be
/// below the index's cap.
pub fn spurious_components(mesh: &Mesh, truth: &SurfaceIndex, tolerance: f32) -> usize {
    let n = mesh.positions.len();
    // Vertices welded by position, then joined by the triangles (union-find).
    let mut weld: std::collections::HashMap<[u32; 3], u32> = std::collections::HashMap::new();
    let key = |p: &[f32; 3]| p.map(f32::to_bits);
    let id: Vec<u32> = mesh
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| *weld.entry(key(p)).or_insert(i as u32))
        .collect();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    for t in &mesh.triangles {
        let r0 = root(&mut parent, id[t[0] as usize]);
        for &v in &t[1..] {
            let r = root(&mut parent, id[v as usize]);
            if r != r0 {
                parent[r as usize] = r0;
            }
        }
    }
    let near = truth.distances(&mesh.positions);
    let mut pieces: std::collections::HashMap<u32, bool> = std::collections::HashMap::new();
    for t in &mesh.triangles {
        let r = root(&mut parent, id[t[0] as usize]);
        let touches = t.iter().any(|&v| near[v as usize] <= tolerance);
        *pieces.entry(r).or_insert(false) |= touches;
    }
    pieces.values().filter(|&&touches| !touches).count()
}

/// A truth prepared once for scoring several outputs against it: its surface samples
/// and index, and the observed surface's samples.
#[derive(Debug)]
pub struct Reference {
    iso: f32,
    truth_samples: Vec<[f32; 3]>,
    truth_index: SurfaceIndex,
    observed_samples: Vec<[f32; 3]>,
    /// The truth is the shape's own mesh (not a DF's isosurface).
    exact: bool,
}

impl Reference {
    /// The true DF and the observation at one level; the truth is the DF's isosurface at
    /// `iso` (voxels), as outputs given as DFs are meshed ([`Reference::score`]).
    pub fn new(truth: &Grid<f32>, observed: &ObservedLevel, iso: f32) -> Self {
        Self::build(&marching_cubes(truth, iso), observed, iso, false)
    }

    /// The true mesh (in voxels of the observation's level) and the observation; outputs
    /// given as DFs ([`Reference::score`]) are meshed at `iso`.
    pub fn from_mesh(truth: &Mesh, observed: &ObservedLevel, iso: f32) -> Self {
        Self::build(truth, observed, iso, true)
    }

    fn build(truth_mesh: &Mesh, observed: &ObservedLevel, iso: f32, exact: bool) -> Self {
        let observed_mesh = marching_cubes(&observed.front_distance_grid(), iso);
        let observed_samples = sample_surface(&observed_mesh, SAMPLES, 0x0b5e_77ed)
            .into_iter()
            .filter(|&p| observed.cell_front(p))
            .collect();
        Self {
            iso,
            truth_samples: sample_surface(truth_mesh, SAMPLES, 0x7e57_5eed),
            truth_index: SurfaceIndex::new(truth_mesh, TRUNCATION),
            observed_samples,
            exact,
        }
    }

    /// Whether the truth is the shape's own mesh ([`Reference::from_mesh`]).
    pub fn is_exact(&self) -> bool {
        self.exact
    }

    /// Observed-surface samples that the fidelity is measured on.
    pub fn observed_samples(&self) -> usize {
        self.observed_samples.len()
    }

    /// The scores of an output DF of the same level, meshed at the reference's level.
    pub fn score(&self, output: &Grid<f32>, observed: &ObservedLevel) -> SurfaceScores {
        self.score_mesh(&marching_cubes(output, self.iso), observed)
    }

    /// The scores of an output mesh in voxels of the level (as [`marching_cubes`] makes
    /// them; e.g. the pipeline's answer scaled to them).
    pub fn score_mesh(&self, mesh: &Mesh, observed: &ObservedLevel) -> SurfaceScores {
        let index = SurfaceIndex::new(mesh, TRUNCATION);
        let samples = sample_surface(mesh, SAMPLES, 0x0c7e_5eed);
        let to_truth = self.truth_index.distances(&samples);
        let to_output = index.distances(&self.truth_samples);
        let seen = |pts: &[[f32; 3]], d: &[f32]| -> Vec<f32> {
            pts.iter()
                .zip(d)
                .filter(|(p, _)| observed_voxel(observed, **p))
                .map(|(_, &d)| d)
                .collect()
        };
        let (seen_to_truth, seen_to_output) = (
            seen(&samples, &to_truth),
            seen(&self.truth_samples, &to_output),
        );
        let fidelity = if self.observed_samples.is_empty() {
            1.0
        } else {
            share_within(&index.distances(&self.observed_samples), FIDELITY_TAU)
        };
        let free_violation = if samples.is_empty() {
            0.0
        } else {
            samples.iter().filter(|&&p| observed.cell_free(p)).count() as f32 / samples.len() as f32
        };
        SurfaceScores {
            f1_1: fscore(&to_truth, &to_output, 1.0),
            f1_2: fscore(&to_truth, &to_output, 2.0),
            chamfer: chamfer(&to_truth, &to_output, TRUNCATION),
            observed_precision: share_within(&seen_to_truth, 1.0),
            observed_recall: share_within(&seen_to_output, 1.0),
            observed_chamfer: chamfer(&seen_to_truth, &seen_to_output, TRUNCATION),
            fidelity,
            free_violation,
        }
    }
}

/// Whether the voxel holding `p` (voxel coordinates of the level) was observed.
fn observed_voxel(observed: &ObservedLevel, p: [f32; 3]) -> bool {
    let d = observed.dim();
    let mut i = [0usize; 3];
    for a in 0..3 {
        if p[a].is_nan() || p[a] < 0.0 {
            return false;
        }
        i[a] = (p[a] as usize).min(d - 1);
    }
    observed.state((i[2] * d + i[1]) * d + i[0]) != crate::observation::VoxelState::Unknown
}

/// [`Reference::new`] and [`Reference::score`] in one call.
pub fn surface_scores(
    output: &Grid<f32>,
    truth: &Grid<f32>,
    observed: &ObservedLevel,
    iso: f32,
) -> SurfaceScores {
    Reference::new(truth, observed, iso).score(output, observed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::UNKNOWN;

    /// The distance field of solid balls (0 inside), truncated: its isosurface at
    /// `iso` is one sphere of radius `r + iso` per ball.
    fn balls_df(dim: usize, balls: &[([f32; 3], f32)]) -> Grid<f32> {
        let mut g = Grid::cube(dim, 0.0f32);
        for z in 0..dim {
            for y in 0..dim {
                for x in 0..dim {
                    let p = [x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5];
                    let d = balls
                        .iter()
                        .map(|(c, r)| {
                            let l = ((p[0] - c[0]).powi(2)
                                + (p[1] - c[1]).powi(2)
                                + (p[2] - c[2]).powi(2))
                            .sqrt();
                            (l - r).max(0.0)
                        })
                        .fold(f32::INFINITY, f32::min);
                    *g.get_mut(x, y, z) = d.min(TRUNCATION);
                }
            }
        }
        g
    }

    fn ball(r: f32) -> Grid<f32> {
        balls_df(64, &[([32.0; 3], r)])
    }

    /// Everything observed as free space.
    fn all_free(dim: usize) -> ObservedLevel {
        ObservedLevel::from_tsdf(&Grid::cube(dim, TRUNCATION), dim).unwrap()
    }

    /// Nothing observed.
    fn nothing(dim: usize) -> ObservedLevel {
        ObservedLevel::from_tsdf(&Grid::cube(dim, UNKNOWN), dim).unwrap()
    }

    #[test]
    fn area_sampling_is_even_and_deterministic() {
        // Two unit squares side by side, one split in 2 triangles, one in 8 slivers:
        // the samples fall on each half equally often.
        let mut m = Mesh::new();
        m.positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        m.triangles = vec![[0, 1, 2], [0, 2, 3]];
        for k in 0..8u32 {
            let base = m.positions.len() as u32;
            let y0 = k as f32 / 8.0;
            let y1 = (k + 1) as f32 / 8.0;
            m.positions.extend([
                [1.0, y0, 0.0],
                [2.0, y0, 0.0],
                [2.0, y1, 0.0],
                [1.0, y1, 0.0],
            ]);
            m.triangles.push([base, base + 1, base + 2]);
            m.triangles.push([base, base + 2, base + 3]);
        }
        let s = sample_surface(&m, 20_000, 7);
        assert_eq!(s, sample_surface(&m, 20_000, 7));
        let left = s.iter().filter(|p| p[0] < 1.0).count() as f32 / s.len() as f32;
        assert!((left - 0.5).abs() < 0.02, "{left}");
        assert!(s.iter().all(|p| p[2] == 0.0 && (0.0..=2.0).contains(&p[0])));
        assert!(sample_surface(&Mesh::new(), 10, 1).is_empty());
    }

    #[test]
    fn index_distances_are_exact_and_capped() {
        let mut m = Mesh::new();
        m.positions = vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]];
        m.triangles = vec![[0, 1, 2]];
        let idx = SurfaceIndex::new(&m, 3.0);
        assert!((idx.distance([2.0, 2.0, 1.5]) - 1.5).abs() < 1e-5);
        assert!((idx.distance([-1.0, 2.0, 0.0]) - 1.0).abs() < 1e-5);
        assert_eq!(idx.distance([2.0, 2.0, 7.0]), 3.0);
        assert_eq!(idx.distance([50.0, 50.0, 0.0]), 3.0);
        assert_eq!(SurfaceIndex::new(&Mesh::new(), 3.0).distance([0.0; 3]), 3.0);
    }

    #[test]
    fn a_perfect_answer_scores_perfectly() {
        let gt = ball(14.0);
        let s = surface_scores(&gt, &gt, &nothing(64), 1.0);
        assert!(s.f1_1 > 0.999 && s.f1_2 > 0.999, "{s:?}");
        assert!(s.chamfer < 0.05, "{s:?}");
        assert_eq!(s.fidelity, 1.0);
        assert_eq!(s.free_violation, 0.0);
    }

    #[test]
    fn a_larger_sphere_is_off_by_its_offset() {
        // The output ball is 1.5 voxels larger: every surface point is 1.5 away.
        let gt = ball(14.0);
        let s = surface_scores(&ball(15.5), &gt, &nothing(64), 1.0);
        assert!(s.f1_1 < 0.01, "{s:?}");
        assert!(s.f1_2 > 0.99, "{s:?}");
        assert!((s.chamfer - 1.5).abs() < 0.1, "{s:?}");
        // Farther than the truncation: clamped.
        let s = surface_scores(&ball(20.0), &gt, &nothing(64), 1.0);
        assert!(
            (s.chamfer - TRUNCATION).abs() < 1e-4 && s.f1_2 == 0.0,
            "{s:?}"
        );
    }

    #[test]
    fn half_the_surface_gives_full_precision_and_half_recall() {
        // The truth is two equal balls, the output one of them: P = 1, R = 1/2, F = 2/3.
        let a = ([18.0, 32.0, 32.0], 9.0);
        let b = ([46.0, 32.0, 32.0], 9.0);
        let gt = balls_df(64, &[a, b]);
        let s = surface_scores(&balls_df(64, &[a]), &gt, &nothing(64), 1.0);
        assert!((s.f1_1 - 2.0 / 3.0).abs() < 0.03, "{s:?}");
        assert!((s.chamfer - 0.5 * TRUNCATION * 0.5).abs() < 0.1, "{s:?}");
    }

    #[test]
    fn the_true_mesh_against_itself_and_shifted() {
        let truth = marching_cubes(&ball(14.0), 1.0);
        let r = Reference::from_mesh(&truth, &nothing(64), 1.0);
        assert!(r.is_exact() && !Reference::new(&ball(14.0), &nothing(64), 1.0).is_exact());
        let s = r.score_mesh(&truth, &nothing(64));
        assert!(s.f1_1 > 0.999 && s.chamfer < 0.05, "{s:?}");
        // Moved by 1.5 voxels along x: the caps facing ±x are 1.5 away, the sides nearer.
        let mut moved = truth.clone();
        for p in &mut moved.positions {
            p[0] += 1.5;
        }
        let s = r.score_mesh(&moved, &nothing(64));
        assert!(s.f1_2 > 0.99 && s.f1_1 < 0.9 && s.f1_1 > 0.3, "{s:?}");
        assert!(s.chamfer > 0.5 && s.chamfer < 1.5, "{s:?}");
        // Nothing observed: the observed-region scores have no samples.
        assert_eq!((s.observed_precision, s.observed_recall), (0.0, 0.0));
    }

    #[test]
    fn observed_region_scores_look_at_observed_voxels_only() {
        // The truth is one ball at x < 32, the output that ball and a second one at
        // x > 32, where nothing was observed: globally half the output is wrong, in
        // the observed region none of it is.
        let a = ([18.0, 32.0, 32.0], 9.0);
        let b = ([46.0, 32.0, 32.0], 9.0);
        let truth = marching_cubes(&balls_df(64, &[a]), 1.0);
        let mut tsdf = Grid::cube(64, UNKNOWN);
        for z in 0..64 {
            for y in 0..64 {
                for x in 0..32 {
                    *tsdf.get_mut(x, y, z) = 1.0;
                }
            }
        }
        let obs = ObservedLevel::from_tsdf(&tsdf, 64).unwrap();
        let r = Reference::from_mesh(&truth, &obs, 1.0);
        let s = r.score_mesh(&marching_cubes(&balls_df(64, &[a, b]), 1.0), &obs);
        assert!((s.f1_1 - 2.0 / 3.0).abs() < 0.03, "{s:?}");
        assert!(
            s.observed_precision > 0.999 && s.observed_recall > 0.999,
            "{s:?}"
        );
        assert!(s.observed_chamfer < 0.05, "{s:?}");
        // Only the output's ball b: nothing of it in the observed region, and the truth
        // there is missed.
        let s = r.score_mesh(&marching_cubes(&balls_df(64, &[b]), 1.0), &obs);
        assert_eq!((s.observed_precision, s.observed_recall), (0.0, 0.0));
        assert!((s.observed_chamfer - TRUNCATION).abs() < 1e-4, "{s:?}");
    }

    #[test]
    fn fidelity_and_free_violation_against_an_observation() {
        // The scan saw the ball from everywhere (all voxels observed in front of it).
        let gt = ball(14.0);
        let obs = ObservedLevel::from_tsdf(&gt, 64).unwrap();
        let s = surface_scores(&gt, &gt, &obs, 1.0);
        assert!(s.fidelity > 0.99, "{s:?}");
        assert_eq!(s.free_violation, 0.0);
        // An answer 1.5 voxels too large keeps it within 2 voxels; one 5 voxels too large
        // loses it and lies in observed free space (≥ 3 voxels from the surface seen).
        let s = surface_scores(&ball(15.5), &gt, &obs, 1.0);
        assert!(s.fidelity > 0.99, "{s:?}");
        let s = surface_scores(&ball(19.0), &gt, &obs, 1.0);
        assert!(s.fidelity < 0.01, "{s:?}");
        assert!(s.free_violation > 0.99, "{s:?}");
        // Everything observed free: any surface violates it.
        let s = surface_scores(&gt, &gt, &all_free(64), 1.0);
        assert!(s.free_violation > 0.99, "{s:?}");
        // No output surface at all.
        let s = surface_scores(&Grid::cube(64, TRUNCATION), &gt, &obs, 1.0);
        assert_eq!(
            (s.f1_1, s.f1_2, s.fidelity, s.free_violation),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert!((s.chamfer - TRUNCATION).abs() < 1e-6);
    }
}
