//! The one set of conventions every module uses: grid dims, index order, voxel units,
//! truncation, the TSDF sign, the network's channels and target transform, and the
//! object frame. See `docs/design.md` §2.
//!
//! # Coordinates
//!
//! * **Grid index order**: x fastest, `index = (z * Y + y) * X + x`.
//! * **Object frame** (`ObjectPoint`): a cube `[0, 32]³` measured in voxels of the
//!   coarse 32³ grid, y up. An object's axis-aligned bounding box is scaled uniformly so
//!   that its largest side spans [`OBJECT_EXTENT`] = 26 voxels and is centred in the
//!   cube, leaving a 3-voxel margin at 32³. Finer levels (64³, 128³) cover the same cube.
//! * **Voxel centres**: voxel `(i, j, k)` of a level with `D` voxels per side covers
//!   `[i, i+1) × [j, j+1) × [k, k+1)` in that level's voxel units; its centre is at
//!   `(i + 0.5, j + 0.5, k + 0.5)`. In the object frame that is
//!   `(i + 0.5) * 32 / D`.
//! * **Distances** stored in a grid are in voxel units of that grid (so a distance of 1 at
//!   128³ is a quarter of a distance of 1 at 32³).

/// Voxels per side of the coarse grid the networks work on.
pub const COARSE_DIM: usize = 32;
/// The resolutions of the synthesis pyramid, coarse to fine.
pub const LEVELS: [usize; 3] = [32, 64, 128];
/// Truncation of every distance field, in voxels of the grid it lives in.
pub const TRUNCATION: f32 = 3.0;
/// Margin between the object's bounding box and the grid boundary, in 32³ voxels.
pub const MARGIN_VOXELS: f32 = 3.0;
/// Extent of the object's largest side in the object frame (32 − 2·3 = 26 voxels).
pub const OBJECT_EXTENT: f32 = COARSE_DIM as f32 - 2.0 * MARGIN_VOXELS;
/// Side of the object-frame cube (in 32³ voxels).
pub const FRAME_SIZE: f32 = COARSE_DIM as f32;
/// Isosurface level at which meshes are extracted from a DF, in voxels.
pub const ISO_LEVEL: f32 = 1.0;

/// The *shell* level (voxels of that level) of a completed unsigned DF of `dim` voxels
/// per side: [`ISO_LEVEL`] at 32³, 1.5 at 64³ and 2 at 128³, the lowest level whose
/// isosurface is closed. The service no longer meshes the answer there: the signed
/// answer (`crate::surface`, docs/design.md §5b) takes everything above this level,
/// reached from the border, as certainly outside, and meshes its zero level. (It is
/// still the level of `eval`'s old shell rows and of a DF meshed on its own.)
///
/// A synthesized fine level starts from the trilinear upsampling of the coarser one,
/// which over-estimates distances near the surface (the DF's kink is interpolated
/// away), and the synthesis keeps part of that estimate; its 1-voxel shell is broken
/// up at 128³ while the 2-voxel shell (half a 32³ voxel) is closed and carries the
/// synthesized detail. Re-checked with the re-tuned synthesis defaults (whose DF = 1
/// surface is far more complete, F-score 0.51 against 0.24 on the validation harness)
/// on fresh procedural shapes: at 1 and 1.5 voxels chair legs, lamp stems and wings
/// still break up, at 2 they hold. The ℓ1 metric does not depend on this choice, only
/// the mesh.
pub fn mesh_iso_level(dim: usize) -> f32 {
    match dim {
        0..=32 => ISO_LEVEL,
        33..=64 => 1.5,
        _ => 2.0,
    }
}
/// A TSDF voxel is *known* when `sdf > KNOWN_THRESHOLD` (observed free space or
/// surface); anything at or below is unknown (never observed, or behind a surface).
pub const KNOWN_THRESHOLD: f32 = -1.0;
/// The value written for unknown voxels in `.sdf` files.
pub const UNKNOWN: f32 = f32::NEG_INFINITY;
/// The evaluation mask: a voxel counts when `gt < EVAL_BAND || pred < EVAL_BAND`.
pub const EVAL_BAND: f32 = 2.5;
/// The ordered class list (index = class id) of the built-in shape generator.
pub const CLASSES: [&str; 8] = [
    "chair", "table", "sofa", "lamp", "airplane", "car", "cabinet", "boat",
];

/// Linear index of voxel `(x, y, z)` in a grid of `dims` (x fastest).
#[inline]
pub fn linear_index(dims: [usize; 3], x: usize, y: usize, z: usize) -> usize {
    (z * dims[1] + y) * dims[0] + x
}

/// Inverse of [`linear_index`].
#[inline]
pub fn unlinear_index(dims: [usize; 3], i: usize) -> [usize; 3] {
    let x = i % dims[0];
    let y = (i / dims[0]) % dims[1];
    let z = i / (dims[0] * dims[1]);
    [x, y, z]
}

/// Size of one voxel of a level with `dim` voxels per side, in object-frame units
/// (32³ voxels).
#[inline]
pub fn voxel_size(dim: usize) -> f32 {
    FRAME_SIZE / dim as f32
}

/// Object-frame centre of voxel `(i, j, k)` at a level with `dim` voxels per side.
#[inline]
pub fn voxel_center(dim: usize, i: usize, j: usize, k: usize) -> [f32; 3] {
    let s = voxel_size(dim);
    [
        (i as f32 + 0.5) * s,
        (j as f32 + 0.5) * s,
        (k as f32 + 0.5) * s,
    ]
}

/// The class id of a class name, if it is one of [`CLASSES`].
pub fn class_id(name: &str) -> Option<usize> {
    CLASSES.iter().position(|c| *c == name)
}

/// Whether a TSDF value counts as known (observed).
#[inline]
pub fn is_known(sdf: f32) -> bool {
    sdf > KNOWN_THRESHOLD
}

/// The network's first input channel: `min(|sdf|, truncation)` (unknown `-inf` maps to
/// the truncation).
#[inline]
pub fn input_distance(sdf: f32) -> f32 {
    let a = sdf.abs();
    if a.is_nan() {
        TRUNCATION
    } else {
        a.min(TRUNCATION)
    }
}

/// The network's second input channel: +1 known, −1 unknown.
#[inline]
pub fn input_known_flag(sdf: f32) -> f32 {
    if is_known(sdf) { 1.0 } else { -1.0 }
}

/// Target transform the EPN regresses: `ln(df + 1)` of the truncated DF.
#[inline]
pub fn df_to_log(df: f32) -> f32 {
    (df.clamp(0.0, TRUNCATION) + 1.0).ln()
}

/// Inverse of [`df_to_log`]: `exp(x) − 1`, clamped to `[0, truncation]`.
#[inline]
pub fn log_to_df(x: f32) -> f32 {
    (x.exp() - 1.0).clamp(0.0, TRUNCATION)
}

/// A uniform scale + translation that maps world coordinates into the object frame:
/// `object = (world − world_center) · scale + (16, 16, 16)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectFrame {
    /// World-space point that maps to the centre of the cube.
    pub world_center: [f32; 3],
    /// Object-frame units (32³ voxels) per world unit.
    pub scale: f32,
}

impl ObjectFrame {
    /// The identity-like frame: world coordinates already are object coordinates.
    pub fn identity() -> Self {
        let c = FRAME_SIZE / 2.0;
        ObjectFrame {
            world_center: [c, c, c],
            scale: 1.0,
        }
    }

    /// Fits an axis-aligned world box `[min, max]` into the cube: its largest side spans
    /// [`OBJECT_EXTENT`], centred. Returns `None` for an empty or degenerate box.
    pub fn fit_box(min: [f32; 3], max: [f32; 3]) -> Option<Self> {
        let mut ext = 0.0f32;
        for a in 0..3 {
            if !(min[a].is_finite() && max[a].is_finite()) || max[a] < min[a] {
                return None;
            }
            ext = ext.max(max[a] - min[a]);
        }
        if ext <= 0.0 {
            return None;
        }
        Some(ObjectFrame {
            world_center: [
                0.5 * (min[0] + max[0]),
                0.5 * (min[1] + max[1]),
                0.5 * (min[2] + max[2]),
            ],
            scale: OBJECT_EXTENT / ext,
        })
    }

    /// The frame in which a world box (`origin`, `size`; a cube or not) *is* the grid
    /// cube: the box's largest side maps to the full 32 voxels, centred. Used when a
    /// client names the box the grid covers.
    pub fn from_grid_box(origin: [f32; 3], size: [f32; 3]) -> Option<Self> {
        let ext = size[0].max(size[1]).max(size[2]);
        if !(ext.is_finite() && ext > 0.0) || size.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return None;
        }
        if origin.iter().any(|o| !o.is_finite()) {
            return None;
        }
        Some(ObjectFrame {
            world_center: [
                origin[0] + 0.5 * size[0],
                origin[1] + 0.5 * size[1],
                origin[2] + 0.5 * size[2],
            ],
            scale: FRAME_SIZE / ext,
        })
    }

    /// World point → object frame.
    #[inline]
    pub fn to_object(&self, p: [f32; 3]) -> [f32; 3] {
        let c = FRAME_SIZE / 2.0;
        [
            (p[0] - self.world_center[0]) * self.scale + c,
            (p[1] - self.world_center[1]) * self.scale + c,
            (p[2] - self.world_center[2]) * self.scale + c,
        ]
    }

    /// Object frame → world point.
    #[inline]
    pub fn to_world(&self, p: [f32; 3]) -> [f32; 3] {
        let c = FRAME_SIZE / 2.0;
        [
            (p[0] - c) / self.scale + self.world_center[0],
            (p[1] - c) / self.scale + self.world_center[1],
            (p[2] - c) / self.scale + self.world_center[2],
        ]
    }

    /// World-space corner and side of the cube this frame maps onto `[0, 32]³`.
    pub fn world_cube(&self) -> ([f32; 3], f32) {
        (self.to_world([0.0; 3]), FRAME_SIZE / self.scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_roundtrip_x_fastest() {
        let d = [3, 4, 5];
        assert_eq!(linear_index(d, 1, 0, 0), 1);
        assert_eq!(linear_index(d, 0, 1, 0), 3);
        assert_eq!(linear_index(d, 0, 0, 1), 12);
        for i in 0..60 {
            let [x, y, z] = unlinear_index(d, i);
            assert_eq!(linear_index(d, x, y, z), i);
        }
    }

    #[test]
    fn fit_box_leaves_margin() {
        let f = ObjectFrame::fit_box([-1.0, 0.0, -0.5], [1.0, 1.0, 0.5]).unwrap();
        let lo = f.to_object([-1.0, 0.0, -0.5]);
        let hi = f.to_object([1.0, 1.0, 0.5]);
        assert!((lo[0] - 3.0).abs() < 1e-5 && (hi[0] - 29.0).abs() < 1e-5);
        assert!((lo[1] - 9.5).abs() < 1e-5 && (hi[1] - 22.5).abs() < 1e-5);
        let w = f.to_world(hi);
        assert!((w[0] - 1.0).abs() < 1e-5 && (w[2] - 0.5).abs() < 1e-5);
        assert!(ObjectFrame::fit_box([0.0; 3], [0.0; 3]).is_none());
    }

    #[test]
    fn channels_and_log_transform() {
        assert_eq!(input_distance(f32::NEG_INFINITY), 3.0);
        assert_eq!(input_known_flag(f32::NEG_INFINITY), -1.0);
        assert_eq!(input_known_flag(0.5), 1.0);
        assert_eq!(input_known_flag(-0.5), 1.0);
        assert_eq!(input_distance(-0.5), 0.5);
        for d in [0.0f32, 0.3, 1.0, 2.9] {
            assert!((log_to_df(df_to_log(d)) - d).abs() < 1e-5);
        }
        assert!((voxel_center(128, 0, 0, 0)[0] - 0.125).abs() < 1e-6);
    }
}
