//! The procedural shape generator: the default shape database and training set.
//!
//! Eight classes ([`crate::conventions::CLASSES`]), each a parametric assembly of closed
//! primitives ([`primitives`]) with wide structural and continuous variation, built in
//! metres (y up, front facing +z) and then normalised into the object frame
//! ([`Mesh::normalize_to_object_frame`]: bounding box fitted to 26 voxels, centred in
//! the 32³ cube). A `(class, seed)` pair determines the shape exactly.
//!
//! Every class is a mix of named sub-types ([`subtypes`], `shapecomplete shapes --list`;
//! one of each: `shapes --class all --subtypes`, contact sheet `docs/shapes.png`): 128
//! in all, 20 airplanes, 21 cars, 26 boats (the classes with no real-mesh data), 14
//! chairs, 15 tables, 8 sofas, 12 lamps and 12 cabinets, drawn with balanced
//! frequencies ([`subtype_frequencies`]); [`generate_subtype`] builds one sub-type
//! directly.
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
    /// The sub-type name is not one of the class's [`subtypes`].
    #[error("unknown {class} sub-type {name:?}; valid sub-types: {valid}")]
    UnknownSubtype {
        /// The class.
        class: String,
        /// The name asked for.
        name: String,
        /// The class's valid sub-type names, comma separated.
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
    let mesh = build(name, &mut rng).ok_or_else(|| ShapeError::NotImplemented(name.to_string()))?;
    Ok(on_the_floor(mesh))
}

/// `mesh` moved vertically so that its lowest point is at y = 0 (a part such as a
/// rocker or a caster may reach a little below the floor the generator built on).
fn on_the_floor(mut mesh: Mesh) -> Mesh {
    if let Some((lo, _)) = mesh.bounds() {
        for p in &mut mesh.positions {
            p[1] -= lo[1];
        }
    }
    mesh
}

/// Runs the generator of class `name`, or `None` when the class has none.
fn build(name: &str, rng: &mut Rng) -> Option<Mesh> {
    let (_, weights, _) = table_of(name)?;
    let kind = extra::pick_weighted(rng, weights);
    build_kind(name, kind, rng)
}

/// Runs the generator of sub-type `kind` of class `name`.
fn build_kind(name: &str, kind: usize, rng: &mut Rng) -> Option<Mesh> {
    let (_, _, generate_kind) = table_of(name)?;
    Some(generate_kind(kind, rng))
}

/// A class's sub-type names, their relative frequencies and the generator of one
/// sub-type.
type ClassTable = (
    &'static [&'static str],
    &'static [f32],
    fn(usize, &mut Rng) -> Mesh,
);

fn entry(
    names: &'static [&'static str],
    weights: &'static [f32],
    generate_kind: fn(usize, &mut Rng) -> Mesh,
) -> ClassTable {
    (names, weights, generate_kind)
}

fn table_of(name: &str) -> Option<ClassTable> {
    Some(match name {
        "chair" => entry(&chair::SUBTYPES, &chair::WEIGHTS, chair::generate_kind),
        "table" => entry(&table::SUBTYPES, &table::WEIGHTS, table::generate_kind),
        "sofa" => entry(&sofa::SUBTYPES, &sofa::WEIGHTS, sofa::generate_kind),
        "lamp" => entry(&lamp::SUBTYPES, &lamp::WEIGHTS, lamp::generate_kind),
        "airplane" => entry(
            &airplane::SUBTYPES,
            &airplane::WEIGHTS,
            airplane::generate_kind,
        ),
        "car" => entry(&car::SUBTYPES, &car::WEIGHTS, car::generate_kind),
        "cabinet" => entry(
            &cabinet::SUBTYPES,
            &cabinet::WEIGHTS,
            cabinet::generate_kind,
        ),
        "boat" => entry(&boat::SUBTYPES, &boat::WEIGHTS, boat::generate_kind),
        _ => return None,
    })
}

fn class_table(class: &str) -> Result<ClassTable, ShapeError> {
    if class_id(class).is_none() {
        return Err(ShapeError::UnknownClass {
            name: class.to_string(),
            valid: valid_list(),
        });
    }
    table_of(class).ok_or_else(|| ShapeError::NotImplemented(class.to_string()))
}

/// The sub-type names of class `class` (structurally distinct kinds of the class, e.g.
/// `"sedan"`, `"pickup"`, `"bus"` for cars), in a fixed order.
pub fn subtypes(class: &str) -> Result<&'static [&'static str], ShapeError> {
    Ok(class_table(class)?.0)
}

/// The relative frequency of each of [`subtypes`]`(class)` in [`generate`], normalised
/// to sum to 1.
pub fn subtype_frequencies(class: &str) -> Result<Vec<f32>, ShapeError> {
    let w = class_table(class)?.1;
    let total: f32 = w.iter().sum();
    Ok(w.iter().map(|x| x / total).collect())
}

/// The sub-type that [`generate`]`(class, seed)` builds.
pub fn subtype_of(class: &str, seed: u64) -> Result<&'static str, ShapeError> {
    let (names, weights, _) = class_table(class)?;
    let id = class_id(class).unwrap_or_default();
    let mut rng = Rng::derive(seed, &[id as u64]);
    Ok(names[extra::pick_weighted(&mut rng, weights)])
}

/// Generates a shape of sub-type `subtype` (one of [`subtypes`]`(class)`) of class
/// `class` for `seed`, in the object frame. The continuous parameters come from a stream
/// of its own, so `(class, subtype, seed)` determines the shape.
pub fn generate_subtype(class: &str, subtype: &str, seed: u64) -> Result<Mesh, ShapeError> {
    let mut mesh = generate_subtype_world(class, subtype, seed)?;
    mesh.validate()?;
    mesh.normalize_to_object_frame()?;
    Ok(mesh)
}

/// [`generate_subtype`] in world units (metres, y up, standing on y = 0, front +z).
pub fn generate_subtype_world(class: &str, subtype: &str, seed: u64) -> Result<Mesh, ShapeError> {
    let (names, _, generate_kind) = class_table(class)?;
    let kind =
        names
            .iter()
            .position(|n| *n == subtype)
            .ok_or_else(|| ShapeError::UnknownSubtype {
                class: class.to_string(),
                name: subtype.to_string(),
                valid: names.join(", "),
            })?;
    let id = class_id(class).unwrap_or_default();
    let mut rng = Rng::derive(seed, &[id as u64, 0x5b7e, kind as u64]);
    Ok(on_the_floor(generate_kind(kind, &mut rng)))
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

    /// A sane triangle count, inside the margins, centred, longest side the object extent.
    fn assert_in_the_object_frame(m: &Mesh, what: &str) {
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
    }

    #[test]
    fn shapes_are_valid_closed_and_fill_the_object_cube() {
        for class in FURNITURE {
            for seed in 0..60u64 {
                let m = generate(class, seed).unwrap();
                let what = format!("{class} seed {seed}");
                m.validate().unwrap();
                assert_in_the_object_frame(&m, &what);
                // A union of closed, outward parts: every edge shared by two triangles
                // with opposite directions, and positive volume.
                assert!(is_closed(&m), "{what}: not closed");
                assert!(signed_volume(&m) > 0.0, "{what}: not outward");
            }
        }
    }

    #[test]
    fn world_shapes_stand_on_the_floor_at_real_sizes() {
        // (class, smallest and largest plausible longest side in metres; high-back
        // office chairs reach 1.36 m, pool tables 2.8 m)
        let sizes = [
            ("chair", 0.35, 1.4),
            ("table", 0.4, 2.85),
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

    /// Smallest triangle area accepted, in object-frame voxels² (a 32³ cube; real
    /// triangles of the generator are ≳ 1e-4).
    const MIN_AREA: f64 = 1e-7;

    fn triangle_area(m: &Mesh, t: [u32; 3]) -> f64 {
        let [a, b, c] = t.map(|i| m.positions[i as usize].map(f64::from));
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
    }

    #[test]
    fn every_subtype_of_every_class_is_closed_outward_and_in_the_frame() {
        let mut total = 0usize;
        for class in CLASSES {
            let names = subtypes(class).unwrap();
            assert!(names.len() >= 6, "{class}: only {} sub-types", names.len());
            for name in names {
                let mut previous: Option<Mesh> = None;
                for seed in 0..20u64 {
                    let what = format!("{class}/{name} seed {seed}");
                    let m = generate_subtype(class, name, seed).unwrap();
                    m.validate().unwrap();
                    assert_in_the_object_frame(&m, &what);
                    assert!(is_closed(&m), "{what}: not closed");
                    assert!(signed_volume(&m) > 0.0, "{what}: not outward");
                    let degenerate = m
                        .triangles
                        .iter()
                        .filter(|t| triangle_area(&m, **t) < MIN_AREA)
                        .count();
                    assert_eq!(degenerate, 0, "{what}: {degenerate} degenerate triangles");
                    // Continuous variation: consecutive seeds give different meshes.
                    assert!(
                        previous.as_ref() != Some(&m),
                        "{what}: same as the seed before"
                    );
                    previous = Some(m);
                    total += 1;
                }
            }
        }
        assert!(total >= 20 * 100, "{total}");
    }

    #[test]
    fn subtype_names_are_unique_and_lookups_name_the_field() {
        for class in CLASSES {
            let names = subtypes(class).unwrap();
            let set: std::collections::BTreeSet<_> = names.iter().collect();
            assert_eq!(set.len(), names.len(), "{class}: duplicate sub-type names");
            let f = subtype_frequencies(class).unwrap();
            assert_eq!(f.len(), names.len());
            assert!((f.iter().sum::<f32>() - 1.0).abs() < 1e-4);
            // Balanced: no sub-type is more than 4× as frequent as another.
            let (lo, hi) = f
                .iter()
                .fold((1.0f32, 0.0f32), |(a, b), &x| (a.min(x), b.max(x)));
            assert!(hi <= 4.0 * lo, "{class}: frequencies {lo}..{hi}");
            let a = generate_subtype(class, names[0], 4).unwrap();
            assert_eq!(a, generate_subtype(class, names[0], 4).unwrap());
            assert_ne!(a, generate_subtype(class, names[0], 5).unwrap());
        }
        let e = generate_subtype("car", "hovercraft", 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("hovercraft") && e.contains("sedan") && e.contains("car"),
            "{e}"
        );
        let e = subtypes("spaceship").unwrap_err().to_string();
        assert!(e.contains("spaceship") && e.contains("chair"), "{e}");
    }

    #[test]
    fn the_class_mix_draws_every_subtype_at_its_frequency() {
        for class in CLASSES {
            let names = subtypes(class).unwrap();
            let f = subtype_frequencies(class).unwrap();
            let n = 3000u64;
            let mut seen = vec![0usize; names.len()];
            for seed in 0..n {
                let st = subtype_of(class, seed).unwrap();
                seen[names.iter().position(|x| *x == st).unwrap()] += 1;
            }
            for (k, &c) in seen.iter().enumerate() {
                let expected = n as f32 * f[k];
                assert!(
                    (c as f32 - expected).abs() < 0.3 * expected + 10.0,
                    "{class}/{}: {c} draws vs {expected}",
                    names[k]
                );
            }
        }
        // subtype_of names what generate builds: regenerating that sub-type from the
        // class stream gives the same mesh.
        for seed in 0..6u64 {
            let st = subtype_of("car", seed).unwrap();
            let names = subtypes("car").unwrap();
            let kind = names.iter().position(|x| *x == st).unwrap();
            let mut rng = Rng::derive(seed, &[class_id("car").unwrap() as u64]);
            assert_eq!(super::extra::pick_weighted(&mut rng, &car::WEIGHTS), kind);
            let mut m = car::generate_kind(kind, &mut rng);
            m.normalize_to_object_frame().unwrap();
            assert_eq!(m, generate("car", seed).unwrap());
        }
    }
}
