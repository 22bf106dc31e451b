//! Principal component analysis of patch features (paper §7: "we perform a PCA
//! projection over the features of the neighbours").
//!
//! Features are stored sample-major (each sample's values contiguous), which is the
//! column-major `n × m` matrix nalgebra (and its matrixmultiply GEMM) reads directly.

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, SymmetricEigen};

/// A fitted projection of `n`-dimensional features onto their `k` leading principal
/// axes (padded with zero axes up to `stride`, a multiple of 4, for the SIMD distance).
#[derive(Debug, Clone)]
pub(crate) struct Pca {
    n: usize,
    stride: usize,
    /// `stride × n`: row `j < k` is the `j`-th principal axis, the rest are zero.
    basis: DMatrix<f32>,
    /// `basis · mean`, subtracted after the product.
    offset: Vec<f32>,
    /// Share of the total variance the kept axes explain.
    explained: f32,
}

impl Pca {
    /// Fits the projection on `m = samples.len() / n` samples. `k` is clamped to `n`.
    /// Returns `None` when there are fewer than two samples.
    pub fn fit(samples: &[f32], n: usize, k: usize) -> Option<Pca> {
        let m = samples.len() / n;
        if m < 2 || n == 0 {
            return None;
        }
        let k = k.clamp(1, n);
        let x = DMatrixView::from_slice(&samples[..m * n], n, m);
        let mut mean = vec![0.0f64; n];
        for col in x.column_iter() {
            for (a, &v) in mean.iter_mut().zip(col.iter()) {
                *a += v as f64;
            }
        }
        for a in &mut mean {
            *a /= m as f64;
        }
        let mut centred = x.into_owned();
        for mut col in centred.column_iter_mut() {
            for (v, &mu) in col.iter_mut().zip(&mean) {
                *v -= mu as f32;
            }
        }
        let cov32 = &centred * centred.transpose();
        let cov = cov32.map(|v| v as f64 / (m - 1) as f64);
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            eig.eigenvalues[b]
                .total_cmp(&eig.eigenvalues[a])
                .then(a.cmp(&b))
        });
        let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
        let kept: f64 = order[..k]
            .iter()
            .map(|&i| eig.eigenvalues[i].max(0.0))
            .sum();
        let stride = k.div_ceil(4) * 4;
        let mut basis = DMatrix::<f32>::zeros(stride, n);
        for (row, &i) in order[..k].iter().enumerate() {
            let v = eig.eigenvectors.column(i);
            // A fixed sign (largest component positive) keeps the result reproducible.
            let big = (0..n)
                .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()).then(b.cmp(&a)))
                .unwrap_or(0);
            let sign = if v[big] < 0.0 { -1.0 } else { 1.0 };
            for j in 0..n {
                basis[(row, j)] = (sign * v[j]) as f32;
            }
        }
        let offset = (0..stride)
            .map(|r| (0..n).map(|j| basis[(r, j)] as f64 * mean[j]).sum::<f64>() as f32)
            .collect();
        Some(Pca {
            n,
            stride,
            basis,
            offset,
            explained: if total > 0.0 {
                (kept / total) as f32
            } else {
                1.0
            },
        })
    }

    /// Length of one projected feature (the kept axes, padded to a multiple of 4).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Share of the variance of the fitted samples the kept axes explain.
    #[allow(dead_code)]
    pub fn explained(&self) -> f32 {
        self.explained
    }

    /// Projects `m` features (`feats`, `m · n` values, sample-major) into `out`
    /// (`m · stride` values, sample-major).
    pub fn project(&self, feats: &[f32], out: &mut [f32]) {
        let m = feats.len() / self.n;
        debug_assert_eq!(out.len(), m * self.stride);
        if m == 0 {
            return;
        }
        let x = DMatrixView::from_slice(feats, self.n, m);
        let mut y = DMatrixViewMut::from_slice(out, self.stride, m);
        y.gemm(1.0, &self.basis, &x, 0.0);
        for mut col in y.column_iter_mut() {
            for (v, &o) in col.iter_mut().zip(&self.offset) {
                *v -= o;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn finds_the_dominant_axis_and_preserves_distances_in_its_span() {
        // Samples on a line along (1, 2, 2)/3 plus tiny noise in 5 dims.
        let mut rng = Rng::new(3);
        let n = 5;
        let dir = [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 0.0, 0.0];
        let mut s = Vec::new();
        for _ in 0..500 {
            let t = rng.range(-4.0, 4.0);
            for d in dir {
                s.push(10.0 + t * d + 0.001 * rng.normal());
            }
        }
        let p = Pca::fit(&s, n, 1).unwrap();
        assert_eq!(p.stride(), 4);
        assert!(p.explained() > 0.999, "{}", p.explained());
        let a: Vec<f32> = dir.iter().map(|d| 10.0 + 1.5 * d).collect();
        let b: Vec<f32> = dir.iter().map(|d| 10.0 - 0.5 * d).collect();
        let mut pa = vec![0.0; 4];
        let mut pb = vec![0.0; 4];
        p.project(&a, &mut pa);
        p.project(&b, &mut pb);
        assert!(((pa[0] - pb[0]).abs() - 2.0).abs() < 1e-3, "{pa:?} {pb:?}");
        assert_eq!(&pa[1..], &[0.0; 3]);
        // Centred: the mean of the samples projects near 0.
        let mut pm = vec![0.0; 4];
        p.project(&[10.0; 5], &mut pm);
        assert!(pm[0].abs() < 0.1, "{pm:?}");
    }

    #[test]
    fn needs_two_samples() {
        assert!(Pca::fit(&[1.0, 2.0], 2, 1).is_none());
        assert!(Pca::fit(&[1.0, 2.0, 3.0, 4.0], 2, 5).is_some());
    }
}
