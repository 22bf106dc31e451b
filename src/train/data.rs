//! Loading a dataset (see [`crate::dataset`]) into training batches.
//!
//! Grids are read from disk when a batch is assembled (in parallel); the operating
//! system's page cache keeps a dataset that fits in memory there, and one that does not
//! still trains. Every file is checked up front ([`check_files`]) so a broken dataset
//! fails before the first step, not hours into a run.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use crate::conventions::{COARSE_DIM, KNOWN_THRESHOLD, TRUNCATION, UNKNOWN, df_to_log, is_known};
use crate::dataset::{Manifest, Split, resolve};
use crate::grid::Grid;
use crate::grid::io::read_grid;
use crate::model::{GRID_VOXELS, INPUT_LEN, encode_complete, encode_partial};
use crate::rng::Rng;

/// One training or evaluation sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The target: the shape's complete DF (`.df`), in the scan's frame.
    pub df: PathBuf,
    /// The partial scan (`.sdf`); `None` for a complete-shape sample (classifier only).
    pub scan: Option<PathBuf>,
    /// Class id (index into the manifest's classes).
    pub class: usize,
    /// Index of the shape in its split.
    pub shape: usize,
}

/// One sample per partial scan of `split` (EPN training and evaluation), each with its
/// own target ([`crate::dataset::ShapeEntry::target_of`]: the shape's DF, or for a scan
/// the capture stage put in another frame the DF in that frame).
pub fn scan_samples(manifest: &Manifest, dir: &Path, split: Split) -> Vec<Sample> {
    let mut out = Vec::new();
    for (shape, e) in manifest.split(split).iter().enumerate() {
        let class = manifest.class_index(&e.class).expect("validated manifest");
        for (i, s) in e.scans.iter().enumerate() {
            out.push(Sample {
                df: resolve(dir, e.target_of(i)),
                scan: Some(resolve(dir, s)),
                class,
                shape,
            });
        }
    }
    out
}

/// One sample per shape of `split`, as a complete DF.
pub fn complete_samples(manifest: &Manifest, dir: &Path, split: Split) -> Vec<Sample> {
    manifest
        .split(split)
        .iter()
        .enumerate()
        .map(|(shape, e)| Sample {
            df: resolve(dir, &e.df),
            scan: None,
            class: manifest.class_index(&e.class).expect("validated manifest"),
            shape,
        })
        .collect()
}

/// Checks that every file of `samples` exists and has the size of a 32³ grid file.
pub fn check_files(samples: &[Sample]) -> Result<()> {
    let expected = 24 + 4 * GRID_VOXELS as u64;
    let mut seen = std::collections::HashSet::new();
    for s in samples {
        for p in std::iter::once(&s.df).chain(s.scan.as_ref()) {
            if !seen.insert(p.clone()) {
                continue;
            }
            let len = std::fs::metadata(p)
                .with_context(|| format!("{}", p.display()))?
                .len();
            if len != expected {
                bail!(
                    "{}: {len} bytes, but a 32³ grid file has {expected} (the trainer works at 32³)",
                    p.display()
                );
            }
        }
    }
    Ok(())
}

/// Reads a grid file and checks that it is 32³.
pub fn read_grid32(path: &Path) -> Result<Grid<f32>> {
    let g = read_grid(path)?;
    if g.dims() != [COARSE_DIM; 3] {
        bail!(
            "{}: dims {:?}, the trainer works at 32³",
            path.display(),
            g.dims()
        );
    }
    Ok(g)
}

/// The grid moved by `shift` voxels (`out[p] = g[p − shift]`), `pad` where the source
/// falls outside.
pub fn shift_grid(g: &Grid<f32>, shift: [i32; 3], pad: f32) -> Grid<f32> {
    g.shifted(shift.map(|v| v as isize), pad)
}

/// A random shift with each component in `−max..=max`.
pub fn random_shift(rng: &mut Rng, max: i32) -> [i32; 3] {
    let m = max.max(0) as i64;
    [
        rng.int(-m, m) as i32,
        rng.int(-m, m) as i32,
        rng.int(-m, m) as i32,
    ]
}

/// One sample's augmentation: a scale about the grid's centre (the jitter of the box
/// fit that placed the object in the grid), then a shift by whole voxels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Augment {
    /// Voxels per axis, applied after the scale.
    pub shift: [i32; 3],
    /// The object's size in the output over its size in the input (1: unchanged).
    pub scale: f32,
}

impl Augment {
    /// No augmentation (evaluation).
    pub const NONE: Augment = Augment {
        shift: [0, 0, 0],
        scale: 1.0,
    };
}

/// A random augmentation: the shift of [`random_shift`], then (when `max_scale > 0`) a
/// scale uniform in `1 − max_scale ..= 1 + max_scale` from the same generator, so a run
/// without scale jitter draws the same shifts as before the jitter existed.
pub fn random_augment(rng: &mut Rng, max_shift: i32, max_scale: f32) -> Augment {
    let shift = random_shift(rng, max_shift);
    let scale = if max_scale > 0.0 {
        rng.range(1.0 - max_scale, 1.0 + max_scale)
    } else {
        1.0
    };
    Augment { shift, scale }
}

/// The grid scaled by `scale` about its centre: `out[p] = scale · g(c + (p − c) / scale)`
/// with `c` the centre, distances in voxels growing with the object (a truncated value
/// stays the truncation). Trilinear ([`Grid::sample_trilinear`]) where the eight
/// neighbours of the source point are inside and known, else the nearest voxel (so an
/// unknown region stays unknown and known surfaces keep their sign); `pad` outside.
/// `scan`: values are a partial TSDF (unknown stays [`UNKNOWN`], known values stay
/// known: a scaled value is kept above [`KNOWN_THRESHOLD`]); else an unsigned DF
/// (clamped to `0..=TRUNCATION`).
pub fn scale_grid(g: &Grid<f32>, scale: f32, pad: f32, scan: bool) -> Grid<f32> {
    if scale == 1.0 {
        return g.clone();
    }
    let d = g.dims();
    let known = |v: f32| if scan { is_known(v) } else { !v.is_nan() };
    let mut out = Grid::new(d, pad);
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let p = [x, y, z];
                let q: [f32; 3] = std::array::from_fn(|a| {
                    let c = (d[a] as f32 - 1.0) / 2.0;
                    c + (p[a] as f32 - c) / scale
                });
                let i0 = q.map(|v| v.floor() as isize);
                // Every corner of the source's cell inside the grid and known.
                let all_known = (0..8).all(|k: usize| {
                    g.get_checked(
                        i0[0] + (k & 1) as isize,
                        i0[1] + ((k >> 1) & 1) as isize,
                        i0[2] + ((k >> 2) & 1) as isize,
                    )
                    .is_some_and(|&c| known(c))
                });
                let v = if all_known {
                    // Index coordinates to the sampler's (voxel centres at i + 0.5).
                    g.sample_trilinear(q.map(|v| v + 0.5))
                } else {
                    *g.get_checked(
                        q[0].round() as isize,
                        q[1].round() as isize,
                        q[2].round() as isize,
                    )
                    .unwrap_or(&pad)
                };
                *out.get_mut(x, y, z) = if !known(v) {
                    v
                } else if v >= TRUNCATION {
                    // Truncated: at least the truncation, whatever the scale.
                    TRUNCATION
                } else if scan {
                    (v * scale).clamp(KNOWN_THRESHOLD * 0.99, TRUNCATION)
                } else {
                    (v * scale).clamp(0.0, TRUNCATION)
                };
            }
        }
    }
    out
}

/// The grid under `aug`: [`scale_grid`], then [`shift_grid`].
pub fn augment_grid(g: &Grid<f32>, aug: Augment, pad: f32, scan: bool) -> Grid<f32> {
    shift_grid(&scale_grid(g, aug.scale, pad, scan), aug.shift, pad)
}

/// A batch in the network's flat layout (`[N, C, Z, Y, X]`, row-major).
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Number of samples.
    pub n: usize,
    /// `n × 2 × 32³` network input.
    pub input: Vec<f32>,
    /// `n × 32³` target `ln(df + 1)` (empty when not requested).
    pub target: Vec<f32>,
    /// `n × 32³`: 1 where the input is unknown, else 0 (empty when not requested).
    pub unknown: Vec<f32>,
    /// Class ids.
    pub classes: Vec<usize>,
}

/// One sample's network input (partial scan, or the complete DF for a complete-shape
/// sample), under `aug`; unknown padding for scans, known truncation for DFs.
pub fn sample_input(s: &Sample, aug: Augment) -> Result<Vec<f32>> {
    Ok(match &s.scan {
        Some(p) => encode_partial(&augment_grid(&read_grid32(p)?, aug, UNKNOWN, true))?,
        None => encode_complete(&augment_grid(&read_grid32(&s.df)?, aug, TRUNCATION, false))?,
    })
}

/// Loads a batch: inputs for every sample, plus targets and unknown masks when
/// `with_target` (EPN training). `augs[i]` moves and scales sample `i` (its scan and
/// its target alike).
pub fn load_batch(samples: &[&Sample], augs: &[Augment], with_target: bool) -> Result<Batch> {
    assert_eq!(samples.len(), augs.len());
    let parts: Vec<(Vec<f32>, Vec<f32>)> = samples
        .par_iter()
        .zip(augs.par_iter())
        .map(|(s, &aug)| -> Result<(Vec<f32>, Vec<f32>)> {
            let input = sample_input(s, aug)?;
            let target = if with_target {
                let df = augment_grid(&read_grid32(&s.df)?, aug, TRUNCATION, false);
                df.data().iter().map(|&d| df_to_log(d)).collect()
            } else {
                Vec::new()
            };
            Ok((input, target))
        })
        .collect::<Result<_>>()?;
    let n = samples.len();
    let mut b = Batch {
        n,
        input: Vec::with_capacity(n * INPUT_LEN),
        classes: samples.iter().map(|s| s.class).collect(),
        ..Default::default()
    };
    for (input, target) in parts {
        if with_target {
            b.unknown.extend(
                input[GRID_VOXELS..]
                    .iter()
                    .map(|&k| if k < 0.0 { 1.0 } else { 0.0 }),
            );
            b.target.extend_from_slice(&target);
        }
        b.input.extend_from_slice(&input);
    }
    Ok(b)
}

/// A permutation of `0..n`, deterministic in the rng.
pub fn permutation(n: usize, rng: &mut Rng) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.int(0, i as i64) as usize;
        p.swap(i, j);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capture_stage_dataset_is_written_validated_and_loaded() {
        use crate::capture_sim::{CaptureScanner, standard_mix};
        use crate::dataset::{CameraKind, EmptyKind};
        let tmp = tempfile::tempdir().unwrap();
        // The standard mix on the phone's camera and at most 3 views (fast), every
        // other condition as it is.
        let mut mix = standard_mix();
        mix.cameras = vec![(CameraKind::Phone256, 1.0)];
        mix.views = [1, 3];
        let scanner = CaptureScanner::new(mix.clone()).unwrap();
        let spec = crate::datagen::DatasetSpec {
            out: tmp.path().to_path_buf(),
            train_per_class: 1,
            test_per_class: 0,
            trajectories: 2,
            seed: 31,
            resolution: 32,
            mesh_library: None,
            noise: false,
            library_part: None,
        };
        let scene = crate::dataset::SceneOptions::default();
        let g = crate::datagen::generate_dataset_by(&spec, &scene, &scanner, &|| {}).unwrap();
        let m = Manifest::load(tmp.path()).unwrap();
        assert_eq!(m, g.manifest);
        assert_eq!(m.capture.as_ref(), Some(&mix));
        let entries = &m.splits.train;
        assert_eq!(entries.len(), 8);
        let conditions: Vec<_> = entries.iter().flat_map(|e| &e.conditions).collect();
        assert_eq!(conditions.len(), 16);
        assert!(conditions.iter().all(|c| (1..=3).contains(&c.views)));
        // An object on a floor never has its empty pixels carved by auto.
        for c in &conditions {
            if c.empty_pixels == EmptyKind::Auto && c.floor_removed {
                assert_eq!(c.empty_applied, EmptyKind::Unknown, "{c:?}");
            }
        }
        // The loader reads every scan with its own target, and the observed surface
        // lies on that target's surface (the frames agree).
        let samples = scan_samples(&m, tmp.path(), Split::Train);
        assert_eq!(samples.len(), 16);
        check_files(&samples).unwrap();
        let (mut near, mut surface) = (0usize, 0usize);
        for s in &samples {
            let sdf = read_grid32(s.scan.as_ref().unwrap()).unwrap();
            let df = read_grid32(&s.df).unwrap();
            for (&v, &d) in sdf.data().iter().zip(df.data()) {
                if is_known(v) && v.abs() < 0.5 {
                    surface += 1;
                    near += (d < 1.5) as usize;
                }
            }
        }
        assert!(near as f32 > 0.85 * surface as f32, "{near} of {surface}");
        let own = entries
            .iter()
            .flat_map(|e| &e.scan_targets)
            .filter(|t| !t.ends_with("__0__.df"));
        assert!(own.count() > 0, "no scan in a frame of its own");
        let refs: Vec<&Sample> = samples.iter().take(4).collect();
        let b = load_batch(&refs, &[Augment::NONE; 4], true).unwrap();
        assert_eq!(
            (b.n, b.input.len(), b.target.len()),
            (4, 4 * INPUT_LEN, 4 * GRID_VOXELS)
        );
        // Deterministic from the seed.
        let mesh = crate::shapes::generate("chair", 5).unwrap();
        let a = crate::datagen::Scanner::scan(&scanner, &mesh, 1, 31, 0, 32).unwrap();
        let b = crate::datagen::Scanner::scan(&scanner, &mesh, 1, 31, 0, 32).unwrap();
        assert_eq!(a.sdf, b.sdf);
        assert_eq!(a.conditions, b.conditions);
    }

    #[test]
    fn shift_moves_values_and_pads() {
        let mut g = Grid::cube(4, 0.0f32);
        *g.get_mut(1, 1, 1) = 5.0;
        let s = shift_grid(&g, [1, 0, -1], 9.0);
        assert_eq!(*s.get(2, 1, 0), 5.0);
        assert_eq!(*s.get(1, 1, 1), 0.0);
        assert_eq!(*s.get(0, 0, 0), 9.0); // source x = −1
        assert_eq!(*s.get(1, 1, 3), 9.0); // source z = 4
        assert_eq!(shift_grid(&g, [0, 0, 0], 9.0), g);
    }

    /// The unsigned DF of a sphere of radius `r` about the centre of a `d`³ grid.
    fn sphere_df(d: usize, r: f32) -> Grid<f32> {
        let c = (d as f32 - 1.0) / 2.0;
        let mut g = Grid::cube(d, 0.0f32);
        for z in 0..d {
            for y in 0..d {
                for x in 0..d {
                    let p = [x as f32 - c, y as f32 - c, z as f32 - c];
                    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    *g.get_mut(x, y, z) = (n - r).clamp(0.0, TRUNCATION);
                }
            }
        }
        g
    }

    #[test]
    fn scaling_a_df_scales_the_shape_and_its_distances() {
        let g = sphere_df(32, 6.0);
        assert_eq!(scale_grid(&g, 1.0, TRUNCATION, false), g);
        for s in [0.9f32, 1.1] {
            let got = scale_grid(&g, s, TRUNCATION, false);
            let want = sphere_df(32, 6.0 * s);
            let worst = |near: f32| {
                got.data()
                    .iter()
                    .zip(want.data())
                    .filter(|(_, b)| **b < near)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max)
            };
            // Trilinear interpolation of a cone-like field: at most about a quarter of a
            // voxel (at the kink where the DF meets 0 on the surface) away from the
            // truncation, under half a voxel where truncated corners mix in.
            assert!(
                worst(2.0) < 0.3,
                "scale {s}: worst error {} voxels",
                worst(2.0)
            );
            assert!(
                worst(f32::INFINITY) < 0.5,
                "scale {s}: {}",
                worst(f32::INFINITY)
            );
            assert!(got.data().iter().all(|v| (0.0..=TRUNCATION).contains(v)));
        }
    }

    #[test]
    fn scaling_a_scan_keeps_unknown_unknown_and_known_known() {
        // Known in the lower half (x < 16), the surface at x = 10; unknown above.
        let mut g = Grid::cube(32, UNKNOWN);
        for z in 0..32 {
            for y in 0..32 {
                for x in 0..16 {
                    *g.get_mut(x, y, z) = (10.0 - x as f32).clamp(-0.9, TRUNCATION);
                }
            }
        }
        let s = scale_grid(&g, 1.1, UNKNOWN, true);
        // The centre 15.5 stays; x = 13 maps to 15.5 − 2.5/1.1 ≈ 13.23 (known).
        assert!(is_known(*s.get(13, 16, 16)));
        // x = 17 maps to ≈ 16.86: unknown stays unknown.
        assert_eq!(*s.get(17, 16, 16), UNKNOWN);
        // Far out along x = 0, the source ≈ 1.41: known, distance ≈ 8.6 · 1.1 → truncated.
        assert_eq!(*s.get(0, 16, 16), TRUNCATION);
        // Every known value stays known, with its sign.
        for (a, b) in s.data().iter().zip(g.data()) {
            if is_known(*b) && is_known(*a) {
                assert!(*a > KNOWN_THRESHOLD && *a <= TRUNCATION);
            }
        }
        // The surface moves with the scale: the zero crossing near x = 10 goes to
        // 15.5 + (10 − 15.5) · 1.1 = 9.45.
        let row: Vec<f32> = (0..16).map(|x| *s.get(x, 16, 16)).collect();
        let cross = (0..15)
            .find(|&x| row[x] > 0.0 && row[x + 1] <= 0.0)
            .unwrap();
        assert_eq!(cross, 9, "{row:?}");
        // Shrinking pads the border with unknown.
        let small = scale_grid(&g, 0.9, UNKNOWN, true);
        assert_eq!(*small.get(0, 16, 16), UNKNOWN);
    }

    #[test]
    fn random_augments_keep_the_shifts_of_a_run_without_scale_jitter() {
        for seed in 0..20 {
            let a = random_augment(&mut Rng::new(seed), 2, 0.0);
            assert_eq!(a.shift, random_shift(&mut Rng::new(seed), 2));
            assert_eq!(a.scale, 1.0);
            let b = random_augment(&mut Rng::new(seed), 2, 0.1);
            assert_eq!(b.shift, a.shift);
            assert!((0.9..=1.1).contains(&b.scale), "{}", b.scale);
        }
        let augs = augment_grid(&sphere_df(8, 2.0), Augment::NONE, TRUNCATION, false);
        assert_eq!(augs, sphere_df(8, 2.0));
    }

    #[test]
    fn permutations_are_deterministic_permutations() {
        let a = permutation(50, &mut Rng::new(3));
        let b = permutation(50, &mut Rng::new(3));
        assert_eq!(a, b);
        let mut s = a.clone();
        s.sort();
        assert_eq!(s, (0..50).collect::<Vec<_>>());
        assert_ne!(a, (0..50).collect::<Vec<_>>());
        let mut r = Rng::new(1);
        for _ in 0..100 {
            assert!(random_shift(&mut r, 2).iter().all(|v| (-2..=2).contains(v)));
        }
    }

    #[test]
    fn batches_pad_shifted_inputs_as_unknown_and_targets_as_truncation() {
        let dir = tempfile::tempdir().unwrap();
        let m = super::super::synthetic::write_synthetic_dataset(dir.path(), 2, [1, 0], 1).unwrap();
        let samples = scan_samples(&m, dir.path(), Split::Train);
        check_files(&samples).unwrap();
        let refs: Vec<&Sample> = samples.iter().collect();
        let sh = |shift| Augment { shift, scale: 1.0 };
        let b = load_batch(&refs[..2], &[sh([2, 0, 0]), Augment::NONE], true).unwrap();
        assert_eq!(b.n, 2);
        assert_eq!(b.input.len(), 2 * INPUT_LEN);
        assert_eq!(b.target.len(), 2 * GRID_VOXELS);
        // Sample 0 is shifted by +2 in x: column x = 0 is padding.
        assert_eq!(b.input[0], 3.0);
        assert_eq!(b.input[GRID_VOXELS], -1.0);
        assert_eq!(b.unknown[0], 1.0);
        assert!((b.target[0] - 4f32.ln()).abs() < 1e-6);
        // Unknown mask matches the flag channel of sample 1.
        for i in 0..GRID_VOXELS {
            let flag = b.input[INPUT_LEN + GRID_VOXELS + i];
            assert_eq!(
                b.unknown[GRID_VOXELS + i],
                if flag < 0.0 { 1.0 } else { 0.0 }
            );
        }
        let c = complete_samples(&m, dir.path(), Split::Train);
        let refs: Vec<&Sample> = c.iter().collect();
        let b = load_batch(&refs[..1], &[sh([0, 0, 1])], false).unwrap();
        assert!(b.target.is_empty());
        assert!(b.input[GRID_VOXELS..].iter().all(|&k| k == 1.0));
        assert_eq!(b.classes, vec![0]);
        // A broken file is reported by name.
        std::fs::write(&samples[0].df, b"short").unwrap();
        let e = check_files(&samples).unwrap_err().to_string();
        assert!(e.contains(".df"), "{e}");
    }
}
