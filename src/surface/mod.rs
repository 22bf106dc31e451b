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
//! # How it is computed
//!
//! Steps 1–3 run on bit rows (`rows`: one bit per voxel, rows along x in 128-bit
//! words): the flood and the descent are closures that move along a whole row with one
//! addition and across rows through a worklist of rows; the descent's masks (what may
//! be entered from which side) are evaluated only at the voxels the flood did not
//! reach; the components are runs of rows united with the touching runs of the
//! 26-neighbouring rows. Every voxel's sign and magnitude, and the report, are those of
//! the voxel-by-voxel definition above (tested against it bit for bit,
//! `the_bit_rows_sign_every_voxel_as_the_voxel_by_voxel_reference`).
//!
//! Imports: `conventions`, `grid`, `mesh`, `observation`.

use rayon::prelude::*;
use serde::Serialize;

use crate::conventions::{ISO_LEVEL, TRUNCATION, mesh_iso_level, voxel_size};
use crate::grid::Grid;
use crate::grid::rows::{self, RowBits};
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
    // Passable: above the shell (or NaN), or observed free space (looked up only where
    // the distance does not decide it).
    let open = RowBits::from_words(n, |i0, len| {
        let mut word = rows::pack(&data[i0..i0 + len], |v| !(v <= shell));
        if let Some(o) = observed {
            let mut rest = !word & rows::low_bits(len);
            while rest != 0 {
                let b = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                if o.is_free(i0 + b) {
                    word |= 1 << b;
                }
            }
        }
        word
    });

    // The box around everything that is not passable, one voxel wider: all beyond it is
    // outside and connected to the border (its voxels keep `d − level` as magnitude).
    let Some(bbox) = Bbox::of(&open.not()) else {
        return Ok(unsigned_outside(df, level));
    };

    // 1. Out: flood from the border through passable voxels (the same voxels as from
    //    the box's faces: beyond the box everything is passable).
    let mut out = open.border();
    let seeds: Vec<usize> = out.nonempty_rows().collect();
    rows::close(&mut out, seeds.into_iter(), &rows::Open(&open));
    drop(open);

    // 2. The descent: from Out towards the surface, while the distance does not grow,
    //    stays above `level` and is no valley floor. What it does not reach is inside.
    let valley = opts.valley * to_level;
    let masks = descent_masks(data, n, &out.not(), level, valley);
    let mut reached = out.clone();
    rows::close(&mut reached, out.nonempty_rows(), &masks);
    drop((out, masks));
    let mut inside = reached.not();
    drop(reached);

    // 3. Specks go.
    let scale = (n as f64 / 128.0).powi(3);
    let min_voxels = ((opts.min_component_voxels as f64 * scale).round() as usize).max(1);
    let rule = SpeckRule {
        share: opts.min_component_share,
        min_voxels,
        unseen_share: opts.min_unseen_share,
    };
    let report = remove_specks(&mut inside, rule, observed);

    // The field: `|d − level|` in the box, signs as decided (planes in parallel).
    let [lx, ly, lz] = bbox.lo;
    let [hx, hy, hz] = bbox.hi;
    let mut sdf = vec![0.0f32; n * n * n];
    sdf.par_chunks_mut(n * n)
        .enumerate()
        .for_each(|(z, plane)| {
            for (y, row) in plane.chunks_exact_mut(n).enumerate() {
                let at = (z * n + y) * n;
                let values = &data[at..at + n];
                if !((lz..=hz).contains(&z) && (ly..=hy).contains(&y)) {
                    for (v, &d) in row.iter_mut().zip(values) {
                        *v = outside_magnitude(d, level);
                    }
                    continue;
                }
                for x in (0..lx).chain(hx + 1..n) {
                    row[x] = outside_magnitude(values[x], level);
                }
                let r = z * n + y;
                for x in lx..=hx {
                    let magnitude = (values[x] - level).abs();
                    let m = if magnitude.is_nan() {
                        TRUNCATION
                    } else {
                        magnitude.clamp(MIN_MAGNITUDE, TRUNCATION)
                    };
                    row[x] = if inside.bit(r, x) { -m } else { m };
                }
            }
        });
    let sdf = Grid::from_vec([n; 3], sdf).expect("a cube");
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
        .par_iter()
        .map(|&v| outside_magnitude(v, level))
        .collect();
    SignedField {
        sdf: Grid::from_vec(df.dims(), data).expect("same dims"),
        report: SurfaceReport::default(),
        snap: None,
    }
}

/// The magnitude of a voxel outside the box of [`signed_field`]: `d − level`, at least
/// [`MIN_MAGNITUDE`] (the truncation where the DF is NaN).
#[inline]
fn outside_magnitude(d: f32, level: f32) -> f32 {
    if d.is_nan() {
        TRUNCATION
    } else {
        (d - level).clamp(MIN_MAGNITUDE, TRUNCATION)
    }
}

/// An axis-aligned box of voxels of an `n`³ grid, corners inclusive.
#[derive(Debug, Clone, Copy)]
struct Bbox {
    lo: [usize; 3],
    hi: [usize; 3],
}

impl Bbox {
    /// The box of the set bits, grown by one voxel (within the grid).
    fn of(bits: &RowBits) -> Option<Self> {
        let (mut lo, mut hi) = bits.bounds()?;
        for a in 0..3 {
            lo[a] = lo[a].saturating_sub(1);
            hi[a] = (hi[a] + 1).min(bits.n() - 1);
        }
        Some(Self { lo, hi })
    }
}

/// What the descent may enter, at the voxels `at` (those not Out; distances `data` of
/// an `n`³ grid): a voxel is entered from a neighbour whose distance is at least its
/// own, when its distance is above `level` and it is not a valley floor (within
/// `valley` of the least of its six neighbours' distances; beyond the grid counts as
/// the truncation).
fn descent_masks(data: &[f32], n: usize, at: &RowBits, level: f32, valley: f32) -> rows::Sided {
    let plane = n * n;
    rows::Sided::from_fn(at, |[x, y, z]| {
        let l = (z * n + y) * n + x;
        let d = data[l];
        let near = |ok: bool, j: usize| if ok { data[j] } else { TRUNCATION };
        let around = [
            near(x > 0, l.wrapping_sub(1)),
            near(x + 1 < n, l + 1),
            near(y > 0, l.wrapping_sub(n)),
            near(y + 1 < n, l + n),
            near(z > 0, l.wrapping_sub(plane)),
            near(z + 1 < n, l + plane),
        ];
        let least = around.iter().fold(f32::INFINITY, |a, &b| a.min(b));
        let enterable = d > level && !(d <= least + valley);
        // Entered from x − 1 (`up`), x + 1 (`dn`), y − 1, y + 1, z − 1, z + 1; a
        // neighbour beyond the grid does not exist.
        let exists = [x > 0, x + 1 < n, y > 0, y + 1 < n, z > 0, z + 1 < n];
        std::array::from_fn(|k| enterable && exists[k] && d <= around[k])
    })
}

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

/// Turns the small inside components outside (26-connected: a sheet one voxel thick
/// at a slant is one component); see [`SurfaceOptions::min_component_share`]. A
/// component is seen when one of its voxels was observed just behind a seen surface
/// (all are without an observation).
fn remove_specks(
    inside: &mut RowBits,
    rule: SpeckRule,
    observed: Option<&ObservedLevel>,
) -> SurfaceReport {
    let n = inside.n();
    let components = rows::components26(inside);
    let sizes: Vec<usize> = components
        .iter()
        .map(|c| c.iter().map(|&(_, s, e)| (e - s) as usize).sum())
        .collect();
    let seen = |c: &[(u32, u32, u32)]| {
        observed.is_none_or(|o| {
            c.iter().any(|&(r, s, e)| {
                (s..e).any(|x| o.state(r as usize * n + x as usize) == VoxelState::Behind)
            })
        })
    };
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let at_least = |s: usize, share: f32| s as f64 >= f64::from(share) * largest as f64;
    let mut report = SurfaceReport::default();
    for (c, &s) in components.iter().zip(&sizes) {
        let keep = s >= rule.min_voxels
            && at_least(s, rule.share)
            && (s == largest || at_least(s, rule.unseen_share) || seen(c));
        if keep {
            report.components += 1;
            report.inside_voxels += s;
        } else {
            report.removed_components += 1;
            report.removed_voxels += s;
            for &(r, s, e) in c {
                inside.clear_run(r as usize, s as usize, e as usize);
            }
        }
    }
    report
}
