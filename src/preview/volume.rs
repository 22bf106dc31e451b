//! Ray marching of distance grids: complete DFs (`.df`) as their isosurface at
//! [`ISO_LEVEL`], partial scans (`.sdf`) as their observed surface plus a translucent
//! haze over the unknown space.
//!
//! A grid of dims `[X, Y, Z]` covers the object cube the way
//! [`crate::conventions::ObjectFrame::from_grid_box`] lays a box into it: its largest
//! side spans the cube's 32 units, the box is centred, voxels are cubes. For the usual
//! 32³, 64³ and 128³ grids that is exactly the object frame of
//! [`crate::conventions`].

use rayon::prelude::*;

use super::PreviewError;
use super::camera::{Camera, View};
use super::image::Image;
use super::shade::{Lights, OBSERVED_COLOUR, SURFACE_COLOUR, UNKNOWN_COLOUR, linear, resolve};
use crate::conventions::{FRAME_SIZE, ISO_LEVEL, TRUNCATION, is_known};
use crate::grid::Grid;
use crate::vec3::{add, dot, normalize_or_zero, scale, sub};

/// Largest sphere-tracing step, in voxels of the grid.
const MAX_STEP: f32 = 1.5;
/// Smallest step, in voxels (keeps grazing rays moving).
const MIN_STEP: f32 = 0.05;
/// Largest step through a partial scan, in voxels, so the haze is integrated finely.
const MAX_HAZE_STEP: f32 = 0.5;
/// Fraction of the distance value taken as a step (the trilinear field is not exactly
/// 1-Lipschitz).
const STEP_FACTOR: f32 = 0.8;
/// Bisection steps refining a crossing.
const REFINE: usize = 10;
/// Haze density through fully unknown space, per object-frame unit (32³ voxel).
const HAZE_DENSITY: f32 = 0.035;
/// Opacity of the sheet drawn where a ray enters unknown space.
const BOUNDARY_ALPHA: f32 = 0.2;
/// Haze never hides more than this fraction of what lies behind it, so observed
/// surfaces behind deep unknown space still show.
const MAX_HAZE_OPACITY: f32 = 0.65;

/// A grid laid into the object cube, sampled trilinearly.
struct Volume {
    grid: Grid<f32>,
    /// Object-frame units per voxel.
    voxel: f32,
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Volume {
    fn new(grid: Grid<f32>) -> Self {
        let dims = grid.dims();
        let voxel = FRAME_SIZE / dims.iter().copied().max().unwrap_or(1) as f32;
        let size = dims.map(|d| d as f32 * voxel);
        let lo = size.map(|s| 0.5 * (FRAME_SIZE - s));
        let hi = add(lo, size);
        Volume {
            grid,
            voxel,
            lo,
            hi,
        }
    }

    #[inline]
    fn sample(&self, p: [f32; 3]) -> f32 {
        let inv = 1.0 / self.voxel;
        self.grid.sample_trilinear(scale(sub(p, self.lo), inv))
    }

    /// Central-difference gradient (unnormalised) over one voxel, which smooths the
    /// creases of the trilinear field at cell faces.
    #[inline]
    fn gradient(&self, p: [f32; 3]) -> [f32; 3] {
        let h = 1.0 * self.voxel;
        let mut g = [0f32; 3];
        for (a, ga) in g.iter_mut().enumerate() {
            let (mut p0, mut p1) = (p, p);
            p0[a] -= h;
            p1[a] += h;
            *ga = self.sample(p1) - self.sample(p0);
        }
        g
    }

    /// The ray's parameter interval inside the grid's box, if it meets it.
    fn clip(&self, o: [f32; 3], d: [f32; 3]) -> Option<(f32, f32)> {
        let (mut t0, mut t1) = (0f32, f32::INFINITY);
        for a in 0..3 {
            if d[a].abs() < 1e-12 {
                if o[a] < self.lo[a] || o[a] > self.hi[a] {
                    return None;
                }
                continue;
            }
            let (ta, tb) = ((self.lo[a] - o[a]) / d[a], (self.hi[a] - o[a]) / d[a]);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        (t0 < t1).then_some((t0, t1))
    }

    /// Bisects a crossing of `f(t) = sample − level` from positive at `ta` to
    /// non-positive at `tb`.
    fn refine(&self, o: [f32; 3], d: [f32; 3], level: f32, mut ta: f32, mut tb: f32) -> f32 {
        for _ in 0..REFINE {
            let tm = 0.5 * (ta + tb);
            if self.sample(add(o, scale(d, tm))) - level > 0.0 {
                ta = tm;
            } else {
                tb = tm;
            }
        }
        0.5 * (ta + tb)
    }

    /// Unit normal at `p` from the gradient, turned towards the viewer (against `d`).
    fn normal(&self, p: [f32; 3], d: [f32; 3]) -> [f32; 3] {
        let n = normalize_or_zero(self.gradient(p));
        if n == [0.0; 3] {
            scale(d, -1.0)
        } else if dot(n, d) > 0.0 {
            scale(n, -1.0)
        } else {
            n
        }
    }
}

fn check_grid(g: &Grid<f32>, what: &str) -> Result<(), PreviewError> {
    if g.dims().contains(&0) || g.is_empty() {
        return Err(PreviewError::BadGrid(format!(
            "{what} has empty dims {:?}",
            g.dims()
        )));
    }
    Ok(())
}

/// Renders every supersampled pixel's linear colour with `shade_ray(origin, dir)`, in
/// parallel over rows, and resolves to an image.
fn march(
    view: &View,
    cam: &Camera,
    shade_ray: impl Fn([f32; 3], [f32; 3]) -> [f32; 3] + Sync,
) -> Image {
    let mut buf = vec![[0f32; 3]; cam.w * cam.h];
    buf.par_chunks_mut(cam.w).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let (o, d) = cam.ray(x as f32 + 0.5, y as f32 + 0.5);
            *px = shade_ray(o, d);
        }
    });
    Image {
        width: view.width,
        height: view.height,
        rgb: resolve(
            &buf,
            view.width as usize,
            view.height as usize,
            view.supersample as usize,
        ),
    }
}

/// Renders a complete (unsigned) distance field, in voxel units of its own grid, as
/// its isosurface at [`ISO_LEVEL`] = 1 voxel, found by sphere tracing the trilinearly
/// interpolated field (steps of 0.8 × the distance to the level, 0.05–1.5 voxels)
/// and refined by bisection; normals come from the field's gradient. Non-finite
/// values count as far away (the truncation). Uses the same camera, lights and
/// colour as [`super::render_mesh`], so a mesh and its DF look alike.
pub fn render_df(df: &Grid<f32>, view: &View) -> Result<Image, PreviewError> {
    check_grid(df, "distance field")?;
    let cam = Camera::new(view)?;
    let vol = Volume::new(df.map(|&v| {
        if v.is_finite() {
            v.min(TRUNCATION)
        } else {
            TRUNCATION
        }
    }));
    let lights = Lights::new(&cam);
    let (bg, base) = (linear(view.background), linear(SURFACE_COLOUR));
    Ok(march(view, &cam, |o, d| {
        match trace_level(&vol, o, d, ISO_LEVEL) {
            Some(t) => lights.shade(vol.normal(add(o, scale(d, t)), d), base),
            None => bg,
        }
    }))
}

/// The first parameter at which the ray crosses below `level`, if any.
fn trace_level(vol: &Volume, o: [f32; 3], d: [f32; 3], level: f32) -> Option<f32> {
    let (t0, t1) = vol.clip(o, d)?;
    let mut t = t0;
    let mut f = vol.sample(add(o, scale(d, t))) - level;
    if f <= 0.0 {
        return Some(t);
    }
    while t < t1 {
        let step = (STEP_FACTOR * f).clamp(MIN_STEP, MAX_STEP) * vol.voxel;
        let tn = (t + step).min(t1);
        let fn_ = vol.sample(add(o, scale(d, tn))) - level;
        if fn_ <= 0.0 {
            return Some(vol.refine(o, d, level, t, tn));
        }
        (t, f) = (tn, fn_);
    }
    None
}

/// Renders a partial scan (a TSDF in voxel units of its grid: positive = observed free
/// space, ≈ 0 = observed surface, negative or −∞ = unknown; known iff `sdf > −1`).
///
/// * The **observed surface** is drawn solid in orange: the isosurface at
///   [`ISO_LEVEL`] of `|sdf|` over the known voxels, with unknown voxels counted as
///   far ([`TRUNCATION`]). It lies one voxel in front of the zero crossing, like the
///   DF isosurface of [`render_df`], and closes just behind the observed band.
/// * The **unknown space** is a light-blue haze accumulated along each ray in
///   proportion to the interpolated unknown fraction, plus a faint shaded sheet
///   wherever a ray enters it, so its boundary (what the scan could not see) is
///   readable through itself.
pub fn render_sdf(sdf: &Grid<f32>, view: &View) -> Result<Image, PreviewError> {
    check_grid(sdf, "partial scan")?;
    let cam = Camera::new(view)?;
    let surf = Volume::new(sdf.map(|&v| {
        if is_known(v) {
            v.abs().min(TRUNCATION)
        } else {
            TRUNCATION
        }
    }));
    let known = Volume::new(sdf.map(|&v| if is_known(v) { 1.0 } else { 0.0 }));
    let lights = Lights::new(&cam);
    let bg = linear(view.background);
    let observed = linear(OBSERVED_COLOUR);
    let haze = linear(UNKNOWN_COLOUR);
    let voxel = surf.voxel;
    Ok(march(view, &cam, |o, d| {
        let Some((t0, t1)) = surf.clip(o, d) else {
            return bg;
        };
        let mut acc = [0f32; 3];
        let mut trans = 1.0f32;
        let mut t = t0;
        let mut f = surf.sample(add(o, scale(d, t))) - ISO_LEVEL;
        let mut was_unknown = false;
        loop {
            let p = add(o, scale(d, t));
            if f <= 0.0 {
                let n = surf.normal(p, d);
                acc = add(acc, scale(lights.shade(n, observed), trans));
                return acc;
            }
            let u = 1.0 - known.sample(p);
            let unknown = u >= 0.5;
            if unknown && !was_unknown && trans > 1.0 - MAX_HAZE_OPACITY {
                // Entering unknown space (possibly at the box's face): a faint sheet.
                let n = known.normal(p, d);
                let c = lights.shade(n, haze);
                acc = add(acc, scale(c, trans * BOUNDARY_ALPHA));
                trans *= 1.0 - BOUNDARY_ALPHA;
            }
            was_unknown = unknown;
            if t >= t1 {
                break;
            }
            let step = (STEP_FACTOR * f).clamp(MIN_STEP, MAX_HAZE_STEP) * voxel;
            let tn = (t + step).min(t1);
            let room = trans - (1.0 - MAX_HAZE_OPACITY);
            if room > 0.0 {
                let alpha = 1.0 - (-HAZE_DENSITY * u * (tn - t)).exp();
                let absorbed = (trans * alpha).min(room);
                acc = add(acc, scale(haze, absorbed));
                trans -= absorbed;
            }
            let fn_ = surf.sample(add(o, scale(d, tn))) - ISO_LEVEL;
            if fn_ <= 0.0 {
                t = surf.refine(o, d, ISO_LEVEL, t, tn);
                f = 0.0;
                continue;
            }
            (t, f) = (tn, fn_);
        }
        add(acc, scale(bg, trans))
    }))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::conventions::{UNKNOWN, voxel_center};
    use crate::preview::camera::{DEFAULT_DISTANCE, Projection};

    /// Unsigned DF of a sphere (object-frame centre and radius) at `dim`³, in voxels of
    /// that grid, truncated.
    pub(crate) fn sphere_df(dim: usize, c: [f32; 3], r: f32) -> Grid<f32> {
        let mut g = Grid::cube(dim, 0.0f32);
        let unit = dim as f32 / FRAME_SIZE;
        for z in 0..dim {
            for y in 0..dim {
                for x in 0..dim {
                    let p = voxel_center(dim, x, y, z);
                    let dist = (sub(p, c).iter().map(|v| v * v).sum::<f32>().sqrt() - r).abs();
                    *g.get_mut(x, y, z) = (dist * unit).min(TRUNCATION);
                }
            }
        }
        g
    }

    /// A sphere scanned orthographically from +z: voxels in front of the visible cap
    /// (and around the sphere) are known with their signed distance, the band just
    /// behind the cap is known-negative, everything in its shadow is unknown.
    pub(crate) fn half_observed_sphere_sdf(dim: usize, c: [f32; 3], r: f32) -> Grid<f32> {
        let mut g = Grid::cube(dim, 0.0f32);
        let unit = dim as f32 / FRAME_SIZE;
        for z in 0..dim {
            for y in 0..dim {
                for x in 0..dim {
                    let p = voxel_center(dim, x, y, z);
                    let q = sub(p, c);
                    let rho2 = q[0] * q[0] + q[1] * q[1];
                    let signed = (q.iter().map(|v| v * v).sum::<f32>().sqrt() - r) * unit;
                    let v = if rho2 >= r * r {
                        signed.min(TRUNCATION)
                    } else {
                        let cap = (r * r - rho2).sqrt();
                        // Depth behind the visible cap, in voxels.
                        let behind = (cap - q[2]) * unit;
                        if behind <= 0.0 {
                            signed.min(TRUNCATION)
                        } else if behind < 1.0 {
                            -behind
                        } else {
                            UNKNOWN
                        }
                    };
                    *g.get_mut(x, y, z) = v;
                }
            }
        }
        g
    }

    fn ortho(size: u32) -> View {
        View {
            projection: Projection::Orthographic { half_height: 21.0 },
            ..View::with_size(size, size)
        }
    }

    /// Equivalent radius and centroid of the non-background pixels.
    fn disc(img: &Image, bg: [u8; 3]) -> (f32, [f32; 2]) {
        let (mut n, mut sx, mut sy) = (0f32, 0f32, 0f32);
        for y in 0..img.height {
            for x in 0..img.width {
                if img.pixel(x, y).unwrap() != bg {
                    n += 1.0;
                    sx += x as f32 + 0.5;
                    sy += y as f32 + 0.5;
                }
            }
        }
        ((n / std::f32::consts::PI).sqrt(), [sx / n, sy / n])
    }

    #[test]
    fn df_sphere_renders_a_disc_of_the_expected_size() {
        let view = ortho(256);
        let px_per_unit = 128.0 / 21.0;
        // The iso level is one voxel of the grid: 1 unit at 32³, 0.5 at 64³.
        for (dim, radius) in [(32usize, 9.0f32), (64, 8.5)] {
            let img = render_df(&sphere_df(dim, [16.0; 3], 8.0), &view).unwrap();
            let (r, c) = disc(&img, view.background);
            let expected = radius * px_per_unit;
            assert!(
                (r - expected).abs() < 0.03 * expected,
                "{dim}: {r} vs {expected}"
            );
            assert!(
                (c[0] - 128.0).abs() < 1.0 && (c[1] - 128.0).abs() < 1.0,
                "{c:?}"
            );
            assert_eq!(img.pixel(0, 0).unwrap(), view.background);
        }
    }

    #[test]
    fn df_and_mesh_of_a_sphere_cover_the_same_pixels() {
        use crate::preview::raster::{render_mesh, tests::sphere_mesh};
        let view = View::with_size(128, 128);
        let a = render_df(&sphere_df(64, [14.0, 17.0, 15.0], 7.5), &view).unwrap();
        let b = render_mesh(&sphere_mesh([14.0, 17.0, 15.0], 8.0, 48, 96), &view).unwrap();
        let bg = view.background;
        let (mut inter, mut union) = (0, 0);
        let mut diff = 0f64;
        for (pa, pb) in a.rgb.chunks(3).zip(b.rgb.chunks(3)) {
            let (fa, fb) = (pa != bg, pb != bg);
            inter += (fa && fb) as u32;
            union += (fa || fb) as u32;
            if fa && fb {
                diff += pa
                    .iter()
                    .zip(pb)
                    .map(|(x, y)| (*x as f64 - *y as f64).abs())
                    .sum::<f64>();
            }
        }
        let iou = inter as f32 / union as f32;
        assert!(iou > 0.95, "IoU {iou}");
        // Same lights and colour: interior shading agrees closely.
        let mean = diff / (3.0 * inter as f64);
        assert!(mean < 6.0, "mean channel difference {mean}");
    }

    fn is_orange(p: [u8; 3]) -> bool {
        p[0] as i32 > p[2] as i32 + 40
    }

    fn is_haze(p: [u8; 3], bg: [u8; 3]) -> bool {
        p != bg && (p[2] as i32) > p[0] as i32 + 10
    }

    #[test]
    fn sdf_shows_observed_surface_and_unknown_haze() {
        let view = View::with_size(128, 128);
        let bg = view.background;
        let count = |img: &Image| {
            let px: Vec<[u8; 3]> = img.rgb.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
            (
                px.iter().filter(|p| is_orange(**p)).count(),
                px.iter().filter(|p| is_haze(**p, bg)).count(),
            )
        };
        let half = render_sdf(&half_observed_sphere_sdf(32, [16.0; 3], 8.0), &view).unwrap();
        let (orange, haze) = count(&half);
        // The iso-1 shell has radius 9: a disc of ~2070 pixels at this size, mostly
        // observed (the cap faces the camera's side of the sphere).
        let cam = Camera::new(&view).unwrap();
        let disc_area = std::f32::consts::PI * (9.0 * cam.focal / 2.0 / DEFAULT_DISTANCE).powi(2);
        assert!(
            orange as f32 > 0.8 * disc_area,
            "orange {orange} of {disc_area}"
        );
        assert!(haze as f32 > 0.3 * disc_area, "haze {haze}");
        // The camera looks at the front (+z) cap: the centre is observed surface.
        assert!(
            is_orange(half.pixel(64, 64).unwrap()),
            "{:?}",
            half.pixel(64, 64)
        );

        // Everything observed (a complete signed field): surface, no haze.
        let full = sphere_df(32, [16.0; 3], 8.0);
        let (o2, h2) = count(&render_sdf(&full, &view).unwrap());
        assert!(o2 > orange && h2 == 0, "{o2} {h2}");

        // Nothing observed: haze only, no surface; the whole box is hazy.
        let none = Grid::cube(32, UNKNOWN);
        let img = render_sdf(&none, &view).unwrap();
        let (o3, h3) = count(&img);
        assert_eq!(o3, 0);
        assert!(h3 > 5000, "{h3}");
        assert!(is_haze(img.pixel(64, 64).unwrap(), bg));
        assert_eq!(img.pixel(0, 0).unwrap(), bg);
    }

    #[test]
    fn non_cubic_and_bad_grids() {
        // A flat 32×8×32 slab grid sits centred in the cube: a sphere DF inside it still
        // renders, centred.
        let mut g = Grid::new([32, 8, 32], TRUNCATION);
        for z in 0..32 {
            for y in 0..8 {
                for x in 0..32 {
                    let p = [
                        x as f32 + 0.5 - 16.0,
                        y as f32 + 0.5 - 4.0,
                        z as f32 + 0.5 - 16.0,
                    ];
                    let d = (p.iter().map(|v| v * v).sum::<f32>().sqrt() - 2.0).abs();
                    *g.get_mut(x, y, z) = d.min(TRUNCATION);
                }
            }
        }
        let view = ortho(128);
        let img = render_df(&g, &view).unwrap();
        let (r, c) = disc(&img, view.background);
        let expected = 3.0 * 64.0 / 21.0;
        assert!((r - expected).abs() < 0.06 * expected, "{r} vs {expected}");
        assert!(
            (c[0] - 64.0).abs() < 1.0 && (c[1] - 64.0).abs() < 1.0,
            "{c:?}"
        );
        let empty = Grid::new([0, 4, 4], 0.0f32);
        assert!(render_df(&empty, &view).is_err());
        assert!(render_sdf(&empty, &view).is_err());
        // Non-finite values do not poison the image.
        let mut weird = sphere_df(32, [16.0; 3], 8.0);
        *weird.get_mut(0, 0, 0) = f32::INFINITY;
        *weird.get_mut(1, 0, 0) = f32::NEG_INFINITY;
        assert!(render_df(&weird, &view).is_ok());
    }
}
