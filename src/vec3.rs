//! The crate's one set of 3-vector helpers on `[T; 3]` (`f32` for meshes, cameras and
//! the renderer, `f64` where the exact distance code needs the precision). Generic
//! functions are monomorphised and inlined, so they cost what hand-written ones do.
//! Imports: nothing of the crate.

use std::ops::{Add, Mul, Sub};

/// A 3-vector of `f32`, the crate's usual one.
pub type V3 = [f32; 3];

/// The scalar types the helpers work on (`f32`, `f64`).
pub trait Scalar: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {}
impl<T: Copy + Add<Output = T> + Sub<Output = T> + Mul<Output = T>> Scalar for T {}

#[inline(always)]
pub fn add<T: Scalar>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
pub fn sub<T: Scalar>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub fn scale<T: Scalar>(a: [T; 3], s: T) -> [T; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline(always)]
pub fn dot<T: Scalar>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub fn cross<T: Scalar>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `[f32; 3]` widened to `f64`.
#[inline(always)]
pub fn widen(p: V3) -> [f64; 3] {
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

/// Euclidean length.
#[inline]
pub fn norm(a: V3) -> f32 {
    dot(a, a).sqrt()
}

/// `a / |a|`, or `None` for a zero or non-finite vector.
#[inline]
pub fn normalize(a: V3) -> Option<V3> {
    let l = norm(a);
    if l.is_finite() && l > 0.0 {
        Some(scale(a, 1.0 / l))
    } else {
        None
    }
}

/// `a / |a|`; a zero or non-finite vector becomes the zero vector.
#[inline]
pub fn normalize_or_zero(a: V3) -> V3 {
    normalize(a).unwrap_or([0.0; 3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_and_lengths() {
        assert_eq!(cross([1.0f32, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        assert_eq!(dot([1.0f64, 2.0, 3.0], [4.0, 5.0, 6.0]), 32.0);
        assert_eq!(
            sub(add([1.0f32, 2.0, 3.0], [1.0, 1.0, 1.0]), [2.0, 3.0, 4.0]),
            [0.0; 3]
        );
        assert_eq!(norm([3.0, 4.0, 0.0]), 5.0);
        assert_eq!(normalize([0.0, 0.0, 0.0]), None);
        assert_eq!(normalize_or_zero([f32::NAN, 0.0, 0.0]), [0.0; 3]);
        assert_eq!(normalize([0.0, 2.0, 0.0]), Some([0.0, 1.0, 0.0]));
        assert_eq!(widen([0.5, 1.0, 2.0]), [0.5f64, 1.0, 2.0]);
    }
}
