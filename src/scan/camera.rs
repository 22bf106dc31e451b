//! Pinhole cameras: intrinsics and rigid camera-to-world poses.
//!
//! # Camera convention (OpenCV)
//!
//! Camera space is right-handed with **x to the right, y down and z forward** (the
//! viewing direction). A camera-space point `(x, y, z)` with `z > 0` projects to the
//! pixel coordinates `u = fx·x/z + cx`, `v = fy·y/z + cy`; integer pixel coordinates are
//! pixel *centres* (so `cx = (width − 1)/2` is the image centre), `u` grows along a row
//! and `v` down the rows. Depth is the camera-space `z` of a point, not its distance
//! from the camera centre.
//!
//! A [`Pose`] maps camera space to world space (`world = R·camera + t`), stored as a
//! row-major 4×4 matrix whose last row is `0 0 0 1`. The columns of `R` are the
//! camera's right, down and forward axes in world coordinates; `t` is the camera
//! centre.

use serde::{Deserialize, Serialize};

use super::ScanError;
use crate::vec3::{V3, cross, dot, norm, normalize, sub};

/// Largest image side accepted (pixels).
pub const MAX_IMAGE_SIDE: usize = 16384;

/// Pinhole intrinsics in pixels (see the module docs for the convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Focal length along x, in pixels.
    pub fx: f32,
    /// Focal length along y, in pixels.
    pub fy: f32,
    /// Principal point x (pixel-centre coordinates).
    pub cx: f32,
    /// Principal point y (pixel-centre coordinates).
    pub cy: f32,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::kinect()
    }
}

impl Intrinsics {
    /// The customary Kinect v1 / PrimeSense intrinsics: 640×480, `fx = fy = 525`,
    /// principal point at the image centre `(319.5, 239.5)`.
    pub fn kinect() -> Self {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
        }
    }

    /// Checks that the image is non-empty (at most [`MAX_IMAGE_SIDE`] per side), the
    /// focal lengths are positive and finite and the principal point is finite. The
    /// error names the offending field.
    pub fn validate(&self) -> Result<(), ScanError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(ScanError::InvalidIntrinsics {
                field,
                value,
                reason,
            })
        };
        if self.width == 0 || self.width > MAX_IMAGE_SIDE {
            return bad(
                "width",
                self.width.to_string(),
                "must be between 1 and 16384 pixels",
            );
        }
        if self.height == 0 || self.height > MAX_IMAGE_SIDE {
            return bad(
                "height",
                self.height.to_string(),
                "must be between 1 and 16384 pixels",
            );
        }
        if !(self.fx.is_finite() && self.fx > 0.0) {
            return bad(
                "fx",
                self.fx.to_string(),
                "must be a positive, finite focal length",
            );
        }
        if !(self.fy.is_finite() && self.fy > 0.0) {
            return bad(
                "fy",
                self.fy.to_string(),
                "must be a positive, finite focal length",
            );
        }
        if !self.cx.is_finite() {
            return bad("cx", self.cx.to_string(), "must be finite");
        }
        if !self.cy.is_finite() {
            return bad("cy", self.cy.to_string(), "must be finite");
        }
        Ok(())
    }

    /// Number of pixels, `width · height`.
    pub fn pixel_count(&self) -> usize {
        self.width * self.height
    }

    /// Projects a camera-space point to continuous pixel coordinates `(u, v)`; `None`
    /// when the point is not in front of the camera (`z ≤ 0`).
    #[inline]
    pub fn project(&self, p: [f32; 3]) -> Option<(f32, f32)> {
        if p[2] <= 0.0 {
            return None;
        }
        Some((
            self.fx * p[0] / p[2] + self.cx,
            self.fy * p[1] / p[2] + self.cy,
        ))
    }

    /// The pixel `(column, row)` nearest to a camera-space point, when the point is in
    /// front of the camera and projects inside the image.
    #[inline]
    pub fn pixel_of(&self, p: [f32; 3]) -> Option<(usize, usize)> {
        let (u, v) = self.project(p)?;
        let (iu, iv) = ((u + 0.5).floor(), (v + 0.5).floor());
        if iu >= 0.0 && iv >= 0.0 && iu < self.width as f32 && iv < self.height as f32 {
            Some((iu as usize, iv as usize))
        } else {
            None
        }
    }

    /// The camera-space point at depth `z` seen through pixel coordinates `(u, v)`.
    #[inline]
    pub fn unproject(&self, u: f32, v: f32, z: f32) -> [f32; 3] {
        [(u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z]
    }

    /// Half of the smaller field-of-view angle (radians): the half-angle of the largest
    /// cone around the optical axis that the image contains, measured from the
    /// principal point to the nearest image border.
    pub fn min_half_fov(&self) -> f32 {
        let left = (self.cx + 0.5) / self.fx;
        let right = (self.width as f32 - 0.5 - self.cx) / self.fx;
        let top = (self.cy + 0.5) / self.fy;
        let bottom = (self.height as f32 - 0.5 - self.cy) / self.fy;
        left.min(right).min(top).min(bottom).max(0.0).atan()
    }
}

/// A camera: intrinsics plus camera-to-world pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera-to-world pose.
    pub pose: Pose,
}

/// Largest deviation of `RᵀR` from the identity (per entry) that still counts as a
/// rigid rotation in [`Pose::inverse`].
pub const RIGID_TOLERANCE: f32 = 1e-3;

/// A 4×4 camera-to-world transform, row-major (`m[4·row + col]`), last row `0 0 0 1`.
///
/// Any affine matrix can be stored; [`Pose::inverse`] (and so fusion) accepts only
/// rigid ones (a rotation within [`RIGID_TOLERANCE`] plus a translation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Pose {
    m: [f32; 16],
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity: camera space is world space.
    pub fn identity() -> Self {
        let mut m = [0.0; 16];
        m[0] = 1.0;
        m[5] = 1.0;
        m[10] = 1.0;
        m[15] = 1.0;
        Pose { m }
    }

    /// Wraps a row-major 4×4 matrix. Fails when an entry is not finite or the last row
    /// is not `0 0 0 1`.
    pub fn from_row_major(m: [f32; 16]) -> Result<Self, ScanError> {
        if let Some(i) = m.iter().position(|v| !v.is_finite()) {
            return Err(ScanError::InvalidPose(format!(
                "entry {i} (row {}, column {}) is {}",
                i / 4,
                i % 4,
                m[i]
            )));
        }
        if m[12] != 0.0 || m[13] != 0.0 || m[14] != 0.0 || m[15] != 1.0 {
            return Err(ScanError::InvalidPose(format!(
                "last row must be 0 0 0 1, got {} {} {} {}",
                m[12], m[13], m[14], m[15]
            )));
        }
        Ok(Pose { m })
    }

    /// Builds a pose from a 3×3 rotation (rows) and a translation. Fails on non-finite
    /// values.
    pub fn from_rotation_translation(r: [[f32; 3]; 3], t: [f32; 3]) -> Result<Self, ScanError> {
        Self::from_row_major([
            r[0][0], r[0][1], r[0][2], t[0], //
            r[1][0], r[1][1], r[1][2], t[1], //
            r[2][0], r[2][1], r[2][2], t[2], //
            0.0, 0.0, 0.0, 1.0,
        ])
    }

    /// A camera at `eye` looking at `target`, with `up` (world) pointing up in the
    /// image (camera y, which points down, is the component of `−up` orthogonal to the
    /// viewing direction). Fails when `eye == target`, `up` is zero or parallel to the
    /// viewing direction, or a value is not finite.
    pub fn look_at(eye: [f32; 3], target: [f32; 3], up: [f32; 3]) -> Result<Self, ScanError> {
        if eye.iter().chain(&target).chain(&up).any(|v| !v.is_finite()) {
            return Err(ScanError::InvalidPose(
                "look_at: non-finite eye, target or up".into(),
            ));
        }
        let f = sub(target, eye);
        let fl = norm(f);
        if fl <= 1e-12 {
            return Err(ScanError::InvalidPose(
                "look_at: eye and target coincide".into(),
            ));
        }
        let z = [f[0] / fl, f[1] / fl, f[2] / fl];
        let ul = norm(up);
        if ul <= 1e-12 {
            return Err(ScanError::InvalidPose("look_at: up vector is zero".into()));
        }
        let right = cross(z, up);
        let rl = norm(right);
        if rl <= 1e-6 * ul {
            return Err(ScanError::InvalidPose(
                "look_at: up vector is parallel to the viewing direction".into(),
            ));
        }
        let x = [right[0] / rl, right[1] / rl, right[2] / rl];
        let y = cross(z, x);
        // Columns are the camera axes in world coordinates.
        Self::from_rotation_translation(
            [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]],
            eye,
        )
    }

    /// The row-major matrix.
    pub fn to_row_major(&self) -> [f32; 16] {
        self.m
    }

    /// The 3×3 linear part (rows).
    pub fn rotation(&self) -> [[f32; 3]; 3] {
        let m = &self.m;
        [[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]]
    }

    /// The translation (for a camera-to-world pose: the camera centre in world space).
    pub fn translation(&self) -> [f32; 3] {
        [self.m[3], self.m[7], self.m[11]]
    }

    /// The camera's viewing direction (camera +z) in world coordinates.
    pub fn forward(&self) -> [f32; 3] {
        [self.m[2], self.m[6], self.m[10]]
    }

    /// Applies the transform to a point.
    #[inline]
    pub fn transform_point(&self, p: [f32; 3]) -> [f32; 3] {
        let m = &self.m;
        [
            m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3],
            m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7],
            m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11],
        ]
    }

    /// Applies the linear part to a direction (no translation).
    #[inline]
    pub fn transform_vector(&self, v: [f32; 3]) -> [f32; 3] {
        let m = &self.m;
        [
            m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
            m[4] * v[0] + m[5] * v[1] + m[6] * v[2],
            m[8] * v[0] + m[9] * v[1] + m[10] * v[2],
        ]
    }

    /// The composition `self ∘ other` (apply `other` first).
    pub fn compose(&self, other: &Pose) -> Pose {
        let (a, b) = (&self.m, &other.m);
        let mut m = [0.0f32; 16];
        for r in 0..4 {
            for c in 0..4 {
                m[4 * r + c] = (0..4).map(|k| a[4 * r + k] * b[4 * k + c]).sum();
            }
        }
        Pose { m }
    }

    /// Largest per-entry deviation of `RᵀR` from the identity (0 for an exact rotation).
    pub fn rigidity_error(&self) -> f32 {
        let r = self.rotation();
        let mut err = 0.0f32;
        for i in 0..3 {
            for j in 0..3 {
                let d: f32 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                let target = if i == j { 1.0 } else { 0.0 };
                err = err.max((d - target).abs());
            }
        }
        err
    }

    /// Checks that the pose is rigid: its linear part is a proper rotation (`RᵀR = I`
    /// within [`RIGID_TOLERANCE`], determinant +1, so no scale, shear or mirror).
    pub fn validate_rigid(&self) -> Result<(), ScanError> {
        let det = det3(self.rotation());
        if !det.is_finite() || det.abs() < 1e-6 {
            return Err(ScanError::PoseNotInvertible(format!(
                "the 3×3 part has determinant {det}"
            )));
        }
        let err = self.rigidity_error();
        if err > RIGID_TOLERANCE || det < 0.0 {
            return Err(ScanError::PoseNotInvertible(format!(
                "the 3×3 part is not a rotation (|RᵀR − I| = {err:.2e}, det = {det:.4}); \
                 poses must be rigid camera-to-world transforms"
            )));
        }
        Ok(())
    }

    /// The inverse transform (world-to-camera for a camera-to-world pose). Fails when
    /// the pose is singular or not rigid (see [`Pose::validate_rigid`]). The inverse is
    /// computed exactly from the 3×3 part (not by transposing), so tiny deviations from
    /// orthonormality do not accumulate.
    pub fn inverse(&self) -> Result<Pose, ScanError> {
        self.validate_rigid()?;
        let r = self.rotation();
        let det = det3(r);
        let inv_det = 1.0 / det;
        // Adjugate / det.
        let ri = [
            [
                (r[1][1] * r[2][2] - r[1][2] * r[2][1]) * inv_det,
                (r[0][2] * r[2][1] - r[0][1] * r[2][2]) * inv_det,
                (r[0][1] * r[1][2] - r[0][2] * r[1][1]) * inv_det,
            ],
            [
                (r[1][2] * r[2][0] - r[1][0] * r[2][2]) * inv_det,
                (r[0][0] * r[2][2] - r[0][2] * r[2][0]) * inv_det,
                (r[0][2] * r[1][0] - r[0][0] * r[1][2]) * inv_det,
            ],
            [
                (r[1][0] * r[2][1] - r[1][1] * r[2][0]) * inv_det,
                (r[0][1] * r[2][0] - r[0][0] * r[2][1]) * inv_det,
                (r[0][0] * r[1][1] - r[0][1] * r[1][0]) * inv_det,
            ],
        ];
        let t = self.translation();
        let ti = [-dot(ri[0], t), -dot(ri[1], t), -dot(ri[2], t)];
        Pose::from_rotation_translation(ri, ti)
    }

    /// A rotation by `angle` radians about `axis` (normalised here) followed by a
    /// translation. Fails on a zero axis or non-finite values.
    pub fn from_axis_angle(axis: [f32; 3], angle: f32, t: [f32; 3]) -> Result<Self, ScanError> {
        let a: V3 = normalize(axis).ok_or_else(|| {
            ScanError::InvalidPose("axis-angle rotation with a zero or non-finite axis".into())
        })?;
        let (s, c) = angle.sin_cos();
        let k = 1.0 - c;
        let r = [
            [
                c + a[0] * a[0] * k,
                a[0] * a[1] * k - a[2] * s,
                a[0] * a[2] * k + a[1] * s,
            ],
            [
                a[1] * a[0] * k + a[2] * s,
                c + a[1] * a[1] * k,
                a[1] * a[2] * k - a[0] * s,
            ],
            [
                a[2] * a[0] * k - a[1] * s,
                a[2] * a[1] * k + a[0] * s,
                c + a[2] * a[2] * k,
            ],
        ];
        Self::from_rotation_translation(r, t)
    }
}

fn det3(r: [[f32; 3]; 3]) -> f32 {
    r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn kinect_intrinsics_and_validation() {
        let k = Intrinsics::kinect();
        assert_eq!((k.width, k.height), (640, 480));
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (525.0, 525.0, 319.5, 239.5));
        k.validate().unwrap();
        // The optical axis hits the image centre.
        assert_eq!(k.project([0.0, 0.0, 2.0]), Some((319.5, 239.5)));
        assert_eq!(k.pixel_of([0.0, 0.0, 2.0]), Some((320, 240)));
        // x right, y down.
        let (u, v) = k.project([0.1, 0.2, 1.0]).unwrap();
        assert!((u - (319.5 + 52.5)).abs() < 1e-4 && (v - (239.5 + 105.0)).abs() < 1e-4);
        assert_eq!(k.project([0.0, 0.0, -1.0]), None);
        assert_eq!(k.pixel_of([10.0, 0.0, 1.0]), None);
        let p = k.unproject(u, v, 1.0);
        assert!(close(p, [0.1, 0.2, 1.0], 1e-5));
        let half = k.min_half_fov();
        assert!((half - (240.0f32 / 525.0).atan()).abs() < 1e-6);

        for (field, intr) in [
            ("fx", Intrinsics { fx: 0.0, ..k }),
            ("fy", Intrinsics { fy: -3.0, ..k }),
            ("width", Intrinsics { width: 0, ..k }),
            ("height", Intrinsics { height: 0, ..k }),
            ("cx", Intrinsics { cx: f32::NAN, ..k }),
            (
                "fx",
                Intrinsics {
                    fx: f32::INFINITY,
                    ..k
                },
            ),
        ] {
            let err = intr.validate().unwrap_err();
            match &err {
                ScanError::InvalidIntrinsics { field: f, .. } => assert_eq!(*f, field),
                e => panic!("unexpected error {e}"),
            }
            assert!(err.to_string().contains(field), "{err}");
        }
    }

    #[test]
    fn look_at_follows_opencv_convention() {
        let eye = [1.0, 2.0, 3.0];
        let target = [1.0, 2.0, 0.0];
        let pose = Pose::look_at(eye, target, [0.0, 1.0, 0.0]).unwrap();
        // Looking down -z world: camera z = (0,0,-1), x = right = +x world, y = down = -y.
        assert!(close(pose.forward(), [0.0, 0.0, -1.0], 1e-6));
        assert!(close(
            pose.transform_vector([1.0, 0.0, 0.0]),
            [1.0, 0.0, 0.0],
            1e-6
        ));
        assert!(close(
            pose.transform_vector([0.0, 1.0, 0.0]),
            [0.0, -1.0, 0.0],
            1e-6
        ));
        assert!(close(pose.translation(), eye, 0.0));
        // The target is on the optical axis at depth 3.
        let inv = pose.inverse().unwrap();
        assert!(close(inv.transform_point(target), [0.0, 0.0, 3.0], 1e-6));
        // A point above the target (world +y) appears higher in the image (smaller v).
        let above = inv.transform_point([1.0, 2.5, 0.0]);
        let (_, v) = Intrinsics::kinect().project(above).unwrap();
        assert!(v < 239.5);
        // A point to the camera's right (world +x here) has larger u.
        let right = inv.transform_point([1.5, 2.0, 0.0]);
        let (u, _) = Intrinsics::kinect().project(right).unwrap();
        assert!(u > 319.5);

        // Oblique: forward is the normalised direction, rotation is orthonormal, det +1.
        let pose = Pose::look_at([0.3, -1.0, 2.0], [0.1, 0.4, -0.2], [0.0, 1.0, 0.0]).unwrap();
        let d = normalize(sub([0.1, 0.4, -0.2], [0.3, -1.0, 2.0])).unwrap();
        assert!(close(pose.forward(), d, 1e-6));
        assert!(pose.rigidity_error() < 1e-6);
        assert!((det3(pose.rotation()) - 1.0).abs() < 1e-5);

        assert!(Pose::look_at(eye, eye, [0.0, 1.0, 0.0]).is_err());
        assert!(Pose::look_at([0.0, 5.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0]).is_err());
        assert!(Pose::look_at(eye, target, [0.0; 3]).is_err());
        assert!(Pose::look_at([f32::NAN, 0.0, 0.0], target, [0.0, 1.0, 0.0]).is_err());
    }

    #[test]
    fn inverse_roundtrip_and_rejects_non_rigid() {
        let pose = Pose::from_axis_angle([0.3, -0.5, 0.8], 1.1, [0.4, -2.0, 1.5]).unwrap();
        let inv = pose.inverse().unwrap();
        for p in [[0.0, 0.0, 0.0], [1.0, -2.0, 3.0], [-0.25, 0.5, 7.0]] {
            let q = inv.transform_point(pose.transform_point(p));
            assert!(close(q, p, 1e-5), "{q:?} vs {p:?}");
        }
        let id = pose.compose(&inv);
        for (i, v) in id.to_row_major().iter().enumerate() {
            let want = if i % 5 == 0 { 1.0 } else { 0.0 };
            assert!((v - want).abs() < 1e-5);
        }
        // Scaled: invertible but not rigid.
        let mut m = Pose::identity().to_row_major();
        m[0] = 2.0;
        let err = Pose::from_row_major(m).unwrap().inverse().unwrap_err();
        assert!(err.to_string().contains("not a rotation"), "{err}");
        // Singular.
        let mut m = Pose::identity().to_row_major();
        m[10] = 0.0;
        assert!(matches!(
            Pose::from_row_major(m).unwrap().inverse(),
            Err(ScanError::PoseNotInvertible(_))
        ));
        // Mirror (det −1).
        let mut m = Pose::identity().to_row_major();
        m[0] = -1.0;
        assert!(Pose::from_row_major(m).unwrap().inverse().is_err());
        // Bad matrices.
        let mut m = Pose::identity().to_row_major();
        m[14] = 1.0;
        assert!(Pose::from_row_major(m).is_err());
        let mut m = Pose::identity().to_row_major();
        m[3] = f32::NAN;
        assert!(Pose::from_row_major(m).is_err());
        // Row-major layout: translation is the last column.
        let p = Pose::from_rotation_translation(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [1.0, 2.0, 3.0],
        )
        .unwrap();
        assert_eq!(p.to_row_major()[3], 1.0);
        assert_eq!(p.to_row_major()[7], 2.0);
        assert_eq!(p.transform_point([1.0, 1.0, 1.0]), [2.0, 3.0, 4.0]);
    }

    #[test]
    fn pose_serde_is_a_flat_row_major_array() {
        let p = Pose::from_axis_angle([0.0, 1.0, 0.0], 0.5, [1.0, 2.0, 3.0]).unwrap();
        let json = serde_json::to_string(&p).unwrap();
        let v: Vec<f32> = serde_json::from_str(&json).unwrap();
        assert_eq!(v.len(), 16);
        assert_eq!(v[3], 1.0);
        assert_eq!(v[15], 1.0);
        let back: Pose = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
    }
}
