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

pub mod airplane;
pub mod boat;
pub mod cabinet;
pub mod car;
pub mod chair;
pub mod extra;
pub mod lamp;
pub mod primitives;
pub mod sofa;
pub mod table;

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
    match name {
        "chair" => Some(chair::generate(rng)),
        "table" => Some(table::generate(rng)),
        "sofa" => Some(sofa::generate(rng)),
        "lamp" => Some(lamp::generate(rng)),
        "airplane" => Some(airplane::generate(rng)),
        "car" => Some(car::generate(rng)),
        "cabinet" => Some(cabinet::generate(rng)),
        "boat" => Some(boat::generate(rng)),
        _ => None,
    }
}

/// Index drawn with probability proportional to `weights` (non-negative, not all zero;
/// otherwise the first index).
pub(crate) fn choose_weighted(rng: &mut Rng, weights: &[f32]) -> usize {
    let total: f32 = weights.iter().map(|w| w.max(0.0)).sum();
    if total.is_nan() || total <= 0.0 {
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

#[cfg(test)]
mod tests {
    use super::primitives::{is_closed, signed_volume};
    use super::*;
    use crate::conventions::{FRAME_SIZE, MARGIN_VOXELS, OBJECT_EXTENT};

    /// The classes whose generators live in this module's files (chair, table, sofa,
    /// cabinet); the other four are checked by their own tests.
    const FURNITURE: [&str; 4] = ["chair", "table", "sofa", "cabinet"];

    #[test]
    fn unknown_classes_are_errors_that_list_the_valid_ones() {
        let e = generate("spaceship", 1).unwrap_err().to_string();
        assert!(
            e.contains("spaceship") && e.contains("chair") && e.contains("boat"),
            "{e}"
        );
        let e = generate_class(8, 1).unwrap_err().to_string();
        assert!(e.contains('8') && e.contains("airplane"), "{e}");
        assert!(matches!(
            generate("Chair", 0),
            Err(ShapeError::UnknownClass { .. })
        ));
    }

    #[test]
    fn same_class_and_seed_give_the_same_mesh_and_seeds_differ() {
        for class in FURNITURE {
            for seed in [0u64, 7, 123_456_789] {
                let a = generate(class, seed).unwrap();
                let b = generate(class, seed).unwrap();
                assert_eq!(a, b, "{class} seed {seed} not deterministic");
            }
            let meshes: Vec<Mesh> = (0..12).map(|s| generate(class, s).unwrap()).collect();
            for i in 0..meshes.len() {
                for j in i + 1..meshes.len() {
                    assert_ne!(
                        meshes[i], meshes[j],
                        "{class}: seeds {i} and {j} gave the same mesh"
                    );
                }
            }
            // The class id is part of the stream: the same seed differs across classes.
            let id = class_id(class).unwrap();
            assert_eq!(generate_class(id, 5).unwrap(), generate(class, 5).unwrap());
        }
        assert_ne!(generate("chair", 3).unwrap(), generate("table", 3).unwrap());
    }

    #[test]
    fn shapes_are_valid_closed_and_fill_the_object_cube() {
        for class in FURNITURE {
            for seed in 0..60u64 {
                let m = generate(class, seed).unwrap();
                let what = format!("{class} seed {seed}");
                m.validate().unwrap();
                let n = m.triangle_count();
                assert!((24..=20_000).contains(&n), "{what}: {n} triangles");
                let (lo, hi) = m.bounds().unwrap();
                let mut longest = 0.0f32;
                for a in 0..3 {
                    assert!(lo[a] >= MARGIN_VOXELS - 1e-3, "{what}: min {lo:?}");
                    assert!(
                        hi[a] <= FRAME_SIZE - MARGIN_VOXELS + 1e-3,
                        "{what}: max {hi:?}"
                    );
                    assert!(
                        (lo[a] + hi[a] - FRAME_SIZE).abs() < 1e-3,
                        "{what}: not centred"
                    );
                    longest = longest.max(hi[a] - lo[a]);
                }
                assert!(
                    (longest - OBJECT_EXTENT).abs() < 1e-3,
                    "{what}: longest side {longest}"
                );
                // A union of closed, outward parts: every edge shared by two triangles
                // with opposite directions, and positive volume.
                assert!(is_closed(&m), "{what}: not closed");
                assert!(signed_volume(&m) > 0.0, "{what}: not outward");
            }
        }
    }

    #[test]
    fn world_shapes_stand_on_the_floor_at_real_sizes() {
        // (class, smallest and largest plausible longest side in metres)
        let sizes = [
            ("chair", 0.35, 1.3),
            ("table", 0.4, 2.5),
            ("sofa", 0.6, 3.8),
            ("cabinet", 0.4, 2.4),
        ];
        for (class, min_len, max_len) in sizes {
            let id = class_id(class).unwrap();
            for seed in 0..40u64 {
                let m = generate_world(id, seed).unwrap();
                let (lo, hi) = m.bounds().unwrap();
                assert!(
                    lo[1].abs() < 0.01,
                    "{class} seed {seed}: floor at {}",
                    lo[1]
                );
                let longest = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f32::max);
                assert!(
                    (min_len..=max_len).contains(&longest),
                    "{class} seed {seed}: longest side {longest} m"
                );
                // Front faces +z: the shapes are symmetric in x up to sectional sofas.
                if class != "sofa" {
                    assert!(
                        (lo[0] + hi[0]).abs() < 0.02,
                        "{class} seed {seed}: not centred in x"
                    );
                }
            }
        }
    }

    #[test]
    fn classes_vary_in_proportion_and_structure() {
        for class in FURNITURE {
            let mut aspects = Vec::new();
            let mut counts = std::collections::BTreeSet::new();
            for seed in 0..64u64 {
                let m = generate(class, seed).unwrap();
                let (lo, hi) = m.bounds().unwrap();
                aspects.push((hi[1] - lo[1]) / (hi[0] - lo[0]).max(hi[2] - lo[2]));
                counts.insert(m.triangle_count());
            }
            let min = aspects.iter().copied().fold(f32::INFINITY, f32::min);
            let max = aspects.iter().copied().fold(0.0, f32::max);
            assert!(
                max / min > 2.0,
                "{class}: height/width ratios only span {min}..{max}"
            );
            assert!(
                counts.len() >= 24,
                "{class}: only {} distinct triangle counts",
                counts.len()
            );
        }
    }

    #[test]
    fn weighted_choice_follows_the_weights() {
        let mut rng = Rng::new(3);
        let mut hist = [0usize; 3];
        for _ in 0..30_000 {
            hist[choose_weighted(&mut rng, &[0.2, 0.0, 0.8])] += 1;
        }
        assert_eq!(hist[1], 0);
        assert!((hist[0] as f32 / 30_000.0 - 0.2).abs() < 0.02, "{hist:?}");
        assert_eq!(choose_weighted(&mut rng, &[0.0, 0.0]), 0);
        assert_eq!(choose_weighted(&mut rng, &[]), 0);
    }
}
