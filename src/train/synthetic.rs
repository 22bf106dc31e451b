//! A tiny synthetic dataset for tests and smoke runs: unions of spheres and boxes with
//! analytic distance fields, and partial scans made by marking one side of a random
//! plane as unknown.
//!
//! Classes: `ball` (one or two spheres), `box` (one axis-aligned box) and `rod` (an
//! elongated box along a random axis). The complete DF is `min(|d|, 3)` of the union's
//! signed distance `d` at the voxel centres; a scan keeps the voxels on the camera side
//! of a plane through the object's centre (`d > −1` there, TSDF value `clamp(d, −3, 3)`)
//! and writes `-inf` (unknown) everywhere else.

use std::path::Path;

use anyhow::{Context, Result};

use crate::conventions::{COARSE_DIM, TRUNCATION, UNKNOWN, voxel_center};
use crate::dataset::{Manifest, ShapeEntry, Split};
use crate::grid::Grid;
use crate::grid::io::write_grid;
use crate::rng::Rng;

/// The synthetic classes.
pub const SYNTHETIC_CLASSES: [&str; 3] = ["ball", "box", "rod"];

/// One synthetic shape: its class, complete DF and partial scans (32³).
#[derive(Debug, Clone)]
pub struct SyntheticShape {
    /// Index into [`SYNTHETIC_CLASSES`].
    pub class: usize,
    /// Complete unsigned DF, truncated at 3.
    pub df: Grid<f32>,
    /// Partial TSDF scans.
    pub scans: Vec<Grid<f32>>,
}

enum Primitive {
    Sphere { c: [f32; 3], r: f32 },
    Box { c: [f32; 3], h: [f32; 3] },
}

impl Primitive {
    fn sdf(&self, p: [f32; 3]) -> f32 {
        match self {
            Primitive::Sphere { c, r } => {
                let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - r
            }
            Primitive::Box { c, h } => {
                let q: Vec<f32> = (0..3).map(|a| (p[a] - c[a]).abs() - h[a]).collect();
                let outside = q
                    .iter()
                    .map(|v| v.max(0.0) * v.max(0.0))
                    .sum::<f32>()
                    .sqrt();
                outside + q[0].max(q[1]).max(q[2]).min(0.0)
            }
        }
    }
}

fn primitives(class: usize, rng: &mut Rng) -> Vec<Primitive> {
    let mid = COARSE_DIM as f32 / 2.0;
    let jitter = |s: f32, rng: &mut Rng| {
        [
            mid + rng.range(-s, s),
            mid + rng.range(-s, s),
            mid + rng.range(-s, s),
        ]
    };
    match class {
        0 => {
            let mut v = vec![Primitive::Sphere {
                c: jitter(1.5, rng),
                r: rng.range(6.0, 10.0),
            }];
            if rng.chance(0.5) {
                let mut c = jitter(1.0, rng);
                c[1] += rng.range(5.0, 8.0);
                v.push(Primitive::Sphere {
                    c,
                    r: rng.range(3.0, 5.0),
                });
            }
            v
        }
        1 => vec![Primitive::Box {
            c: jitter(1.5, rng),
            h: [
                rng.range(5.0, 10.0),
                rng.range(5.0, 10.0),
                rng.range(5.0, 10.0),
            ],
        }],
        _ => {
            let axis = rng.int(0, 2) as usize;
            let mut h = [
                rng.range(1.5, 3.0),
                rng.range(1.5, 3.0),
                rng.range(1.5, 3.0),
            ];
            h[axis] = rng.range(9.0, 12.0);
            vec![Primitive::Box {
                c: jitter(1.0, rng),
                h,
            }]
        }
    }
}

fn signed_field(prims: &[Primitive]) -> Grid<f32> {
    let mut g = Grid::cube(COARSE_DIM, 0.0f32);
    for z in 0..COARSE_DIM {
        for y in 0..COARSE_DIM {
            for x in 0..COARSE_DIM {
                let p = voxel_center(COARSE_DIM, x, y, z);
                let d = prims.iter().map(|q| q.sdf(p)).fold(f32::INFINITY, f32::min);
                *g.get_mut(x, y, z) = d;
            }
        }
    }
    g
}

/// A partial scan of a signed field: voxels with `n·(p − centre) > offset` are unknown,
/// as are voxels deeper than one voxel inside the object.
fn scan(signed: &Grid<f32>, rng: &mut Rng) -> Grid<f32> {
    let mut n = [rng.normal(), rng.normal(), rng.normal()];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-6);
    n.iter_mut().for_each(|v| *v /= len);
    let offset = rng.range(-3.0, 3.0);
    let mid = COARSE_DIM as f32 / 2.0;
    let mut out = Grid::cube(COARSE_DIM, UNKNOWN);
    for z in 0..COARSE_DIM {
        for y in 0..COARSE_DIM {
            for x in 0..COARSE_DIM {
                let p = voxel_center(COARSE_DIM, x, y, z);
                let side = n[0] * (p[0] - mid) + n[1] * (p[1] - mid) + n[2] * (p[2] - mid);
                let d = *signed.get(x, y, z);
                if side <= offset && d > -1.0 {
                    *out.get_mut(x, y, z) = d.clamp(-TRUNCATION, TRUNCATION);
                }
            }
        }
    }
    out
}

/// Shape number `index` of class `class` (mod 3), with `n_scans` scans; deterministic in
/// `(seed, class, index)`.
pub fn synthetic_shape(seed: u64, class: usize, index: u64, n_scans: usize) -> SyntheticShape {
    let class = class % SYNTHETIC_CLASSES.len();
    let mut rng = Rng::derive(seed, &[class as u64, index]);
    let signed = signed_field(&primitives(class, &mut rng));
    let df = signed.map(|d| d.abs().min(TRUNCATION));
    let scans = (0..n_scans).map(|_| scan(&signed, &mut rng)).collect();
    SyntheticShape { class, df, scans }
}

/// Writes a synthetic dataset (manifest + `.df` / `.sdf` files) to `dir`:
/// `per_class[0]` training and `per_class[1]` test shapes per class, `n_scans` scans each.
pub fn write_synthetic_dataset(
    dir: &Path,
    seed: u64,
    per_class: [usize; 2],
    n_scans: usize,
) -> Result<Manifest> {
    let classes = SYNTHETIC_CLASSES.iter().map(|s| s.to_string()).collect();
    let mut manifest = Manifest::new(seed, COARSE_DIM, classes);
    for (si, split) in [Split::Train, Split::Test].into_iter().enumerate() {
        for (class, name) in SYNTHETIC_CLASSES.iter().enumerate() {
            let sub = format!("{}/{name}", split.name());
            std::fs::create_dir_all(dir.join(&sub)).with_context(|| format!("creating {sub}"))?;
            for i in 0..per_class[si] {
                // Test shapes use indices after the training ones: no shape is in both.
                let index = (si * 1_000_000 + i) as u64;
                let shape = synthetic_shape(seed, class, index, n_scans);
                let model = format!("{name}_{}_{i:06}", split.name());
                let df = format!("{sub}/{model}.df");
                write_grid(dir.join(&df), &shape.df)?;
                let mut scans = Vec::new();
                for (k, s) in shape.scans.iter().enumerate() {
                    let p = format!("{sub}/{model}__{k}__.sdf");
                    write_grid(dir.join(&p), s)?;
                    scans.push(p);
                }
                manifest.split_mut(split).push(ShapeEntry {
                    class: name.to_string(),
                    model,
                    df,
                    df_hi: None,
                    scans,
                    ..Default::default()
                });
            }
        }
    }
    manifest.save(dir)?;
    Ok(manifest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conventions::is_known;

    #[test]
    fn shapes_have_surfaces_and_partial_scans() {
        for class in 0..3 {
            let s = synthetic_shape(5, class, 1, 2);
            let surface = s.df.data().iter().filter(|&&d| d < 0.5).count();
            assert!(surface > 50, "class {class}: {surface} surface voxels");
            assert!(s.df.data().iter().all(|&d| (0.0..=3.0).contains(&d)));
            for sc in &s.scans {
                let known = sc.data().iter().filter(|&&v| is_known(v)).count();
                let n = sc.len();
                assert!(known > n / 10 && known < n * 9 / 10, "known {known} of {n}");
                // Known voxels agree with the DF in magnitude (truncated).
                for (v, d) in sc.data().iter().zip(s.df.data()) {
                    if is_known(*v) {
                        assert!((v.abs().min(3.0) - d).abs() < 1e-5);
                    }
                }
            }
        }
        let a = synthetic_shape(5, 1, 3, 1);
        let b = synthetic_shape(5, 1, 3, 1);
        assert_eq!(a.df, b.df);
        assert_eq!(a.scans, b.scans);
        assert_ne!(synthetic_shape(5, 1, 4, 1).df, a.df);
    }

    #[test]
    fn writes_a_loadable_dataset() {
        let dir = tempfile::tempdir().unwrap();
        let m = write_synthetic_dataset(dir.path(), 1, [2, 1], 2).unwrap();
        let back = Manifest::load(dir.path()).unwrap();
        assert_eq!(m, back);
        assert_eq!(back.split(Split::Train).len(), 6);
        assert_eq!(back.scan_count(Split::Test), 6);
        let g =
            crate::grid::io::read_grid(dir.path().join(&back.splits.train[0].scans[1])).unwrap();
        assert_eq!(g.dims(), [32, 32, 32]);
    }
}
