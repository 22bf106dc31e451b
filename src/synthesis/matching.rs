//! Patch features, the neighbours' candidates and the windowed search of one level.

use rayon::prelude::*;

use super::grids::near_surface;
use super::pca::Pca;
use super::{LevelOptions, MAX_PCA_DIMS, SynthesisOptions};
use crate::conventions::{ISO_LEVEL, TRUNCATION, linear_index, unlinear_index};

/// Query voxels projected and searched per parallel task.
const BLOCK: usize = 512;

/// One patch sample: its displacement and the matching linear offset.
#[derive(Debug, Clone, Copy)]
struct Tap {
    d: [isize; 3],
    linear: isize,
}

fn taps(dim: usize, radius: usize, step: usize) -> Vec<Tap> {
    let r = radius as isize;
    let steps: Vec<isize> = (-r..=r).step_by(step).collect();
    let mut out = Vec::with_capacity(steps.len().pow(3));
    for &dz in &steps {
        for &dy in &steps {
            for &dx in &steps {
                let d = [dx, dy, dz];
                let n = dim as isize;
                out.push(Tap {
                    d,
                    linear: (dz * n + dy) * n + dx,
                });
            }
        }
    }
    out
}

/// Where the values of a feature come from: the patch around a voxel at this level
/// and the patch around its parent at the level below.
pub(crate) struct Layout {
    dim: usize,
    fine: Vec<Tap>,
    coarse: Vec<Tap>,
    coarse_weight: f32,
    fine_reach: usize,
    coarse_reach: usize,
}

impl Layout {
    pub fn new(dim: usize, level: &LevelOptions, coarse_weight: f32) -> Self {
        let coarse = if coarse_weight > 0.0 {
            taps(dim / 2, level.coarse_radius, 1)
        } else {
            Vec::new()
        };
        Layout {
            dim,
            fine: taps(dim, level.patch_radius, level.patch_stride),
            coarse,
            coarse_weight,
            fine_reach: level.patch_radius,
            coarse_reach: level.coarse_radius,
        }
    }

    /// Feature length.
    pub fn len(&self) -> usize {
        self.fine.len() + self.coarse.len()
    }

    /// The feature of a voxel whose every value is the truncation (far from any
    /// surface).
    pub fn far(&self) -> Vec<f32> {
        let mut f = vec![TRUNCATION; self.fine.len()];
        f.extend(std::iter::repeat_n(
            self.coarse_weight * TRUNCATION,
            self.coarse.len(),
        ));
        f
    }

    /// The feature of voxel `v` of the `dim`³ grid `fine`, whose parent lives in the
    /// `(dim/2)`³ grid `coarse`, into `out`. Outside the grids reads the truncation.
    #[inline]
    pub fn gather(&self, fine: &[f32], coarse: &[f32], v: [usize; 3], out: &mut [f32]) {
        let (of, oc) = out.split_at_mut(self.fine.len());
        read_patch(fine, self.dim, v, &self.fine, self.fine_reach, 1.0, of);
        let c = [v[0] / 2, v[1] / 2, v[2] / 2];
        read_patch(
            coarse,
            self.dim / 2,
            c,
            &self.coarse,
            self.coarse_reach,
            self.coarse_weight,
            oc,
        );
    }
}

#[inline]
fn read_patch(
    grid: &[f32],
    dim: usize,
    v: [usize; 3],
    taps: &[Tap],
    reach: usize,
    weight: f32,
    out: &mut [f32],
) {
    let base = linear_index([dim; 3], v[0], v[1], v[2]) as isize;
    if v.iter().all(|&c| c >= reach && c + reach < dim) {
        // Taps of stride 1 come in rows of `2·reach + 1` along x: copied row by row
        // (`1.0 · x` is `x`, so the fine patch needs no product).
        let run = 2 * reach + 1;
        if taps.len() == run * run * run {
            for (o, t) in out.chunks_exact_mut(run).zip(taps.iter().step_by(run)) {
                let src = &grid[(base + t.linear) as usize..][..run];
                if weight == 1.0 {
                    o.copy_from_slice(src);
                } else {
                    for (a, &b) in o.iter_mut().zip(src) {
                        *a = weight * b;
                    }
                }
            }
            return;
        }
        for (o, t) in out.iter_mut().zip(taps) {
            *o = weight * grid[(base + t.linear) as usize];
        }
    } else {
        let n = dim as isize;
        for (o, t) in out.iter_mut().zip(taps) {
            let p = [
                v[0] as isize + t.d[0],
                v[1] as isize + t.d[1],
                v[2] as isize + t.d[2],
            ];
            let inside = p.iter().all(|&c| c >= 0 && c < n);
            *o = weight
                * if inside {
                    grid[(base + t.linear) as usize]
                } else {
                    TRUNCATION
                };
        }
    }
}

/// The search window: offsets sorted by their position penalty.
pub(crate) struct Window {
    taps: Vec<Tap>,
    /// `position_weight · ‖offset‖²`, ascending.
    penalty: Vec<f32>,
    radius: usize,
}

impl Window {
    pub fn new(dim: usize, radius: usize, weight: f32) -> Self {
        let mut all: Vec<(f32, Tap)> = taps(dim, radius, 1)
            .into_iter()
            .map(|t| {
                let d2 = t.d.iter().map(|c| c * c).sum::<isize>();
                (weight * d2 as f32, t)
            })
            .collect();
        // Stable: ties keep the z-y-x order.
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        Window {
            penalty: all.iter().map(|a| a.0).collect(),
            taps: all.into_iter().map(|a| a.1).collect(),
            radius,
        }
    }
}

/// The candidates of one neighbour at one level.
pub(crate) struct NeighbourCandidates<'a> {
    /// The neighbour's DF at this level: the values copied.
    values: &'a [f32],
    /// The voxels near the neighbour's surface (those with a feature), ascending.
    pub near: Vec<u32>,
    /// Per voxel: 0, or 1 + the index of its feature.
    index: FeatureIndex,
    /// Projected features, `stride` values each.
    feats: Vec<f32>,
}

/// Voxels in a run of [`FeatureIndex`].
const RUN: usize = 8;

/// Per voxel of a level: 0, or 1 + the index of its feature. Stored by runs of [`RUN`]
/// voxels (linear order): a table over all runs and the slots of only those holding a
/// featured voxel, a fraction of a dense per-voxel table (8 MB per neighbour at 128³).
struct FeatureIndex {
    /// Per run: 0, or 1 + its place in `slots`.
    runs: Vec<u32>,
    /// [`RUN`] entries per run that holds a featured voxel.
    slots: Vec<u32>,
}

impl FeatureIndex {
    /// The index of `featured` (voxels of a level of `len` voxels) in their order.
    fn new(len: usize, featured: &[u32]) -> Self {
        let mut runs = vec![0u32; len.div_ceil(RUN)];
        let mut slots = Vec::new();
        for (k, &i) in featured.iter().enumerate() {
            let run = &mut runs[i as usize / RUN];
            if *run == 0 {
                slots.extend([0u32; RUN]);
                *run = (slots.len() / RUN) as u32;
            }
            slots[(*run as usize - 1) * RUN + i as usize % RUN] = k as u32 + 1;
        }
        FeatureIndex { runs, slots }
    }

    /// 0, or 1 + the index of voxel `i`'s feature.
    #[inline]
    fn get(&self, i: usize) -> u32 {
        match self.runs[i / RUN] {
            0 => 0,
            run => self.slots[(run as usize - 1) * RUN + i % RUN],
        }
    }
}

/// All neighbours' candidates at one level, with their PCA.
pub(crate) struct CandidateSet<'a> {
    pca: Pca,
    pub neighbours: Vec<NeighbourCandidates<'a>>,
    /// The projection of a patch far from any surface.
    empty: Vec<f32>,
}

/// Builds the candidates of every neighbour: its near-surface voxels and their
/// projected features. `feature_fine[n]` is the grid the fine part of neighbour `n`'s
/// features is read from (its fine level, or its upsampled coarse level for a blurred
/// pass), `coarse[n]` its level below, `values[n]` its fine level. Only the near-surface
/// voxels `needed` marks get a feature (the others are never within a query's window);
/// the PCA is fitted on all of them alike. `None` when
/// the neighbours have too few near-surface voxels to fit a PCA.
pub(crate) fn build_candidates<'a>(
    feature_fine: &[&[f32]],
    coarse: &[&[f32]],
    values: &[&'a [f32]],
    layout: &Layout,
    level: &LevelOptions,
    opts: &SynthesisOptions,
    needed: &(dyn Fn(u32) -> bool + Sync),
) -> Option<CandidateSet<'a>> {
    let dim = layout.dim;
    let n = layout.len();
    let start = std::time::Instant::now();
    let lists: Vec<Vec<u32>> = feature_fine
        .iter()
        .map(|g| near_surface(g, dim, level.patch_radius, opts.band, ISO_LEVEL))
        .collect();
    let total: usize = lists.iter().map(|l| l.len()).sum();
    let samples = opts.pca_samples.min(total);
    if samples < 2 {
        return None;
    }
    // The PCA sample: evenly spaced over the concatenated lists.
    let mut starts = Vec::with_capacity(lists.len());
    let mut acc = 0usize;
    for l in &lists {
        starts.push(acc);
        acc += l.len();
    }
    let mut sample_feats = vec![0.0f32; samples * n];
    sample_feats
        .par_chunks_mut(n)
        .enumerate()
        .for_each(|(s, out)| {
            let g = (s as u128 * total as u128 / samples as u128) as usize;
            let nb = starts.partition_point(|&st| st <= g) - 1;
            let v = unlinear_index([dim; 3], lists[nb][g - starts[nb]] as usize);
            layout.gather(feature_fine[nb], coarse[nb], v, out);
        });
    let listed = start.elapsed();
    let pca = Pca::fit(&sample_feats, n, opts.pca_dims)?;
    let fitted = start.elapsed();
    let stride = pca.stride();
    let mut neighbours = Vec::with_capacity(lists.len());
    for (nb, list) in lists.into_iter().enumerate() {
        let featured: Vec<u32> = list.iter().copied().filter(|&i| needed(i)).collect();
        let mut feats = vec![0.0f32; featured.len() * stride];
        feats
            .par_chunks_mut(BLOCK * stride)
            .zip(featured.par_chunks(BLOCK))
            .for_each_init(Vec::new, |buf, (out, ids)| {
                buf.resize(ids.len() * n, 0.0);
                for (f, &i) in buf.chunks_exact_mut(n).zip(ids) {
                    let v = unlinear_index([dim; 3], i as usize);
                    layout.gather(feature_fine[nb], coarse[nb], v, f);
                }
                pca.project(buf, out);
            });
        let index = FeatureIndex::new(dim * dim * dim, &featured);
        neighbours.push(NeighbourCandidates {
            values: values[nb],
            near: list,
            index,
            feats,
        });
    }
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    tracing::debug!(
        dim,
        near = total,
        featured = neighbours
            .iter()
            .map(|c| c.feats.len() / stride)
            .sum::<usize>(),
        lists_ms = ms(listed),
        pca_ms = ms(fitted - listed),
        features_ms = ms(start.elapsed() - fitted),
        "synthesis candidates"
    );
    let mut empty = vec![0.0f32; stride];
    pca.project(&layout.far(), &mut empty);
    Some(CandidateSet {
        pca,
        neighbours,
        empty,
    })
}

#[inline(always)]
fn dist<const K: usize>(a: &[f32], b: &[f32]) -> f32 {
    let a: &[f32; K] = a[..K].try_into().expect("K values");
    let b: &[f32; K] = b[..K].try_into().expect("K values");
    let mut acc = [0.0f32; 4];
    for c in 0..K / 4 {
        for l in 0..4 {
            let d = a[4 * c + l] - b[4 * c + l];
            acc[l] += d * d;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// A match: the neighbour and the linear index of its voxel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Match {
    neighbour: u32,
    voxel: u32,
}

impl Match {
    const NONE: Match = Match {
        neighbour: u32::MAX,
        voxel: 0,
    };

    fn is_some(&self) -> bool {
        self.neighbour != u32::MAX
    }
}

/// Inserts a candidate strictly better than the worst kept, keeping the order (earlier
/// candidates win ties).
#[inline]
fn insert(best: &mut [Match], best_d: &mut [f32], d: f32, cand: Match) {
    let mut k = best.len() - 1;
    while k > 0 && best_d[k - 1] > d {
        best_d[k] = best_d[k - 1];
        best[k] = best[k - 1];
        k -= 1;
    }
    best_d[k] = d;
    best[k] = cand;
}

/// How one pass searches and combines.
pub(crate) struct Search<'s, 'a> {
    pub set: &'s CandidateSet<'a>,
    pub layout: &'s Layout,
    pub window: &'s Window,
    /// Matches kept per neighbour (`per_neighbour`) or over all neighbours.
    pub matches: usize,
    pub per_neighbour: bool,
    /// Weight of the current value among the proposals.
    pub estimate_weight: f32,
    pub vote_radius: usize,
}

impl Search<'_, '_> {
    /// Match slots per query voxel.
    pub fn slots(&self) -> usize {
        if self.per_neighbour {
            self.matches * self.set.neighbours.len()
        } else {
            self.matches
        }
    }

    /// The best candidates for the projected query feature `q` of voxel `v`, best first
    /// (per neighbour when `per_neighbour`); unfilled slots stay [`Match::NONE`].
    #[inline]
    fn search<const K: usize>(
        &self,
        q: &[f32],
        v: [usize; 3],
        best_all: &mut [Match],
        dist_all: &mut [f32],
    ) {
        best_all.fill(Match::NONE);
        dist_all.fill(f32::INFINITY);
        let dim = self.layout.dim;
        let m = self.matches;
        let vi = linear_index([dim; 3], v[0], v[1], v[2]);
        let r = self.window.radius;
        let inner = v.iter().all(|&c| c >= r && c + r < dim);
        let n = dim as isize;
        for (ni, c) in self.set.neighbours.iter().enumerate() {
            let (best, best_d) = if self.per_neighbour {
                (
                    &mut best_all[ni * m..(ni + 1) * m],
                    &mut dist_all[ni * m..(ni + 1) * m],
                )
            } else {
                (&mut best_all[..], &mut dist_all[..])
            };
            let worst = best.len() - 1;
            if c.index.get(vi) == 0 {
                // The neighbour has no surface here: its far patch is a candidate.
                let d = dist::<K>(q, &self.set.empty);
                if d < best_d[worst] {
                    let cand = Match {
                        neighbour: ni as u32,
                        voxel: vi as u32,
                    };
                    insert(best, best_d, d, cand);
                }
            }
            for (t, &pen) in self.window.taps.iter().zip(&self.window.penalty) {
                if pen >= best_d[worst] {
                    break;
                }
                if !inner {
                    let p = [
                        v[0] as isize + t.d[0],
                        v[1] as isize + t.d[1],
                        v[2] as isize + t.d[2],
                    ];
                    if p.iter().any(|&q| q < 0 || q >= n) {
                        continue;
                    }
                }
                let w = (vi as isize + t.linear) as usize;
                let id = c.index.get(w);
                if id == 0 {
                    continue;
                }
                let d = pen + dist::<K>(q, &c.feats[(id as usize - 1) * K..]);
                if d < best_d[worst] {
                    let cand = Match {
                        neighbour: ni as u32,
                        voxel: w as u32,
                    };
                    insert(best, best_d, d, cand);
                }
            }
        }
    }

    #[inline]
    fn value(&self, m: &Match, voxel: usize) -> f32 {
        self.set.neighbours[m.neighbour as usize].values[voxel]
    }

    /// Matches the query voxels `ids`: with `out`, stores their matches (`slots()` per
    /// voxel); without, writes their combined values into `values`.
    #[allow(clippy::too_many_arguments)]
    fn block<const K: usize>(
        &self,
        ids: &[u32],
        cur: &[f32],
        prev: &[f32],
        mut out: Option<&mut [Match]>,
        values: &mut [f32],
        scratch: &mut Scratch,
    ) {
        let n = self.layout.len();
        let slots = self.slots();
        let dim = self.layout.dim;
        scratch.feats.resize(ids.len() * n, 0.0);
        scratch.proj.resize(ids.len() * K, 0.0);
        scratch.best.resize(slots, Match::NONE);
        scratch.dists.resize(slots, 0.0);
        for (f, &i) in scratch.feats.chunks_exact_mut(n).zip(ids) {
            self.layout
                .gather(cur, prev, unlinear_index([dim; 3], i as usize), f);
        }
        self.set.pca.project(&scratch.feats, &mut scratch.proj);
        for (k, (&i, q)) in ids.iter().zip(scratch.proj.chunks_exact(K)).enumerate() {
            let v = unlinear_index([dim; 3], i as usize);
            self.search::<K>(q, v, &mut scratch.best, &mut scratch.dists);
            if let Some(out) = out.as_deref_mut() {
                out[k * slots..(k + 1) * slots].copy_from_slice(&scratch.best);
            } else {
                let (mut sum, mut count) = (0.0f32, 0.0f32);
                for m in scratch.best.iter().filter(|m| m.is_some()) {
                    sum += self.value(m, m.voxel as usize);
                    count += 1.0;
                }
                values[k] = combine(sum, count, cur[i as usize], self.estimate_weight);
            }
        }
    }

    /// Synthesizes the query voxels `ids` of the current estimate `cur` (previous level
    /// `prev`): their new values, in the order of `ids`.
    pub fn run(&self, ids: &[u32], cur: &[f32], prev: &[f32]) -> Vec<f32> {
        match self.set.pca.stride() {
            4 => self.run_k::<4>(ids, cur, prev),
            8 => self.run_k::<8>(ids, cur, prev),
            12 => self.run_k::<12>(ids, cur, prev),
            16 => self.run_k::<16>(ids, cur, prev),
            20 => self.run_k::<20>(ids, cur, prev),
            24 => self.run_k::<24>(ids, cur, prev),
            28 => self.run_k::<28>(ids, cur, prev),
            32 => self.run_k::<32>(ids, cur, prev),
            s => unreachable!("PCA stride {s} is a multiple of 4 up to {MAX_PCA_DIMS}"),
        }
    }

    fn run_k<const K: usize>(&self, ids: &[u32], cur: &[f32], prev: &[f32]) -> Vec<f32> {
        let mut values = vec![0.0f32; ids.len()];
        if self.vote_radius == 0 {
            values
                .par_chunks_mut(BLOCK)
                .zip(ids.par_chunks(BLOCK))
                .for_each_init(Scratch::default, |scratch, (v, chunk)| {
                    self.block::<K>(chunk, cur, prev, None, v, scratch)
                });
            return values;
        }
        let slots = self.slots();
        let mut matches = vec![Match::NONE; ids.len() * slots];
        matches
            .par_chunks_mut(BLOCK * slots)
            .zip(values.par_chunks_mut(BLOCK))
            .zip(ids.par_chunks(BLOCK))
            .for_each_init(Scratch::default, |scratch, ((o, v), chunk)| {
                self.block::<K>(chunk, cur, prev, Some(o), v, scratch)
            });
        self.vote(ids, &matches, cur)
    }

    /// Voting: the match `w` of query voxel `u` copies its patch, so it proposes the
    /// value at `w + (v − u)` for every query voxel `v` within `vote_radius` of `u`;
    /// each voxel takes the (estimate-weighted) mean of its proposals.
    fn vote(&self, ids: &[u32], matches: &[Match], cur: &[f32]) -> Vec<f32> {
        let dim = self.layout.dim;
        let slots = self.slots();
        // Slot of each query voxel's matches (1 + position in `ids`, 0 = not a query).
        let mut slot = vec![0u32; dim * dim * dim];
        for (k, &i) in ids.iter().enumerate() {
            slot[i as usize] = k as u32 + 1;
        }
        let r = self.vote_radius as isize;
        let d = dim as isize;
        ids.par_iter()
            .map(|&i| {
                let v = unlinear_index([dim; 3], i as usize);
                let (mut sum, mut count) = (0.0f32, 0.0f32);
                for dz in -r..=r {
                    for dy in -r..=r {
                        for dx in -r..=r {
                            let u = [v[0] as isize + dx, v[1] as isize + dy, v[2] as isize + dz];
                            if u.iter().any(|&c| c < 0 || c >= d) {
                                continue;
                            }
                            let s = slot[((u[2] * d + u[1]) * d + u[0]) as usize];
                            if s == 0 {
                                continue;
                            }
                            let ms = &matches[(s as usize - 1) * slots..][..slots];
                            for m in ms.iter().filter(|m| m.is_some()) {
                                let w = unlinear_index([dim; 3], m.voxel as usize);
                                let t =
                                    [w[0] as isize - dx, w[1] as isize - dy, w[2] as isize - dz];
                                if t.iter().any(|&c| c < 0 || c >= d) {
                                    continue;
                                }
                                sum += self.value(m, ((t[2] * d + t[1]) * d + t[0]) as usize);
                                count += 1.0;
                            }
                        }
                    }
                }
                combine(sum, count, cur[i as usize], self.estimate_weight)
            })
            .collect()
    }
}

/// The mean of `count` proposals summing to `sum` and of the current value with weight
/// `w`; the current value when nothing was proposed.
#[inline]
fn combine(sum: f32, count: f32, current: f32, w: f32) -> f32 {
    if count == 0.0 {
        return current;
    }
    ((sum + w * current) / (count + w)).clamp(0.0, TRUNCATION)
}

/// Scratch buffers of one parallel task.
#[derive(Default)]
struct Scratch {
    feats: Vec<f32>,
    proj: Vec<f32>,
    best: Vec<Match>,
    dists: Vec<f32>,
}
