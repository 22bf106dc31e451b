//! The partial scan a completion starts from ([`PartialScan`]: a checked 32³ TSDF, its
//! finer observations and its world frame), what it observed at each level
//! ([`observed_level`]) and its observed surface as a mesh ([`observed_surface`]).
//! Imports: `grid`, `mesh` (marching cubes), `conventions`.

use crate::conventions::{COARSE_DIM, ISO_LEVEL, LEVELS, ObjectFrame, TRUNCATION};
use crate::grid::Grid;
use crate::mesh::Mesh;
use crate::mesh::isosurface::marching_cubes_in_frame;

use super::{ObservationError, ObservedLevel};

/// A partial scan ready for completion: a 32³ truncated signed distance field in the
/// conventions of [`crate::conventions`] (positive = observed free space, unknown
/// voxels negative or −∞), and the frame mapping the object frame to the client's world
/// units when the client gave one.
#[derive(Debug, Clone)]
pub struct PartialScan {
    sdf: Grid<f32>,
    /// Observations of the same box at finer levels (64³, 128³), ascending: TSDFs in
    /// the same sign convention, distances in voxels of their own level (depth-frame
    /// input fused at every level; a TSDF input has none).
    fine: Vec<Grid<f32>>,
    frame: Option<ObjectFrame>,
}

impl PartialScan {
    /// Checks a TSDF: dims must be 32³ and no value NaN or +∞ (−∞ means unknown).
    pub fn new(sdf: Grid<f32>, frame: Option<ObjectFrame>) -> Result<Self, ObservationError> {
        let d = COARSE_DIM;
        if sdf.dims() != [d, d, d] {
            return Err(ObservationError::Invalid(format!(
                "dims: the TSDF must be {d}×{d}×{d}, got {:?}",
                sdf.dims()
            )));
        }
        check_tsdf_values(&sdf, "data")?;
        Ok(Self {
            sdf,
            fine: Vec::new(),
            frame,
        })
    }

    /// Adds an observation of the same box at a finer level (64³ or 128³: the depth
    /// frames fused again at that resolution), distances in that level's voxels. The
    /// synthesis keeps it as the constraint of its level (docs/design.md §5a). An
    /// observation of a level given twice replaces the first.
    pub fn with_observation(mut self, sdf: Grid<f32>) -> Result<Self, ObservationError> {
        let dims = sdf.dims();
        let dim = dims[0];
        if dims != [dim; 3] || !LEVELS[1..].contains(&dim) {
            return Err(ObservationError::Invalid(format!(
                "dims: a fine observation must be one of {:?} per side (a cube), got {dims:?}",
                &LEVELS[1..]
            )));
        }
        check_tsdf_values(&sdf, "data")?;
        self.fine.retain(|g| g.dims()[0] != dim);
        self.fine.push(sdf);
        self.fine.sort_by_key(|g| g.dims()[0]);
        Ok(self)
    }

    /// The TSDF.
    pub fn sdf(&self) -> &Grid<f32> {
        &self.sdf
    }

    /// The observation at `dim` voxels per side: the 32³ TSDF for 32, a fused finer
    /// level when the scan has one ([`PartialScan::with_observation`]).
    pub fn observation(&self, dim: usize) -> Option<&Grid<f32>> {
        if dim == COARSE_DIM {
            return Some(&self.sdf);
        }
        self.fine.iter().find(|g| g.dims()[0] == dim)
    }

    /// The finest level observed (32 for a TSDF input).
    pub fn finest_observed(&self) -> usize {
        self.fine.last().map_or(COARSE_DIM, |g| g.dims()[0])
    }

    /// The world frame, if any.
    pub fn frame(&self) -> Option<&ObjectFrame> {
        self.frame.as_ref()
    }

    /// Number of observed (known) voxels.
    pub fn known_voxels(&self) -> usize {
        self.sdf
            .data()
            .iter()
            .filter(|&&v| crate::conventions::is_known(v))
            .count()
    }
}

/// What `scan` observed at level `dim`: its own observation of that level when it has
/// one (depth frames fused at `dim`), else the finest coarser one, resampled
/// ([`ObservedLevel::from_tsdf`]).
pub fn observed_level(scan: &PartialScan, dim: usize) -> Result<ObservedLevel, ObservationError> {
    let source = LEVELS
        .iter()
        .rev()
        .filter(|&&d| d <= dim)
        .find_map(|&d| scan.observation(d))
        .unwrap_or(scan.sdf());
    ObservedLevel::from_tsdf(source, dim)
}

/// Rejects NaN and +∞ (−∞ means unknown); the message names the voxel under `field`.
fn check_tsdf_values(sdf: &Grid<f32>, field: &str) -> Result<(), ObservationError> {
    if let Some((i, v)) = sdf
        .data()
        .iter()
        .enumerate()
        .find(|(_, v)| v.is_nan() || **v == f32::INFINITY)
    {
        let [x, y, z] = crate::conventions::unlinear_index(sdf.dims(), i);
        return Err(ObservationError::Invalid(format!(
            "{field}: voxel ({x}, {y}, {z}) is {v}; values must be finite (or -inf for unknown)"
        )));
    }
    Ok(())
}

/// The observed surface of a TSDF as a mesh in the object frame: the isosurface at
/// [`ISO_LEVEL`] of `min(|sdf|, 3)` over the known voxels (unknown voxels count as far).
pub fn observed_surface(sdf: &Grid<f32>) -> Mesh {
    let g = sdf.map(|&v| {
        if crate::conventions::is_known(v) {
            crate::conventions::input_distance(v)
        } else {
            TRUNCATION
        }
    });
    marching_cubes_in_frame(&g, ISO_LEVEL)
}
