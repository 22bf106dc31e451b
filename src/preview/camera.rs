//! The view (camera, image size, shading options) shared by the mesh rasteriser and
//! the grid ray marchers, so that a mesh and its distance field look alike.

use super::PreviewError;
use super::image::MAX_IMAGE_SIDE;
use crate::vec3::{add, cross, dot, normalize_or_zero, scale, sub};

/// Half the height of the orthographic view window at the default distance, in
/// object-frame units: frames a full 26-voxel object box seen at the default angles.
pub const DEFAULT_ORTHO_HALF_HEIGHT: f32 = 21.0;
/// Vertical field of view of the default perspective camera, in degrees.
pub const DEFAULT_FOV_Y_DEG: f32 = 28.0;
/// Distance of the default camera from its target, in object-frame units.
pub const DEFAULT_DISTANCE: f32 = 90.0;
/// Largest supersampling factor accepted.
pub const MAX_SUPERSAMPLE: u32 = 4;

/// How the view projects onto the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Parallel projection; the image height covers `2 · half_height` object units.
    Orthographic { half_height: f32 },
    /// Pinhole projection with a vertical field of view in degrees (exclusive 0..180).
    Perspective { fov_y_deg: f32 },
}

/// How mesh surfaces are shaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shading {
    /// One normal per triangle.
    Flat,
    /// Interpolated vertex normals; corners whose vertex normal is more than ~50° off the
    /// face normal (hard edges of boxes and other primitives) use the face normal.
    Smooth,
}

/// A camera on a sphere around `target`, looking at it, with y up, plus the image size,
/// shading and anti-aliasing options.
///
/// The camera sits at `target + distance · (cos e · sin a, sin e, cos e · cos a)` for
/// azimuth `a` and elevation `e`: azimuth 0 looks at the object's +z side ("front"),
/// positive azimuths move the camera towards +x, positive elevations above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// Point looked at, in the object frame.
    pub target: [f32; 3],
    /// Rotation of the camera about the vertical axis through `target`, in degrees.
    pub azimuth_deg: f32,
    /// Angle of the camera above the horizontal plane through `target`, in degrees
    /// (strictly between −90 and 90).
    pub elevation_deg: f32,
    /// Distance from the camera to `target`, in object-frame units.
    pub distance: f32,
    pub projection: Projection,
    pub shading: Shading,
    /// Samples per pixel along each axis (1 = no anti-aliasing), at most
    /// [`MAX_SUPERSAMPLE`].
    pub supersample: u32,
    /// Background colour (sRGB).
    pub background: [u8; 3],
}

impl Default for View {
    /// A 256×256 perspective view from above-front-right, looking at the centre of the
    /// object cube `(16, 16, 16)`, smooth shading, 2×2 supersampling.
    fn default() -> Self {
        View {
            width: 256,
            height: 256,
            target: [16.0, 16.0, 16.0],
            azimuth_deg: 35.0,
            elevation_deg: 25.0,
            distance: DEFAULT_DISTANCE,
            projection: Projection::Perspective {
                fov_y_deg: DEFAULT_FOV_Y_DEG,
            },
            shading: Shading::Smooth,
            supersample: 2,
            background: [238, 240, 244],
        }
    }
}

impl View {
    /// The default view at another size.
    pub fn with_size(width: u32, height: u32) -> Self {
        View {
            width,
            height,
            ..View::default()
        }
    }

    /// The default view, orthographic (same framing as the perspective default).
    pub fn orthographic() -> Self {
        View {
            projection: Projection::Orthographic {
                half_height: DEFAULT_ORTHO_HALF_HEIGHT,
            },
            ..View::default()
        }
    }

    /// Checks sizes, angles and distances, with a message that names the bad field.
    pub fn validate(&self) -> Result<(), PreviewError> {
        let bad = |m: String| Err(PreviewError::BadView(m));
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > MAX_IMAGE_SIDE {
                return bad(format!("{name} {v} is not between 1 and {MAX_IMAGE_SIDE}"));
            }
        }
        if self.supersample == 0 || self.supersample > MAX_SUPERSAMPLE {
            return bad(format!(
                "supersample {} is not between 1 and {MAX_SUPERSAMPLE}",
                self.supersample
            ));
        }
        if self.target.iter().any(|v| !v.is_finite()) {
            return bad(format!("target {:?} is not finite", self.target));
        }
        if !self.azimuth_deg.is_finite() {
            return bad(format!("azimuth {} is not finite", self.azimuth_deg));
        }
        if !(self.elevation_deg > -89.9 && self.elevation_deg < 89.9) {
            return bad(format!(
                "elevation {} is not strictly between -90 and 90 degrees",
                self.elevation_deg
            ));
        }
        if !(self.distance.is_finite() && self.distance > 0.0) {
            return bad(format!("distance {} is not positive", self.distance));
        }
        match self.projection {
            Projection::Orthographic { half_height } => {
                if !(half_height.is_finite() && half_height > 0.0) {
                    return bad(format!(
                        "orthographic half height {half_height} is not positive"
                    ));
                }
            }
            Projection::Perspective { fov_y_deg } => {
                if !(fov_y_deg > 0.5 && fov_y_deg < 170.0) {
                    return bad(format!(
                        "field of view {fov_y_deg} is not between 0.5 and 170 degrees"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The resolved camera at the supersampled resolution.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Camera {
    pub eye: [f32; 3],
    pub right: [f32; 3],
    pub up: [f32; 3],
    /// Unit viewing direction (from the eye towards the target).
    pub forward: [f32; 3],
    /// Supersampled image size.
    pub w: usize,
    pub h: usize,
    /// Perspective: pixels per unit of `x / depth`; orthographic: pixels per object unit.
    pub focal: f32,
    pub ortho: bool,
}

/// Depth (along `forward`) below which perspective geometry is not drawn.
pub(crate) const NEAR: f32 = 1e-2;

impl Camera {
    /// Resolves a validated view.
    pub fn new(view: &View) -> Result<Self, PreviewError> {
        view.validate()?;
        let (a, e) = (
            view.azimuth_deg.to_radians(),
            view.elevation_deg.to_radians(),
        );
        let dir = [e.cos() * a.sin(), e.sin(), e.cos() * a.cos()];
        let eye = add(view.target, scale(dir, view.distance));
        let forward = scale(dir, -1.0);
        let right = normalize_or_zero(cross(forward, [0.0, 1.0, 0.0]));
        let up = cross(right, forward);
        let ss = view.supersample as usize;
        let (w, h) = (view.width as usize * ss, view.height as usize * ss);
        let (focal, ortho) = match view.projection {
            Projection::Orthographic { half_height } => (0.5 * h as f32 / half_height, true),
            Projection::Perspective { fov_y_deg } => {
                (0.5 * h as f32 / (0.5 * fov_y_deg.to_radians()).tan(), false)
            }
        };
        Ok(Camera {
            eye,
            right,
            up,
            forward,
            w,
            h,
            focal,
            ortho,
        })
    }

    /// Screen position (pixels, y down, pixel centres at `i + 0.5`) and depth along the
    /// viewing direction of an object-frame point.
    #[inline]
    pub fn project(&self, p: [f32; 3]) -> ([f32; 2], f32) {
        let c = sub(p, self.eye);
        let (x, y, d) = (dot(c, self.right), dot(c, self.up), dot(c, self.forward));
        let k = if self.ortho {
            self.focal
        } else {
            self.focal / d
        };
        (
            [0.5 * self.w as f32 + x * k, 0.5 * self.h as f32 - y * k],
            d,
        )
    }

    /// The ray (origin, unit direction) through a screen position.
    #[inline]
    pub fn ray(&self, sx: f32, sy: f32) -> ([f32; 3], [f32; 3]) {
        let x = (sx - 0.5 * self.w as f32) / self.focal;
        let y = (0.5 * self.h as f32 - sy) / self.focal;
        if self.ortho {
            let o = add(self.eye, add(scale(self.right, x), scale(self.up, y)));
            (o, self.forward)
        } else {
            let d = add(self.forward, add(scale(self.right, x), scale(self.up, y)));
            (self.eye, normalize_or_zero(d))
        }
    }

    /// Unit vector from a point towards the camera.
    #[inline]
    pub fn towards_eye(&self, p: [f32; 3]) -> [f32; 3] {
        if self.ortho {
            scale(self.forward, -1.0)
        } else {
            normalize_or_zero(sub(self.eye, p))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_looks_at_the_cube_centre_from_above_front() {
        let cam = Camera::new(&View::default()).unwrap();
        let (s, d) = cam.project([16.0, 16.0, 16.0]);
        assert!(
            (s[0] - 256.0).abs() < 1e-3 && (s[1] - 256.0).abs() < 1e-3,
            "{s:?}"
        );
        assert!((d - DEFAULT_DISTANCE).abs() < 1e-3);
        assert!(cam.eye[1] > 16.0 && cam.eye[2] > 16.0 && cam.eye[0] > 16.0);
        // y up appears up on screen.
        let (s2, _) = cam.project([16.0, 20.0, 16.0]);
        assert!(s2[1] < s[1]);
        // The ray through a projected point passes through it.
        let p = [3.0, 25.0, 9.0];
        for view in [View::default(), View::orthographic()] {
            let cam = Camera::new(&view).unwrap();
            let (s, _) = cam.project(p);
            let (o, dir) = cam.ray(s[0], s[1]);
            let t = dot(sub(p, o), dir);
            let q = add(o, scale(dir, t));
            assert!(sub(q, p).iter().all(|v| v.abs() < 1e-3), "{q:?}");
        }
    }

    #[test]
    fn bad_views_are_rejected_by_name() {
        let cases: [(View, &str); 5] = [
            (
                View {
                    width: 0,
                    ..View::default()
                },
                "width",
            ),
            (
                View {
                    supersample: 9,
                    ..View::default()
                },
                "supersample",
            ),
            (
                View {
                    elevation_deg: 90.0,
                    ..View::default()
                },
                "elevation",
            ),
            (
                View {
                    distance: f32::NAN,
                    ..View::default()
                },
                "distance",
            ),
            (
                View {
                    projection: Projection::Perspective { fov_y_deg: 180.0 },
                    ..View::default()
                },
                "field of view",
            ),
        ];
        for (v, word) in cases {
            let e = v.validate().unwrap_err().to_string();
            assert!(e.contains(word), "{e}");
        }
        assert!(View::orthographic().validate().is_ok());
    }
}
