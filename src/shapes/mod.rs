//! The procedural shape generator: the default shape database and training set.
//!
//! Eight classes ([`crate::conventions::CLASSES`]), each a parametric assembly of closed
//! primitives ([`primitives`]) with wide structural and continuous variation, built in
//! metres (y up, front facing +z) and then normalised into the object frame
//! ([`Mesh::normalize_to_object_frame`]: bounding box fitted to 26 voxels, centred in
//! the 32³ cube). A `(class, seed)` pair determines the shape exactly.
//!
//! Generated meshes are unions of closed, outward-oriented parts that may
//! interpenetrate; they carry no normals.

pub mod primitives;

use crate::conventions::{CLASSES, class_id};
use crate::mesh::{Mesh, MeshError};
use crate::rng::Rng;

/// Errors of the shape generator.
#[derive(Debug, thiserror::Error)]
pub enum ShapeError {
    /// The class name is not one of [`CLASSES`].
    #[error("unknown shape class {name:?}; valid classes: {valid}")]
    UnknownClass {
        /// The name asked for.
        name: String,
        /// The valid class names, comma separated.
        valid: String,
    },
    /// The class id is out of range.
    #[error("unknown shape class id {id}; valid ids are 0..{count} ({valid})")]
    UnknownClassId {
        /// The id asked for.
        id: usize,
        /// Number of classes.
        count: usize,
        /// The valid class names in id order, comma separated.
        valid: String,
    },
    /// The class exists but its generator is not available in this build.
    #[error("shape class {0:?} has no generator yet")]
    NotImplemented(String),
    /// The generator produced a mesh that cannot be normalised (a bug).
    #[error("generated mesh is invalid: {0}")]
    Mesh(#[from] MeshError),
}

fn valid_list() -> String {
    CLASSES.join(", ")
}

/// Generates the shape of class `class` (a name from [`CLASSES`]) for `seed`, in the
/// object frame.
pub fn generate(class: &str, seed: u64) -> Result<Mesh, ShapeError> {
    let id = class_id(class).ok_or_else(|| ShapeError::UnknownClass {
        name: class.to_string(),
        valid: valid_list(),
    })?;
    generate_class(id, seed)
}

/// Generates the shape of class id `class_id` (index into [`CLASSES`]) for `seed`, in the
/// object frame.
pub fn generate_class(class_id: usize, seed: u64) -> Result<Mesh, ShapeError> {
    let mut mesh = generate_world(class_id, seed)?;
    mesh.validate()?;
    mesh.normalize_to_object_frame()?;
    Ok(mesh)
}

/// Generates the shape of class id `class_id` for `seed` in world units (metres, y up,
/// standing on y = 0, front facing +z), before normalisation into the object frame.
pub fn generate_world(class_id: usize, seed: u64) -> Result<Mesh, ShapeError> {
    let name = CLASSES
        .get(class_id)
        .ok_or_else(|| ShapeError::UnknownClassId {
            id: class_id,
            count: CLASSES.len(),
            valid: valid_list(),
        })?;
    let mut rng = Rng::derive(seed, &[class_id as u64]);
    build(name, &mut rng).ok_or_else(|| ShapeError::NotImplemented(name.to_string()))
}

/// Runs the generator of class `name`, or `None` when the class has none.
fn build(name: &str, rng: &mut Rng) -> Option<Mesh> {
    let _ = rng;
    match name {
        "chair" => None,
        "table" => None,
        "sofa" => None,
        "lamp" => None,
        "airplane" => None,
        "car" => None,
        "cabinet" => None,
        "boat" => None,
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_classes_are_errors_that_list_the_valid_ones() {
        let e = generate("spaceship", 1).unwrap_err().to_string();
        assert!(
            e.contains("spaceship") && e.contains("chair") && e.contains("boat"),
            "{e}"
        );
        let e = generate_class(8, 1).unwrap_err().to_string();
        assert!(e.contains('8') && e.contains("airplane"), "{e}");
    }
}
