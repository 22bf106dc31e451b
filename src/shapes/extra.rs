//! Extra building blocks shared by the lamp, airplane, car and boat generators, on top
//! of [`super::primitives`]: thin shells of revolution (lamp shades, bowls), smooth
//! curves for swept tubes, and airfoil-section lifting surfaces (wings, tails, keels).
//!
//! Like the primitives, every function returns closed, outward-oriented meshes and never
//! panics on degenerate parameters.

use super::primitives::{self as prim, V3, vec3::*};
use crate::mesh::Mesh;

/// A thin shell of revolution around the line through `base` along `axis`: the open
/// surface traced by `outer` (`(radius, height)` points from one rim to the other) and
/// a copy offset by `thickness` to the left of the direction of travel in the
/// (radius, height) plane, joined at both rims. For a profile running from bottom to
/// top, that is the side towards the axis: lamp shades, bowls, domes. Radii are kept
/// above the thickness, so the shell never touches the axis.
pub fn shell_of_revolution(
    base: V3,
    axis: V3,
    outer: &[[f32; 2]],
    thickness: f32,
    segments: usize,
) -> Mesh {
    if outer.len() < 2 {
        return Mesh::new();
    }
    let t = thickness.abs().max(1e-4);
    let n = outer.len();
    let outer: Vec<[f32; 2]> = outer.iter().map(|p| [p[0].max(1.5 * t), p[1]]).collect();
    let mut inner = Vec::with_capacity(n);
    for i in 0..n {
        let a = outer[i.saturating_sub(1)];
        let b = outer[(i + 1).min(n - 1)];
        let (dr, dh) = (b[0] - a[0], b[1] - a[1]);
        let l = (dr * dr + dh * dh).sqrt().max(1e-9);
        let (nr, nh) = (-dh / l, dr / l);
        let p = outer[i];
        inner.push([(p[0] + nr * t).max(0.5 * t), p[1] + nh * t]);
    }
    let mut lp = outer;
    lp.extend(inner.into_iter().rev());
    prim::lathe_loop(base, axis, &lp, segments)
}

/// Samples a quadratic Bézier curve `a → (control c) → b` at `steps + 1` points.
pub fn bezier2(a: V3, c: V3, b: V3, steps: usize) -> Vec<V3> {
    let steps = steps.max(1);
    (0..=steps)
        .map(|k| {
            let t = k as f32 / steps as f32;
            let u = 1.0 - t;
            add(add(scale(a, u * u), scale(c, 2.0 * u * t)), scale(b, t * t))
        })
        .collect()
}

/// Samples a cubic Bézier curve `a → c1 → c2 → b` at `steps + 1` points.
pub fn bezier3(a: V3, c1: V3, c2: V3, b: V3, steps: usize) -> Vec<V3> {
    let steps = steps.max(1);
    (0..=steps)
        .map(|k| {
            let t = k as f32 / steps as f32;
            let u = 1.0 - t;
            let p = scale(a, u * u * u);
            let p = add(p, scale(c1, 3.0 * u * u * t));
            let p = add(p, scale(c2, 3.0 * u * t * t));
            add(p, scale(b, t * t * t))
        })
        .collect()
}

/// Symmetric 4-digit NACA thickness distribution (half thickness per unit chord) at
/// chord fraction `x` for thickness ratio `t`.
fn naca_half_thickness(x: f32, t: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    5.0 * t
        * (0.2969 * x.sqrt() - 0.1260 * x - 0.3516 * x * x + 0.2843 * x * x * x
            - 0.1036 * x * x * x * x)
}

/// Parameters of one tapered, swept lifting surface (wing half, stabiliser, fin, keel).
#[derive(Debug, Clone, Copy)]
pub struct Surface {
    /// Leading edge at the root.
    pub root: V3,
    /// Unit direction along the span (root → tip), before sweep.
    pub span_dir: V3,
    /// Unit direction from leading to trailing edge (usually −z).
    pub chord_dir: V3,
    /// Span length.
    pub span: f32,
    /// Chord at the root.
    pub root_chord: f32,
    /// Chord at the tip.
    pub tip_chord: f32,
    /// Offset of the tip's leading edge along `chord_dir` (sweep).
    pub sweep: f32,
    /// Maximum thickness / chord.
    pub thickness: f32,
}

/// A lifting surface lofted through symmetric airfoil sections from root to tip, with
/// `points` points per section (≥ 8) and `stations` sections along the span (≥ 2).
pub fn lifting_surface(s: &Surface, points: usize, stations: usize) -> Mesh {
    let span_dir = normalize(s.span_dir);
    let chord_dir = normalize(s.chord_dir);
    let thick_dir = normalize_or(cross(span_dir, chord_dir), any_perpendicular(span_dir));
    let half = (points.max(8) / 2).max(4);
    let stations = stations.max(2);
    let mut sections = Vec::with_capacity(stations);
    for k in 0..stations {
        let f = k as f32 / (stations - 1) as f32;
        let chord = (s.root_chord + (s.tip_chord - s.root_chord) * f).max(1e-3);
        let le = add(
            add_scaled(s.root, span_dir, s.span * f),
            scale(chord_dir, s.sweep * f),
        );
        let mut sec = Vec::with_capacity(2 * half);
        // Upper surface trailing → leading edge, then lower leading → trailing edge,
        // with cosine spacing (dense at the leading edge).
        for i in 0..half {
            let x = 0.5 * (1.0 + (std::f32::consts::PI * i as f32 / half as f32).cos());
            let y = naca_half_thickness(x, s.thickness).max(0.002 * s.thickness);
            sec.push(add(
                add_scaled(le, chord_dir, x * chord),
                scale(thick_dir, y * chord),
            ));
        }
        for i in 0..half {
            let x = 0.5 * (1.0 - (std::f32::consts::PI * i as f32 / half as f32).cos());
            let y = naca_half_thickness(x, s.thickness).max(0.002 * s.thickness);
            sec.push(add(
                add_scaled(le, chord_dir, x * chord),
                scale(thick_dir, -y * chord),
            ));
        }
        sections.push(sec);
    }
    prim::loft(&sections)
}

/// The leading-edge point and chord of a [`Surface`] at span fraction `f`.
pub fn surface_station(s: &Surface, f: f32) -> (V3, f32) {
    let le = add(
        add_scaled(s.root, normalize(s.span_dir), s.span * f),
        scale(normalize(s.chord_dir), s.sweep * f),
    );
    (le, s.root_chord + (s.tip_chord - s.root_chord) * f)
}

/// A flat plate: the 2D polygon `poly` placed on the plane through `origin` spanned by
/// `u` and `v` (polygon coordinates along them), with full `thickness` along `u × v`.
/// Sails, fins, panels in arbitrary orientation.
pub fn plate(origin: V3, u: V3, v: V3, poly: &[[f32; 2]], thickness: f32) -> Mesh {
    let u = normalize(u);
    let v = normalize(v);
    let w = normalize_or(cross(u, v), any_perpendicular(u));
    let h = 0.5 * thickness.abs().max(1e-4);
    let m = prim::extrude(poly, prim::Plane::XY, -h, h);
    let mut m = m;
    m.transform(|p| {
        add(
            origin,
            add(add(scale(u, p[0]), scale(v, p[1])), scale(w, p[2])),
        )
    });
    // The map (x, y, z) → x·u + y·v + z·w is a rotation when (u, v, w) is right-handed,
    // which `w = u × v` guarantees only for orthogonal u, v; re-orient to be safe.
    prim::orient_outward(&mut m);
    m
}

/// A Catmull-Rom spline through the 2D control points `ctrl` (passing through each),
/// sampled with `per_segment` points per span plus the last point. Smooth lathe
/// profiles (vases, columns) from a few control radii.
pub fn catmull_rom_2d(ctrl: &[[f32; 2]], per_segment: usize) -> Vec<[f32; 2]> {
    let m = ctrl.len();
    if m < 3 {
        return ctrl.to_vec();
    }
    let per = per_segment.max(1);
    let mut out = Vec::with_capacity((m - 1) * per + 1);
    for i in 0..m - 1 {
        let p0 = ctrl[i.saturating_sub(1)];
        let p1 = ctrl[i];
        let p2 = ctrl[i + 1];
        let p3 = ctrl[(i + 2).min(m - 1)];
        for k in 0..per {
            let t = k as f32 / per as f32;
            let (t2, t3) = (t * t, t * t * t);
            let mut q = [0.0; 2];
            for a in 0..2 {
                q[a] = 0.5
                    * (2.0 * p1[a]
                        + (-p0[a] + p2[a]) * t
                        + (2.0 * p0[a] - 5.0 * p1[a] + 4.0 * p2[a] - p3[a]) * t2
                        + (-p0[a] + 3.0 * p1[a] - 3.0 * p2[a] + p3[a]) * t3);
            }
            out.push(q);
        }
    }
    out.push(ctrl[m - 1]);
    out
}

/// An index in `0..weights.len()` drawn with probability proportional to its weight
/// (negative weights count as 0; 0, without a draw, for an empty or all-zero list).
/// The one weighted choice of the generator: every class and sub-type pick uses it.
pub fn pick_weighted(rng: &mut crate::rng::Rng, weights: &[f32]) -> usize {
    let total: f32 = weights.iter().map(|w| w.max(0.0)).sum();
    if weights.is_empty() || total <= 0.0 {
        return 0;
    }
    let mut x = rng.f32() * total;
    for (i, w) in weights.iter().enumerate() {
        let w = w.max(0.0);
        if x < w {
            return i;
        }
        x -= w;
    }
    weights.len() - 1
}

/// `a` rotated about the y axis by `angle` radians.
#[inline]
pub fn rot_y(a: V3, angle: f32) -> V3 {
    let (s, c) = angle.sin_cos();
    [c * a[0] + s * a[2], a[1], -s * a[0] + c * a[2]]
}

/// Checks shared by the class tests of lamp, airplane, car and boat.
#[cfg(test)]
pub(crate) mod testing {
    use super::super::primitives::is_closed;
    use crate::conventions::{FRAME_SIZE, MARGIN_VOXELS, OBJECT_EXTENT};
    use crate::mesh::Mesh;
    use crate::rng::Rng;

    /// Triangle budget of one generated shape.
    pub const TRIANGLES: std::ops::RangeInclusive<usize> = 400..=20_000;

    /// A world-space mesh is valid, non-empty, closed and within the triangle budget;
    /// returns its bounds.
    pub fn check_world(m: &Mesh, what: &str) -> ([f32; 3], [f32; 3]) {
        m.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(!m.is_empty(), "{what}: empty mesh");
        assert!(is_closed(m), "{what}: mesh is not a union of closed parts");
        let n = m.triangle_count();
        assert!(TRIANGLES.contains(&n), "{what}: {n} triangles");
        m.bounds().unwrap()
    }

    /// `class` generated for seeds 0..50 is valid, closed, within budget and fitted into
    /// the object cube with its margin; generation is deterministic per seed.
    pub fn check_class_seeds(class: &str) {
        let mut previous: Option<Mesh> = None;
        for seed in 0..50u64 {
            let what = format!("{class} seed {seed}");
            let m = super::super::generate(class, seed).unwrap_or_else(|e| panic!("{what}: {e}"));
            let (lo, hi) = check_world(&m, &what);
            let mut largest = 0.0f32;
            for a in 0..3 {
                assert!(lo[a] >= MARGIN_VOXELS - 1e-3, "{what}: min {lo:?}");
                assert!(
                    hi[a] <= FRAME_SIZE - MARGIN_VOXELS + 1e-3,
                    "{what}: max {hi:?}"
                );
                assert!(
                    ((lo[a] + hi[a]) * 0.5 - 0.5 * FRAME_SIZE).abs() < 1e-3,
                    "{what}: not centred"
                );
                largest = largest.max(hi[a] - lo[a]);
            }
            assert!(
                (largest - OBJECT_EXTENT).abs() < 1e-3,
                "{what}: extent {largest}"
            );
            let again = super::super::generate(class, seed).unwrap();
            assert_eq!(m, again, "{what}: not deterministic");
            if let Some(p) = &previous {
                assert_ne!(p, &m, "{what}: same shape as the previous seed");
            }
            previous = Some(m);
        }
    }

    /// Every sub-type builds valid meshes over several seeds; `extra` receives each
    /// world mesh with its bounds and sub-type for class-specific checks.
    pub fn check_subtypes(
        names: &[&str],
        build: fn(usize, &mut Rng) -> Mesh,
        mut extra: impl FnMut(usize, &Mesh, [f32; 3], [f32; 3], &str),
    ) {
        for (kind, name) in names.iter().enumerate() {
            for seed in 0..12u64 {
                let what = format!("{name} seed {seed}");
                let m = build(kind, &mut Rng::derive(seed, &[0x5eed, kind as u64]));
                let (lo, hi) = check_world(&m, &what);
                extra(kind, &m, lo, hi, &what);
            }
        }
    }

    /// Sub-type frequencies under `weights` cover every sub-type.
    pub fn check_all_subtypes_drawn(weights: &[f32]) {
        let mut seen = vec![0usize; weights.len()];
        for seed in 0..2000u64 {
            seen[super::pick_weighted(&mut Rng::new(seed), weights)] += 1;
        }
        let total: f32 = weights.iter().sum();
        for (k, &c) in seen.iter().enumerate() {
            let expected = 2000.0 * weights[k] / total;
            assert!(
                (c as f32 - expected).abs() < 0.35 * expected + 10.0,
                "sub-type {k}: {c} vs {expected}"
            );
        }
    }

    /// Extent of bounds along axis `a`.
    pub fn ext(lo: [f32; 3], hi: [f32; 3], a: usize) -> f32 {
        hi[a] - lo[a]
    }
}

#[cfg(test)]
mod tests {
    use super::super::primitives::{is_closed, signed_volume};
    use super::*;

    #[test]
    fn shells_are_closed_thin_and_hollow() {
        let outer = [[0.2f32, 0.0], [0.1, 0.3]];
        let m = shell_of_revolution([0.0; 3], [0.0, 1.0, 0.0], &outer, 0.01, 24);
        assert!(is_closed(&m));
        let v = signed_volume(&m);
        // Lateral area of the frustum × thickness, within the polygonal approximation.
        let slant = (0.1f64 * 0.1 + 0.3 * 0.3).sqrt();
        let expected = std::f64::consts::PI * (0.2 + 0.1) * slant * 0.01;
        assert!(
            v > 0.8 * expected && v < 1.1 * expected,
            "{v} vs {expected}"
        );
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - 0.2).abs() < 1e-4 && (lo[1]).abs() < 0.011 && hi[1] <= 0.3 + 0.011);
        assert!(shell_of_revolution([0.0; 3], [0.0, 1.0, 0.0], &outer[..1], 0.01, 24).is_empty());
    }

    #[test]
    fn lifting_surfaces_have_the_planform_and_thickness() {
        let s = Surface {
            root: [0.0, 0.0, 0.0],
            span_dir: [1.0, 0.0, 0.0],
            chord_dir: [0.0, 0.0, -1.0],
            span: 5.0,
            root_chord: 2.0,
            tip_chord: 1.0,
            sweep: 1.0,
            thickness: 0.12,
        };
        let m = lifting_surface(&s, 16, 3);
        assert!(is_closed(&m) && signed_volume(&m) > 0.0);
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - 5.0).abs() < 1e-4 && lo[0].abs() < 1e-4);
        assert!(hi[2].abs() < 1e-4 && (lo[2] + 2.0).abs() < 1e-3, "{lo:?}");
        // Max thickness 12 % of the 2 m root chord.
        assert!(((hi[1] - lo[1]) - 0.24).abs() < 0.02, "{}", hi[1] - lo[1]);
        let (le, c) = surface_station(&s, 1.0);
        assert!((le[0] - 5.0).abs() < 1e-5 && (le[2] + 1.0).abs() < 1e-5 && (c - 1.0).abs() < 1e-6);
    }

    #[test]
    fn curves_interpolate_their_ends_and_controls() {
        let q = bezier2([0.0; 3], [1.0, 2.0, 0.0], [2.0, 0.0, 0.0], 8);
        assert_eq!(q.len(), 9);
        assert_eq!(q[0], [0.0; 3]);
        assert!((q[8][0] - 2.0).abs() < 1e-6 && (q[4][1] - 1.0).abs() < 1e-6);
        let c = bezier3(
            [0.0; 3],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            4,
        );
        assert!((c[2][0] - 0.5).abs() < 1e-6 && (c[2][1] - 0.75).abs() < 1e-6);
        let ctrl = [[1.0f32, 0.0], [2.0, 1.0], [1.5, 2.0], [0.5, 3.0]];
        let s = catmull_rom_2d(&ctrl, 4);
        assert_eq!(s.len(), 13);
        for (i, p) in ctrl.iter().enumerate() {
            assert!((s[4 * i][0] - p[0]).abs() < 1e-6 && (s[4 * i][1] - p[1]).abs() < 1e-6);
        }
    }

    #[test]
    fn weighted_picks_follow_the_weights() {
        let mut rng = crate::rng::Rng::new(3);
        let mut n = [0usize; 3];
        for _ in 0..6000 {
            n[pick_weighted(&mut rng, &[1.0, 0.0, 2.0])] += 1;
        }
        assert_eq!(n[1], 0);
        assert!((n[2] as f32 / n[0] as f32 - 2.0).abs() < 0.2, "{n:?}");
        assert_eq!(pick_weighted(&mut rng, &[]), 0);
        assert_eq!(pick_weighted(&mut rng, &[0.0, 0.0]), 0);
        assert_eq!(pick_weighted(&mut rng, &[0.0, -1.0]), 0);
    }

    #[test]
    fn plates_are_thin_prisms_in_their_plane() {
        let m = plate(
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [0.0, 1.0, 0.0],
            &[[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]],
            0.02,
        );
        assert!(is_closed(&m) && signed_volume(&m) > 0.0);
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - lo[0] - 0.02).abs() < 1e-5);
        assert!((lo[2] + 2.0).abs() < 1e-5 && (hi[1] - 3.0).abs() < 1e-5);
        let r = rot_y([1.0, 0.0, 0.0], std::f32::consts::FRAC_PI_2);
        assert!(r[0].abs() < 1e-6 && (r[2] + 1.0).abs() < 1e-6);
    }
}
