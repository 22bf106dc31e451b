//! The signed answer (docs/design.md §5b): the completed unsigned DF of a level given a
//! sign — negative inside, positive outside, zero on the surface — so that the answer
//! is meshed at its zero level, where the object's surface is, instead of as a shell
//! around it.
//!
//! # How the sign is decided, voxel by voxel
//!
//! 1. **Certainly outside** (`Out`): the voxels whose distance exceeds the *shell* level
//!    ([`SurfaceOptions::shell`], by default [`mesh_iso_level`]: the unsigned level whose
//!    isosurface is known to be closed at that resolution), and the observed free space,
//!    flood-filled (6-connected) from the border of the grid. What the flood cannot reach
//!    is the object thickened by the shell.
//! 2. **The descent**: from `Out` towards the surface, a voxel is outside while the
//!    distance does not grow on the way in, stays above [`SurfaceOptions::level`] and
//!    the voxel is no valley floor (its distance within [`SurfaceOptions::valley`] of
//!    the least of its six neighbours'). What the descent does not reach is inside: the
//!    voxels nearer the surface than `level`, everything past the surface, and the floor
//!    of a valley the DF does not take below `level` (a part thinner or fainter than the
//!    shell, which so comes back as one part of about its thickness — not a doubled
//!    shell, not a gap). Gaps the shell closes and enclosed voids stay filled: the zero
//!    level is one closed, single-sheeted surface, about `level` out where the DF reaches
//!    the surface.
//!
//! 3. **Specks go**: inside components (26-connected) smaller than
//!    [`SurfaceOptions::min_component_share`] of the largest one, or than
//!    [`SurfaceOptions::min_component_voxels`], turn outside — isolated sensor outliers
//!    kept as "seen" surface and fragments of the synthesis; so do components of which
//!    no voxel was observed just behind a seen surface, smaller than
//!    [`SurfaceOptions::min_unseen_share`] of the largest: ghost parts the synthesis made
//!    in unseen space (an object is one piece; a part of it seen apart stays).
//!
//! 4. **Where the camera saw the surface, the mesh lies on the observation's own
//!    crossing** ([`SignedField::mesh`], [`SurfaceOptions::max_snap`]): the zero level
//!    is meshed, then each vertex is moved along its normal to the nearest zero
//!    crossing of the observed TSDF (outside the same way round, at most `max_snap`,
//!    the observation known all along the way; only where the level was observed at
//!    its own resolution, e.g. frames fused at 128³). The topology the sign gave stays (thin
//!    parts keep their two faces; a vertex with no such crossing nearby, on the unseen
//!    side, stays where it is), and the seen surface comes back to a fraction of a
//!    voxel instead of `level` out.
//!
//! The observation enters three times: its free space is certainly outside (step 1),
//! the DF the synthesis made already keeps its distances (the faithfulness contract), so
//! the descent finds the observed surface where the scan saw it, and step 4. (Forcing the fused
//! TSDF's own sign on the observed voxels was tried and measured worse: on
//! `eval --frames` it lowered the share of depth readings within 1 % of the diagonal
//! from 0.99 to 0.81.)
//!
//! Magnitudes are `|d − level|` of the completed DF `d`, at least [`MIN_MAGNITUDE`] so
//! that every voxel has a strict sign. The unsigned DF itself is not
//! changed: the paper's ℓ1 is taken on it.
//!
//! Imports: `conventions`, `grid`, `mesh`, `observation`.

use rayon::prelude::*;
use serde::Serialize;

use crate::conventions::{ISO_LEVEL, TRUNCATION, mesh_iso_level, voxel_size};
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::mesh::isosurface::marching_cubes;
use crate::observation::{ObservedLevel, VoxelState};

#[cfg(test)]
mod tests;

/// The smallest magnitude of the signed field (voxels): every voxel is strictly inside
/// or outside, so the zero level is well defined.
pub const MIN_MAGNITUDE: f32 = 1e-3;

/// How [`signed_field`] decides the sign; see the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SurfaceOptions {
    /// The unsigned level (voxels of the level) above which a voxel reached from the
    /// border is certainly outside; `None`: [`mesh_iso_level`] of the level.
    pub shell: Option<f32>,
    /// The level (voxels of 128³, scaled to the level: a quarter at 32³) at which the
    /// descent from outside stops: a voxel nearer the surface than this is inside. The
    /// surface comes out about this far out where the DF reaches it. At most half the
    /// shell.
    pub level: f32,
    /// A voxel whose distance is within this much (voxels of 128³, scaled like `level`)
    /// of the least of its six neighbours' is a valley floor (a part thinner or fainter than `level` seen by the DF): the
    /// descent stops there too, so the part stays.
    pub valley: f32,
    /// Inside components smaller than this share of the largest are removed.
    pub min_component_share: f32,
    /// Inside components of fewer voxels than this are removed (at 128³; scaled by
    /// `(dim / 128)³` at other levels, at least 1).
    pub min_component_voxels: usize,
    /// Inside components that hold no voxel observed just behind a seen surface (nothing
    /// of them was seen) and are smaller than this share of the largest are removed:
    /// ghost parts the synthesis made in unseen space (0: off; without an observation
    /// every component counts as seen).
    #[serde(default = "default_unsupported_share")]
    pub min_unseen_share: f32,
    /// How far (voxels of 128³, scaled like `level`) [`SignedField::mesh`] moves a
    /// vertex along its normal onto the observation's own crossing where the camera
    /// saw the surface, when the level was observed at its own resolution; 0: not at
    /// all (see the module docs).
    pub max_snap: f32,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self {
            shell: None,
            level: 1.0,
            valley: 0.1,
            min_component_share: 0.01,
            min_component_voxels: 64,
            min_unseen_share: default_unsupported_share(),
            max_snap: 1.5,
        }
    }
}

fn default_unsupported_share() -> f32 {
    0.25
}

impl SurfaceOptions {
    /// Checks the options.
    pub fn validate(&self) -> Result<(), SurfaceError> {
        if let Some(s) = self.shell
            && !(s.is_finite() && s > 0.0 && s < TRUNCATION)
        {
            return Err(SurfaceError::Options(format!(
                "shell: {s} must lie in (0, {TRUNCATION})"
            )));
        }
        if !(self.level.is_finite() && (0.0..ISO_LEVEL * 2.0).contains(&self.level)) {
            return Err(SurfaceError::Options(format!(
                "level: {} must lie in [0, {})",
                self.level,
                ISO_LEVEL * 2.0
            )));
        }
        if !(self.valley.is_finite() && self.valley >= 0.0) {
            return Err(SurfaceError::Options(format!(
                "valley: {} must be at least 0",
                self.valley
            )));
        }
        if !(0.0..=1.0).contains(&self.min_unseen_share) {
            return Err(SurfaceError::Options(format!(
                "min_unseen_share: {} must lie in [0, 1]",
                self.min_unseen_share
            )));
        }
        if !(self.max_snap.is_finite() && (0.0..=TRUNCATION).contains(&self.max_snap)) {
            return Err(SurfaceError::Options(format!(
                "max_snap: {} must lie in [0, {TRUNCATION}]",
                self.max_snap
            )));
        }
        if !(0.0..=1.0).contains(&self.min_component_share) {
            return Err(SurfaceError::Options(format!(
                "min_component_share: {} must lie in [0, 1]",
                self.min_component_share
            )));
        }
        Ok(())
    }
}

/// Errors of [`signed_field`].
#[derive(Debug, thiserror::Error)]
pub enum SurfaceError {
    /// The DF is not a cube, or the observation is of another level.
    #[error("{0}")]
    Dims(String),
    /// Invalid options.
    #[error("{0}")]
    Options(String),
}

/// What [`signed_field`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SurfaceReport {
    /// Inside voxels of the answer.
    pub inside_voxels: usize,
    /// Inside components kept.
    pub components: usize,
    /// Inside components removed as specks.
    pub removed_components: usize,
    /// Voxels of the removed components.
    pub removed_voxels: usize,
}

/// A signed answer: the field and what deciding its sign found.
#[derive(Debug, Clone)]
pub struct SignedField {
    /// Signed distances, voxels of the level: negative inside, positive outside.
    pub sdf: Grid<f32>,
    /// What was found.
    pub report: SurfaceReport,
    /// The observation's signed distances (voxels of the level, NaN where unknown) and
    /// the largest snap (voxels of the level), when there is one to snap to.
    snap: Option<(Grid<f32>, f32)>,
}

impl SignedField {
    /// The zero level as a mesh in the object frame (the cube `[0, 32]³`), triangles
    /// facing outwards; where the camera saw the surface, the vertices lie on the
    /// observation's own crossing (step 4 of the module docs).
    pub fn mesh(&self) -> Mesh {
        let mut mesh = marching_cubes(&self.sdf, 0.0);
        if let Some((observed, max)) = &self.snap {
            snap_to_observation(&mut mesh, observed, *max);
        }
        let s = voxel_size(self.sdf.dims()[0]);
        for p in &mut mesh.positions {
            *p = [p[0] * s, p[1] * s, p[2] * s];
        }
        mesh
    }
}

/// Moves every vertex of `mesh` (voxel coordinates of the level, gradient normals
/// pointing out) along its normal onto the nearest crossing of `observed` (signed,
/// NaN where unknown) within `max` voxels whose outside faces the same way, where
/// the observation is known all along the way; returns how many moved.
fn snap_to_observation(mesh: &mut Mesh, observed: &Grid<f32>, max: f32) -> usize {
    if mesh.normals.len() != mesh.positions.len() || max <= 0.0 {
        return 0;
    }
    const STEP: f32 = 0.25;
    let steps = (max / STEP).ceil() as i32;
    let sample = |p: [f32; 3]| sample_known(observed, p);
    let moved: Vec<Option<[f32; 3]>> = mesh
        .positions
        .par_iter()
        .zip(&mesh.normals)
        .map(|(&p, &n)| {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if !(len > 1e-6) {
                return None;
            }
            let n = [n[0] / len, n[1] / len, n[2] / len];
            let at = |t: f32| [p[0] + t * n[0], p[1] + t * n[1], p[2] + t * n[2]];
            let v0 = sample(p)?;
            // Walk away from the vertex both ways, nearest first: inwards while the
            // observation says outside, outwards while it says inside.
            let dir = if v0 >= 0.0 { -1.0 } else { 1.0 };
            let mut prev = (0.0f32, v0);
            for k in 1..=steps {
                let t = dir * (k as f32 * STEP).min(max);
                let v = sample(at(t))?;
                if (v < 0.0) != (prev.1 < 0.0) {
                    let f = prev.1 / (prev.1 - v);
                    return Some(at(prev.0 + f * (t - prev.0)));
                }
                prev = (t, v);
            }
            None
        })
        .collect();
    let mut count = 0;
    for (p, m) in mesh.positions.iter_mut().zip(moved) {
        if let Some(m) = m {
            *p = m;
            count += 1;
        }
    }
    count
}

/// The trilinear value of `grid` at `p` (voxel coordinates, samples at `i + 0.5`)
/// over its known (not NaN) corners, the weights renormalised over them; `None` outside
/// the grid or where the known corners weigh less than a half (the observation of a
/// surface is known only a voxel behind it, so a crossing needs the renormalisation).
fn sample_known(grid: &Grid<f32>, p: [f32; 3]) -> Option<f32> {
    let n = grid.dims();
    let mut base = [0usize; 3];
    let mut w = [0.0f32; 3];
    for a in 0..3 {
        let c = p[a] - 0.5;
        if !(c >= 0.0 && c <= (n[a] - 1) as f32) || n[a] < 2 {
            return None;
        }
        let b = (c.floor() as usize).min(n[a] - 2);
        base[a] = b;
        w[a] = c - b as f32;
    }
    let (mut v, mut known) = (0.0f32, 0.0f32);
    for corner in 0..8 {
        let o = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let s = *grid.get(base[0] + o[0], base[1] + o[1], base[2] + o[2]);
        if s.is_nan() {
            continue;
        }
        let wt = (0..3)
            .map(|a| if o[a] == 1 { w[a] } else { 1.0 - w[a] })
            .product::<f32>();
        v += wt * s;
        known += wt;
    }
    (known >= 0.5).then(|| v / known)
}

/// The completed unsigned DF `df` (a cube, voxels of its level) signed as the module docs
/// say, with the free space of `observed` (the same level) certainly outside.
pub fn signed_field(
    df: &Grid<f32>,
    observed: Option<&ObservedLevel>,
    opts: &SurfaceOptions,
) -> Result<SignedField, SurfaceError> {
    opts.validate()?;
    let dims = df.dims();
    let n = dims[0];
    if dims != [n; 3] || n < 2 {
        return Err(SurfaceError::Dims(format!(
            "a signed field needs a cube DF of at least 2³ voxels, not {dims:?}"
        )));
    }
    if let Some(o) = observed
        && o.dim() != n
    {
        return Err(SurfaceError::Dims(format!(
            "the observation is of {}³ voxels, the DF of {n}³",
            o.dim()
        )));
    }
    let shell = opts.shell.unwrap_or_else(|| mesh_iso_level(n));
    let to_level = n as f32 / 128.0;
    let level = (opts.level * to_level).min(0.5 * shell);
    let data = df.data();
    let passable =
        |i: usize| !(data[i] <= shell) || observed.is_some_and(|o: &ObservedLevel| o.is_free(i));

    // The box around everything that is not passable, one voxel wider: all beyond it is
    // outside and connected to the border.
    let Some(bbox) = Bbox::of(n, |i| !passable(i)) else {
        return Ok(unsigned_outside(df, level));
    };
    let m = bbox.size;
    let cells = m[0] * m[1] * m[2];
    let global = |l: usize| bbox.global(n, l);

    // 1. Out: flood from the box's faces through passable voxels.
    let open: Vec<bool> = (0..cells)
        .into_par_iter()
        .map(|l| passable(global(l)))
        .collect();
    let mut out = vec![false; cells];
    let mut stack: Vec<u32> = Vec::new();
    let [mx, my, mz] = m;
    for z in 0..mz {
        for y in 0..my {
            let row = (z * my + y) * mx;
            let whole = z == 0 || z + 1 == mz || y == 0 || y + 1 == my;
            let xs: Vec<usize> = if whole {
                (0..mx).collect()
            } else {
                vec![0, mx - 1]
            };
            for x in xs {
                let l = row + x;
                if open[l] && !out[l] {
                    out[l] = true;
                    stack.push(l as u32);
                }
            }
        }
    }
    while let Some(l) = stack.pop() {
        neighbours6(m, l as usize, |j| {
            if !out[j] && open[j] {
                out[j] = true;
                stack.push(j as u32);
            }
        });
    }
    drop(open);

    // 2. The descent: from Out towards the surface, while the distance does not grow,
    //    stays above `level` and is no valley floor. What it does not reach is inside.
    let d: Vec<f32> = (0..cells)
        .into_par_iter()
        .map(|l| data[global(l)])
        .collect();
    let mut inside = descend(&out, &d, m, level, opts.valley * to_level);

    // 3. Specks go.
    let scale = (n as f64 / 128.0).powi(3);
    let min_voxels = ((opts.min_component_voxels as f64 * scale).round() as usize).max(1);
    let seen = |l: usize| observed.is_none_or(|o| o.state(global(l)) == VoxelState::Behind);
    let rule = SpeckRule {
        share: opts.min_component_share,
        min_voxels,
        unseen_share: opts.min_unseen_share,
    };
    let report = remove_specks(&mut inside, m, rule, seen);

    // The field: `|d − level|`, signs as decided (planes of the box in parallel).
    let mut sdf = unsigned_outside(df, level).sdf;
    let [lx, ly, lz] = bbox.lo;
    sdf.data_mut()
        .par_chunks_mut(n * n)
        .enumerate()
        .filter(|(z, _)| (lz..lz + mz).contains(z))
        .for_each(|(z, plane)| {
            for y in 0..my {
                for x in 0..mx {
                    let l = ((z - lz) * my + y) * mx + x;
                    let j = (y + ly) * n + x + lx;
                    let magnitude = (data[z * n * n + j] - level).abs();
                    let v = if magnitude.is_nan() {
                        TRUNCATION
                    } else {
                        magnitude.clamp(MIN_MAGNITUDE, TRUNCATION)
                    };
                    plane[j] = if inside[l] { -v } else { v };
                }
            }
        });
    // Only an observation of the level itself is sharp enough to snap to: one made at a
    // coarser level (a 32³ TSDF seen at 128³) places the surface to a coarse voxel, and
    // snapping to it was measured worse (`eval`, 16 TSDF scans: F@1 0.501 → 0.489).
    let snap = observed
        .filter(|o| opts.max_snap > 0.0 && o.factor() == 1)
        .map(|o| (observed_signed(o), opts.max_snap * to_level));
    Ok(SignedField { sdf, report, snap })
}

/// The observation's signed distances (voxels of its level; NaN where unknown).
fn observed_signed(o: &ObservedLevel) -> Grid<f32> {
    let n = o.dim();
    let data = (0..n * n * n)
        .into_par_iter()
        .map(|i| match o.state(i) {
            VoxelState::Unknown => f32::NAN,
            VoxelState::Front => o.distance(i),
            VoxelState::Behind => -o.distance(i),
        })
        .collect();
    Grid::from_vec([n; 3], data).expect("a cube")
}

/// Everything outside: the DF's distances above `level`.
fn unsigned_outside(df: &Grid<f32>, level: f32) -> SignedField {
    let data = df
        .data()
        .iter()
        .map(|&v| {
            if v.is_nan() {
                TRUNCATION
            } else {
                (v - level).clamp(MIN_MAGNITUDE, TRUNCATION)
            }
        })
        .collect();
    SignedField {
        sdf: Grid::from_vec(df.dims(), data).expect("same dims"),
        report: SurfaceReport::default(),
        snap: None,
    }
}

/// An axis-aligned box of voxels of an `n`³ grid.
#[derive(Debug, Clone, Copy)]
struct Bbox {
    lo: [usize; 3],
    size: [usize; 3],
}

impl Bbox {
    /// The box of the voxels where `hit` holds, grown by one voxel (within the grid).
    fn of(n: usize, hit: impl Fn(usize) -> bool + Sync) -> Option<Self> {
        let planes: Vec<Option<([usize; 3], [usize; 3])>> = (0..n)
            .into_par_iter()
            .map(|z| {
                let mut b: Option<([usize; 3], [usize; 3])> = None;
                for y in 0..n {
                    for x in 0..n {
                        if hit((z * n + y) * n + x) {
                            let (lo, hi) = b.get_or_insert(([x, y, z], [x, y, z]));
                            for (a, c) in [x, y, z].into_iter().enumerate() {
                                lo[a] = lo[a].min(c);
                                hi[a] = hi[a].max(c);
                            }
                        }
                    }
                }
                b
            })
            .collect();
        let (mut lo, mut hi) = planes.into_iter().flatten().reduce(|a, b| {
            (
                [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
                [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
            )
        })?;
        for a in 0..3 {
            lo[a] = lo[a].saturating_sub(1);
            hi[a] = (hi[a] + 1).min(n - 1);
        }
        Some(Self {
            lo,
            size: [0, 1, 2].map(|a| hi[a] - lo[a] + 1),
        })
    }

    fn local_xyz(&self, l: usize) -> [usize; 3] {
        let [mx, my, _] = self.size;
        [l % mx, (l / mx) % my, l / (mx * my)]
    }

    fn global(&self, n: usize, l: usize) -> usize {
        let p = self.local_xyz(l);
        ((p[2] + self.lo[2]) * n + p[1] + self.lo[1]) * n + p[0] + self.lo[0]
    }
}

/// Per voxel of a box of `m` voxels (distances `d`): inside when neither in `out` nor
/// reached by the descent from `out` — to a neighbour whose distance is at most the
/// current voxel's, above `level`, and not a valley floor (within `valley` of the least
/// of its six neighbours' distances; beyond the box counts as outside, at the
/// truncation).
fn descend(out: &[bool], d: &[f32], m: [usize; 3], level: f32, valley: f32) -> Vec<bool> {
    let [mx, my, _] = m;
    let steps = [(0usize, 1usize), (1, mx), (2, mx * my)];
    let xyz = |l: usize| [l % mx, (l / mx) % my, l / (mx * my)];
    let floor: Vec<bool> = (0..d.len())
        .into_par_iter()
        .map(|l| {
            if out[l] {
                return false;
            }
            let p = xyz(l);
            let mut least = f32::INFINITY;
            for (a, step) in steps {
                let lo = if p[a] > 0 { d[l - step] } else { TRUNCATION };
                let hi = if p[a] + 1 < m[a] {
                    d[l + step]
                } else {
                    TRUNCATION
                };
                least = least.min(lo).min(hi);
            }
            d[l] <= least + valley
        })
        .collect();
    let mut reached = out.to_vec();
    // Seeds: the voxels of `out` next to one that is not (the rest cannot lead anywhere).
    let mut stack: Vec<u32> = (0..d.len())
        .into_par_iter()
        .filter(|&l| {
            let mut edge = false;
            if out[l] {
                neighbours6(m, l, |j| edge |= !out[j]);
            }
            edge
        })
        .map(|l| l as u32)
        .collect();
    while let Some(l) = stack.pop() {
        let l = l as usize;
        neighbours6(m, l, |j| {
            if !reached[j] && d[j] <= d[l] && d[j] > level && !floor[j] {
                reached[j] = true;
                stack.push(j as u32);
            }
        });
    }
    reached.into_iter().map(|r| !r).collect()
}

/// Calls `f` with each 6-neighbour of voxel `l` (linear index) of a box of `m` voxels.
#[inline]
fn neighbours6(m: [usize; 3], l: usize, mut f: impl FnMut(usize)) {
    let [mx, my, mz] = m;
    let plane = mx * my;
    let (x, y, z) = (l % mx, (l / mx) % my, l / plane);
    if x > 0 {
        f(l - 1);
    }
    if x + 1 < mx {
        f(l + 1);
    }
    if y > 0 {
        f(l - mx);
    }
    if y + 1 < my {
        f(l + mx);
    }
    if z > 0 {
        f(l - plane);
    }
    if z + 1 < mz {
        f(l + plane);
    }
}

/// Calls `f` with each 26-neighbour of voxel `l` (linear index) of a box of `m` voxels.
#[inline]
fn neighbours26(m: [usize; 3], l: usize, mut f: impl FnMut(usize)) {
    let [mx, my, mz] = m;
    let plane = mx * my;
    let (x, y, z) = (l % mx, (l / mx) % my, l / plane);
    for zz in z.saturating_sub(1)..=(z + 1).min(mz - 1) {
        for yy in y.saturating_sub(1)..=(y + 1).min(my - 1) {
            for xx in x.saturating_sub(1)..=(x + 1).min(mx - 1) {
                let j = (zz * my + yy) * mx + xx;
                if j != l {
                    f(j);
                }
            }
        }
    }
}

/// Turns the small inside components outside (26-connected: a sheet one voxel thick
/// at a slant is one component); see
/// [`SurfaceOptions::min_component_share`].
/// Which inside components [`remove_specks`] keeps.
#[derive(Clone, Copy)]
struct SpeckRule {
    /// At least this share of the largest.
    share: f32,
    /// At least this many voxels.
    min_voxels: usize,
    /// Unseen (no voxel observed): at least this share of the largest.
    unseen_share: f32,
}

fn remove_specks(
    inside: &mut [bool],
    m: [usize; 3],
    rule: SpeckRule,
    seen: impl Fn(usize) -> bool,
) -> SurfaceReport {
    let mut label = vec![u32::MAX; inside.len()];
    let mut sizes: Vec<usize> = Vec::new();
    let mut any_seen: Vec<bool> = Vec::new();
    let mut stack: Vec<u32> = Vec::new();
    for seed in 0..inside.len() {
        if !inside[seed] || label[seed] != u32::MAX {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0usize;
        let mut was_seen = false;
        label[seed] = id;
        stack.push(seed as u32);
        while let Some(l) = stack.pop() {
            let l = l as usize;
            size += 1;
            was_seen = was_seen || seen(l);
            neighbours26(m, l, |j| {
                if inside[j] && label[j] == u32::MAX {
                    label[j] = id;
                    stack.push(j as u32);
                }
            });
        }
        sizes.push(size);
        any_seen.push(was_seen);
    }
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let at_least = |s: usize, share: f32| s as f64 >= f64::from(share) * largest as f64;
    let keep: Vec<bool> = sizes
        .iter()
        .zip(&any_seen)
        .map(|(&s, &was_seen)| {
            s >= rule.min_voxels
                && at_least(s, rule.share)
                && (was_seen || s == largest || at_least(s, rule.unseen_share))
        })
        .collect();
    let mut report = SurfaceReport::default();
    for (s, &k) in sizes.iter().zip(&keep) {
        if k {
            report.components += 1;
            report.inside_voxels += s;
        } else {
            report.removed_components += 1;
            report.removed_voxels += s;
        }
    }
    if report.removed_components > 0 {
        for (v, &l) in inside.iter_mut().zip(&label) {
            if l != u32::MAX && !keep[l as usize] {
                *v = false;
            }
        }
    }
    report
}
