//! Loading a dataset (see [`crate::dataset`]) into training batches.
//!
//! Grids are read from disk when a batch is assembled (in parallel); the operating
//! system's page cache keeps a dataset that fits in memory there, and one that does not
//! still trains. Every file is checked up front ([`check_files`]) so a broken dataset
//! fails before the first step, not hours into a run.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use crate::conventions::{COARSE_DIM, TRUNCATION, UNKNOWN, df_to_log};
use crate::dataset::{Manifest, Split, resolve};
use crate::grid::Grid;
use crate::grid::io::read_grid;
use crate::model::{GRID_VOXELS, INPUT_LEN, encode_complete, encode_partial};
use crate::rng::Rng;

/// One training or evaluation sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The shape's complete DF (`.df`).
    pub df: PathBuf,
    /// The partial scan (`.sdf`); `None` for a complete-shape sample (classifier only).
    pub scan: Option<PathBuf>,
    /// Class id (index into the manifest's classes).
    pub class: usize,
    /// Index of the shape in its split.
    pub shape: usize,
}

/// One sample per partial scan of `split` (EPN training and evaluation).
pub fn scan_samples(manifest: &Manifest, dir: &Path, split: Split) -> Vec<Sample> {
    let mut out = Vec::new();
    for (shape, e) in manifest.split(split).iter().enumerate() {
        let class = manifest.class_index(&e.class).expect("validated manifest");
        for s in &e.scans {
            out.push(Sample {
                df: resolve(dir, &e.df),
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
    if shift == [0, 0, 0] {
        return g.clone();
    }
    let d = g.dims();
    let mut out = Grid::new(d, pad);
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let src = (
                    x as isize - shift[0] as isize,
                    y as isize - shift[1] as isize,
                    z as isize - shift[2] as isize,
                );
                if let Some(v) = g.get_checked(src.0, src.1, src.2) {
                    *out.get_mut(x, y, z) = *v;
                }
            }
        }
    }
    out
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
/// sample), after `shift`; unknown padding for scans, known truncation for DFs.
pub fn sample_input(s: &Sample, shift: [i32; 3]) -> Result<Vec<f32>> {
    Ok(match &s.scan {
        Some(p) => encode_partial(&shift_grid(&read_grid32(p)?, shift, UNKNOWN))?,
        None => encode_complete(&shift_grid(&read_grid32(&s.df)?, shift, TRUNCATION))?,
    })
}

/// Loads a batch: inputs for every sample, plus targets and unknown masks when
/// `with_target` (EPN training). `shifts[i]` moves sample `i`.
pub fn load_batch(samples: &[&Sample], shifts: &[[i32; 3]], with_target: bool) -> Result<Batch> {
    assert_eq!(samples.len(), shifts.len());
    let parts: Vec<(Vec<f32>, Vec<f32>)> = samples
        .par_iter()
        .zip(shifts.par_iter())
        .map(|(s, &shift)| -> Result<(Vec<f32>, Vec<f32>)> {
            let input = sample_input(s, shift)?;
            let target = if with_target {
                let df = shift_grid(&read_grid32(&s.df)?, shift, TRUNCATION);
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
        let b = load_batch(&refs[..2], &[[2, 0, 0], [0, 0, 0]], true).unwrap();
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
        let b = load_batch(&refs[..1], &[[0, 0, 1]], false).unwrap();
        assert!(b.target.is_empty());
        assert!(b.input[GRID_VOXELS..].iter().all(|&k| k == 1.0));
        assert_eq!(b.classes, vec![0]);
        // A broken file is reported by name.
        std::fs::write(&samples[0].df, b"short").unwrap();
        let e = check_files(&samples).unwrap_err().to_string();
        assert!(e.contains(".df"), "{e}");
    }
}
