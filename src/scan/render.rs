//! Depth rendering of triangle meshes by ray casting.
//!
//! The mesh is in world units (metres). One ray per pixel leaves the camera centre
//! through the pixel centre (`u`, `v` integer, see [`super::camera`]); the first hit,
//! on either side of a triangle, gives the pixel's depth as the camera-space `z` of
//! the hit point (not the ray length). Rows are rendered in parallel with rayon.
//! Ray casting uses this module's own bounding-volume hierarchy (binned SAH, both
//! triangle sides, checked against parry3d's `TriMesh` in the tests and faster than
//! it here), built once per [`DepthRenderer`] and reused for every view.

use rayon::prelude::*;

use super::ScanError;
use super::bvh::{Bvh, PACKET, Packet};

/// Side of the square pixel tiles cast as one packet (`TILE² = PACKET`).
const TILE: usize = 4;
use super::camera::{Intrinsics, Pose};
use super::depth::{DepthFrame, quantise};
use crate::mesh::Mesh;

/// A mesh prepared for ray casting (its BVH is built once).
pub struct DepthRenderer {
    bvh: Bvh,
    triangles: usize,
    bounds: ([f32; 3], [f32; 3]),
}

impl std::fmt::Debug for DepthRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DepthRenderer")
            .field("triangles", &self.triangles)
            .field("bounds", &self.bounds)
            .finish()
    }
}

impl DepthRenderer {
    /// Builds the ray-casting structure for a mesh in world coordinates (metres).
    /// Fails on an invalid or empty mesh.
    pub fn new(mesh: &Mesh) -> Result<Self, ScanError> {
        mesh.validate()?;
        let bounds = mesh.bounds().ok_or(ScanError::EmptyMesh)?;
        let bvh = Bvh::build(&mesh.positions, &mesh.triangles).ok_or(ScanError::EmptyMesh)?;
        Ok(DepthRenderer {
            bvh,
            triangles: mesh.triangles.len(),
            bounds,
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles
    }

    /// Axis-aligned bounds of the mesh (world units).
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        self.bounds
    }

    /// First hit of the ray `origin + t · dir` with `0 ≤ t ≤ max_t`, as `t` (in units of
    /// `|dir|`); `None` when the ray hits nothing in that range. Both sides of every
    /// triangle are hit.
    #[inline]
    pub fn cast(&self, origin: [f32; 3], dir: [f32; 3], max_t: f32) -> Option<f32> {
        self.bvh.cast(origin, dir, max_t)
    }

    /// Renders metric depth (camera-space `z`, metres), row-major; pixels whose ray
    /// hits nothing up to `depth_max` are `f32::INFINITY`. Fails on invalid intrinsics,
    /// a non-rigid pose or a non-positive `depth_max`.
    pub fn render_metres(
        &self,
        intrinsics: &Intrinsics,
        pose: &Pose,
        depth_max: f32,
    ) -> Result<Vec<f32>, ScanError> {
        intrinsics.validate()?;
        pose.validate_rigid()?;
        if !(depth_max > 0.0) {
            return Err(ScanError::InvalidOptions(format!(
                "depth_max must be positive, got {depth_max}"
            )));
        }
        let max_t = if depth_max.is_finite() {
            depth_max
        } else {
            f32::MAX
        };
        let (w, h) = (intrinsics.width, intrinsics.height);
        let origin = pose.translation();
        let mut out = vec![f32::INFINITY; w * h];
        // Bands of TILE rows in parallel; within a band, TILE × TILE pixel tiles are
        // cast as one coherent packet.
        out.par_chunks_mut(TILE * w)
            .enumerate()
            .for_each(|(band, rows)| {
                let v0 = band * TILE;
                let nrows = rows.len() / w;
                let mut packet = Packet {
                    dx: [0.0; PACKET],
                    dy: [0.0; PACKET],
                    dz: [0.0; PACKET],
                };
                let mut hits = [0.0f32; PACKET];
                for u0 in (0..w).step_by(TILE) {
                    for l in 0..PACKET {
                        // Lanes beyond the image edge repeat the last pixel; not written.
                        let u = (u0 + l % TILE).min(w - 1);
                        let v = v0 + (l / TILE).min(nrows - 1);
                        let x = (u as f32 - intrinsics.cx) / intrinsics.fx;
                        let y = (v as f32 - intrinsics.cy) / intrinsics.fy;
                        // Camera-space direction with z = 1, so the hit's t is its depth z.
                        let d = pose.transform_vector([x, y, 1.0]);
                        packet.dx[l] = d[0];
                        packet.dy[l] = d[1];
                        packet.dz[l] = d[2];
                    }
                    self.bvh.cast_packet(origin, &packet, max_t, &mut hits);
                    for l in 0..PACKET {
                        let (du, dv) = (l % TILE, l / TILE);
                        if u0 + du < w && dv < nrows {
                            rows[dv * w + u0 + du] = hits[l];
                        }
                    }
                }
            });
        Ok(out)
    }

    /// Renders a quantised depth frame (see [`DepthFrame::from_metres`]).
    pub fn render(
        &self,
        intrinsics: &Intrinsics,
        pose: &Pose,
        depth_scale: f32,
        depth_max: f32,
    ) -> Result<DepthFrame, ScanError> {
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(ScanError::InvalidDepthFrame(format!(
                "depth_scale must be positive and finite, got {depth_scale}"
            )));
        }
        let z = self.render_metres(intrinsics, pose, depth_max)?;
        let depth = z
            .iter()
            .map(|&z| quantise(z, depth_scale, depth_max))
            .collect();
        DepthFrame::new(
            intrinsics.width,
            intrinsics.height,
            depth,
            depth_scale,
            depth_max,
        )
    }
}

/// Renders one depth frame of `mesh` (world units = metres); builds a
/// [`DepthRenderer`] for the call, so prefer that type for several views.
pub fn render_depth(
    mesh: &Mesh,
    intrinsics: &Intrinsics,
    pose: &Pose,
    depth_scale: f32,
    depth_max: f32,
) -> Result<DepthFrame, ScanError> {
    DepthRenderer::new(mesh)?.render(intrinsics, pose, depth_scale, depth_max)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An axis-aligned box mesh `[lo, hi]` with outward counter-clockwise triangles.
    pub(crate) use crate::shapes::primitives::cuboid as box_mesh;

    #[test]
    fn renders_box_front_face_depth_as_z() {
        // A box whose front face (z = 1) faces a camera at the origin looking along +z.
        let mesh = box_mesh([-0.5, -0.5, 1.0], [0.5, 0.5, 2.0]);
        let intr = Intrinsics {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 50.0,
            cx: 31.5,
            cy: 23.5,
        };
        let pose = Pose::identity();
        let r = DepthRenderer::new(&mesh).unwrap();
        assert_eq!(r.triangle_count(), 12);
        let z = r.render_metres(&intr, &pose, 10.0).unwrap();
        // Every pixel whose ray passes through the face |x|,|y| < 0.5 at z = 1 sees
        // depth exactly 1 (z, not ray length), including the oblique corner pixels.
        for v in 0..48 {
            for u in 0..64 {
                let x = (u as f32 - 31.5) / 50.0;
                let y = (v as f32 - 23.5) / 50.0;
                let d = z[v * 64 + u];
                if x.abs() < 0.49 && y.abs() < 0.49 {
                    assert!((d - 1.0).abs() < 1e-5, "pixel {u},{v}: {d}");
                } else if x.abs() > 0.51 || y.abs() > 0.51 {
                    // Rays outside the front face: either miss or hit a side at z ∈ (1, 2].
                    assert!(
                        d.is_infinite() || (d > 1.0 && d <= 2.0 + 1e-5),
                        "pixel {u},{v}: {d}"
                    );
                }
            }
        }
        let f = r.render(&intr, &pose, 1000.0, 10.0).unwrap();
        assert_eq!(f.metres(32, 24), Some(1.0));
        assert_eq!(f.metres(0, 0), None);
        // The cut-off hides the box entirely.
        let f = r.render(&intr, &pose, 1000.0, 0.9).unwrap();
        assert_eq!(f.valid_pixels(), 0);
    }

    #[test]
    fn tiled_rendering_matches_single_rays_on_odd_image_sizes() {
        let mut mesh = box_mesh([-0.5, -0.4, -0.3], [0.5, 0.4, 0.3]);
        mesh.append(&box_mesh([0.2, 0.1, 0.3], [0.4, 0.5, 0.6]));
        let r = DepthRenderer::new(&mesh).unwrap();
        let intr = Intrinsics {
            width: 37,
            height: 23,
            fx: 30.0,
            fy: 28.0,
            cx: 17.3,
            cy: 12.1,
        };
        let pose = Pose::look_at([1.2, 0.9, 1.7], [0.0, 0.05, 0.0], [0.0, 1.0, 0.0]).unwrap();
        let z = r.render_metres(&intr, &pose, 10.0).unwrap();
        let mut hits = 0;
        for v in 0..23 {
            for u in 0..37 {
                let d = pose.transform_vector([
                    (u as f32 - intr.cx) / intr.fx,
                    (v as f32 - intr.cy) / intr.fy,
                    1.0,
                ]);
                let want = r.cast(pose.translation(), d, 10.0).unwrap_or(f32::INFINITY);
                assert_eq!(z[v * 37 + u], want, "pixel {u},{v}");
                hits += want.is_finite() as usize;
            }
        }
        assert!(hits > 150, "{hits}");
    }

    #[test]
    fn renders_from_a_rotated_pose_and_hits_back_faces() {
        let mesh = box_mesh([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]);
        let r = DepthRenderer::new(&mesh).unwrap();
        let intr = Intrinsics {
            width: 33,
            height: 33,
            fx: 40.0,
            fy: 40.0,
            cx: 16.0,
            cy: 16.0,
        };
        // Camera on the +x axis at distance 3 looking at the origin: the centre pixel
        // sees the +x face at depth 2.5.
        let pose = Pose::look_at([3.0, 0.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        let z = r.render_metres(&intr, &pose, 10.0).unwrap();
        assert!((z[16 * 33 + 16] - 2.5).abs() < 1e-5);
        // Off-centre pixel: depth stays 2.5 on the flat face (z-depth, not range).
        assert!((z[16 * 33 + 20] - 2.5).abs() < 1e-5);
        // From inside the box, rays hit the inside (back faces) of the walls.
        let inside = Pose::identity();
        let z = r.render_metres(&intr, &inside, 10.0).unwrap();
        assert!((z[16 * 33 + 16] - 0.5).abs() < 1e-5);
        // Invalid input.
        assert!(
            r.render_metres(&Intrinsics { fx: 0.0, ..intr }, &pose, 10.0)
                .is_err()
        );
        let mut m = Pose::identity().to_row_major();
        m[5] = 3.0;
        assert!(
            r.render_metres(&intr, &Pose::from_row_major(m).unwrap(), 10.0)
                .is_err()
        );
        assert!(r.render(&intr, &pose, 0.0, 10.0).is_err());
        assert!(r.render(&intr, &pose, 1000.0, -1.0).is_err());
        assert!(DepthRenderer::new(&Mesh::new()).is_err());
        let mut bad = mesh.clone();
        bad.triangles.push([0, 1, 99]);
        assert!(DepthRenderer::new(&bad).is_err());
    }
}
