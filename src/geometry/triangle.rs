//! The exact point–triangle kernel of the distance code: a triangle prepared in `f64`
//! in its own orthonormal frame ([`PreparedTriangle`], see the precision notes of
//! [`super::distance`]), the segment distance of degenerate ones, and the NaN-free
//! `min`/`max` the sweep uses. Imports `vec3`.

use crate::vec3::{cross, dot, scale, sub, widen};

/// `min` for values known not to be NaN (a single `minsd`, unlike `f64::min`).
#[inline(always)]
pub(super) fn fmin(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// `max` for values known not to be NaN.
#[inline(always)]
pub(super) fn fmax(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// A triangle with everything the distance test needs precomputed in `f64`.
///
/// A non-degenerate triangle is measured in its own orthonormal frame: `a` at the
/// origin, `u` along AB, `n` the unit normal and `v = n × u`, in which the corners
/// are `(0, 0)`, `(b1, 0)` and `(c1, c2)` with `c2 > 0`. The squared distance is the
/// squared height above the plane plus the squared in-plane distance to the 2D
/// triangle (zero inside it; otherwise the nearest of its three edges).
#[derive(Debug, Clone)]
pub(super) struct PreparedTriangle {
    pub(super) a: [f64; 3],
    /// Unit normal (zero when degenerate), and `1 / n.x` (0 when `|n.x| ≤ 1e-12`).
    pub(super) n: [f64; 3],
    pub(super) inv_nx: f64,
    /// In-plane axes.
    pub(super) u: [f64; 3],
    pub(super) v: [f64; 3],
    /// 2D corners `B = (b1, 0)`, `C = (c1, c2)`.
    pub(super) b1: f64,
    pub(super) c1: f64,
    pub(super) c2: f64,
    /// `1 / |AB|²`, `1 / |AC|²`, `1 / |BC|²` (0 for a zero-length edge).
    pub(super) inv_ab: f64,
    pub(super) inv_ac: f64,
    pub(super) inv_bc: f64,
    /// 3D edge vectors, for degenerate triangles (measured to their three segments).
    pub(super) ab: [f64; 3],
    pub(super) ac: [f64; 3],
    pub(super) bc: [f64; 3],
    /// Bounding box.
    pub(super) lo: [f64; 3],
    pub(super) hi: [f64; 3],
    /// A bounding sphere: the centroid and (slightly more than) its largest distance
    /// to a corner.
    pub(super) centre: [f64; 3],
    pub(super) radius: f64,
    /// Zero area (up to rounding): the distance is that to the three edge segments.
    pub(super) degenerate: bool,
}

/// A triangle counts as degenerate when twice its area is at most this fraction of its
/// longest edge squared (its smallest height is then below `1e-10 ×` its longest edge,
/// which bounds the error of measuring to the edges only, while the normal of any
/// larger triangle is accurate to about `1e-6` rad in `f64`).
const DEGENERATE_RATIO: f64 = 1e-10;

impl PreparedTriangle {
    pub(super) fn new(tri: &[[f32; 3]; 3]) -> Self {
        let a = widen(tri[0]);
        let b = widen(tri[1]);
        let c = widen(tri[2]);
        let ab = sub(b, a);
        let ac = sub(c, a);
        let bc = sub(c, b);
        let (lab, lac, lbc) = (dot(ab, ab), dot(ac, ac), dot(bc, bc));
        let inv = |l: f64| if l > 0.0 { 1.0 / l } else { 0.0 };
        let cr = cross(ab, ac);
        let len = dot(cr, cr).sqrt();
        let longest = fmax(fmax(lab, lac), lbc);
        let degenerate = len <= DEGENERATE_RATIO * longest;
        let (n, u, v) = if degenerate {
            ([0.0; 3], [0.0; 3], [0.0; 3])
        } else {
            let n = scale(cr, 1.0 / len);
            let u = scale(ab, 1.0 / lab.sqrt());
            (n, u, cross(n, u))
        };
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            lo[k] = fmin(fmin(a[k], b[k]), c[k]);
            hi[k] = fmax(fmax(a[k], b[k]), c[k]);
        }
        let centre = [
            (a[0] + b[0] + c[0]) / 3.0,
            (a[1] + b[1] + c[1]) / 3.0,
            (a[2] + b[2] + c[2]) / 3.0,
        ];
        let far = [a, b, c]
            .iter()
            .map(|&q| dot(sub(q, centre), sub(q, centre)))
            .fold(0.0, fmax);
        PreparedTriangle {
            a,
            n,
            inv_nx: if n[0].abs() > 1e-12 { 1.0 / n[0] } else { 0.0 },
            u,
            v,
            b1: if degenerate { 0.0 } else { lab.sqrt() },
            c1: dot(ac, u),
            c2: dot(ac, v),
            inv_ab: inv(lab),
            inv_ac: inv(lac),
            inv_bc: inv(lbc),
            ab,
            ac,
            bc,
            lo,
            hi,
            centre,
            radius: far.sqrt() * (1.0 + 1e-9),
            degenerate,
        }
    }

    /// Squared distance from `p` to the triangle.
    #[inline(always)]
    pub(super) fn distance_sq(&self, p: [f64; 3]) -> f64 {
        let ap = sub(p, self.a);
        if self.degenerate {
            return fmin(
                fmin(
                    segment_sq(ap, self.ab, self.inv_ab),
                    segment_sq(ap, self.ac, self.inv_ac),
                ),
                segment_sq(sub(ap, self.ab), self.bc, self.inv_bc),
            );
        }
        let x = dot(ap, self.u);
        let y = dot(ap, self.v);
        let h = dot(ap, self.n);
        let (b1, c1, c2) = (self.b1, self.c1, self.c2);
        // Inside the 2D triangle iff on the left of AB, BC and CA.
        let (ex, ey) = (c1 - b1, c2);
        let left_bc = y * ex - (x - b1) * ey;
        let left_ca = x * c2 - y * c1;
        let inside = fmin(fmin(y, left_bc), left_ca) >= 0.0;
        // Outside, the nearest point is on the boundary: the nearest of the three edges
        // (all three are computed; no unpredictable branches).
        let t = clamp01(x * b1 * self.inv_ab);
        let qx = x - t * b1;
        let d_ab = qx * qx + y * y;
        let t = clamp01((x * c1 + y * c2) * self.inv_ac);
        let (qx, qy) = (x - t * c1, y - t * c2);
        let d_ac = qx * qx + qy * qy;
        let dx = x - b1;
        let t = clamp01((dx * ex + y * ey) * self.inv_bc);
        let (qx, qy) = (dx - t * ex, y - t * ey);
        let d_bc = qx * qx + qy * qy;
        let planar = if inside {
            0.0
        } else {
            fmin(fmin(d_ab, d_ac), d_bc)
        };
        h * h + planar
    }
}

#[inline(always)]
fn clamp01(t: f64) -> f64 {
    fmin(fmax(t, 0.0), 1.0)
}

/// Squared distance from a point at offset `d` from a segment's start to the segment
/// `start + t·e, t ∈ [0, 1]`, with `inv_len_sq = 1/|e|²` (0 for a point segment).
#[inline(always)]
pub(super) fn segment_sq(d: [f64; 3], e: [f64; 3], inv_len_sq: f64) -> f64 {
    let t = clamp01(dot(d, e) * inv_len_sq);
    let q = [d[0] - t * e[0], d[1] - t * e[1], d[2] - t * e[2]];
    dot(q, q)
}
