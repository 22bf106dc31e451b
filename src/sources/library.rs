//! A mesh library on disk, laid out like ShapeNet: one folder per class, one mesh per
//! model.
//!
//! Accepted layouts under `<root>/<class>/`:
//!
//! * `<model>.<ext>` with `ext` one of obj, ply, off, stl (any case);
//! * `<model>/models/model_normalized.obj` (ShapeNetCore v2);
//! * `<model>/model.obj` (ShapeNetCore v1), or `<model>/model.<ext>` for the other
//!   formats.
//!
//! Class folders named by a ShapeNet synset id of one of the built-in classes
//! (`03001627` → `chair`, …, see [`shapenet_class_name`]) are reported under the class
//! name, so a ShapeNet download and the generator's classes line up. Hidden entries
//! (starting with `.`) are skipped. Scanning only lists files; meshes are read by
//! [`MeshLibrary::load`], one entry at a time, so one broken file fails only its own
//! load. Folders that cannot be listed are recorded in [`MeshLibrary::problems`].
//! Imports: `mesh`.

use std::path::{Path, PathBuf};

use crate::mesh::io::{MeshIoError, load_mesh};
use crate::mesh::{Mesh, MeshFormat};

/// ShapeNetCore synset ids of the 3D-EPN classes, by class name.
const SHAPENET_SYNSETS: [(&str, &str); 8] = [
    ("03001627", "chair"),
    ("04379243", "table"),
    ("04256520", "sofa"),
    ("03636649", "lamp"),
    ("02691156", "airplane"),
    ("02958343", "car"),
    ("02933112", "cabinet"),
    ("04530566", "boat"),
];

/// The class name of a ShapeNetCore synset id, for the eight 3D-EPN classes
/// (`04530566`, "watercraft", is `boat`).
pub fn shapenet_class_name(synset: &str) -> Option<&'static str> {
    SHAPENET_SYNSETS
        .iter()
        .find(|(s, _)| *s == synset)
        .map(|(_, c)| *c)
}

/// One model of the library.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LibraryEntry {
    /// Class name (the folder name, or the class a ShapeNet synset folder stands for).
    pub class: String,
    /// Model id: the file stem, or the model folder's name in the ShapeNet layouts.
    pub model_id: String,
    /// The mesh file.
    pub path: PathBuf,
}

/// Errors opening a library or loading one of its meshes.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("mesh library {}: {source}", .root.display())]
    Root {
        root: PathBuf,
        source: std::io::Error,
    },
    #[error("mesh library {} is not a folder", .root.display())]
    NotADirectory { root: PathBuf },
    #[error(transparent)]
    Mesh(#[from] MeshIoError),
    #[error("{}: the mesh has a zero-size bounding box, it cannot be fitted into the object frame", .path.display())]
    Degenerate { path: PathBuf },
}

/// The models found under a library root, sorted by (class, model id, path).
#[derive(Debug, Clone)]
pub struct MeshLibrary {
    root: PathBuf,
    entries: Vec<LibraryEntry>,
    classes: Vec<String>,
    problems: Vec<(PathBuf, String)>,
}

impl MeshLibrary {
    /// Scans `root` for `<class>/<model>` meshes (see the module docs). Fails only when
    /// `root` itself cannot be listed; an empty library is not an error.
    pub fn open(root: impl AsRef<Path>) -> Result<MeshLibrary, LibraryError> {
        let root = root.as_ref().to_path_buf();
        let meta = std::fs::metadata(&root).map_err(|source| LibraryError::Root {
            root: root.clone(),
            source,
        })?;
        if !meta.is_dir() {
            return Err(LibraryError::NotADirectory { root });
        }
        let class_dirs = list_dir(&root).map_err(|source| LibraryError::Root {
            root: root.clone(),
            source,
        })?;
        let mut entries = Vec::new();
        let mut problems = Vec::new();
        for (name, path) in class_dirs {
            if !path.is_dir() {
                continue;
            }
            let class = shapenet_class_name(&name)
                .map(str::to_string)
                .unwrap_or(name);
            match list_dir(&path) {
                Ok(items) => scan_class(&class, items, &mut entries, &mut problems),
                Err(e) => problems.push((path, e.to_string())),
            }
        }
        entries.sort();
        // One entry per (class, model id): a model present in several formats (or in a
        // synset folder and a named folder) keeps the first in sorted order, which with
        // the format preference applied in `scan_class` is deterministic.
        entries.dedup_by(|b, a| {
            let dup = a.class == b.class && a.model_id == b.model_id;
            if dup {
                problems.push((
                    b.path.clone(),
                    format!("duplicate of model {} in {}", a.model_id, a.path.display()),
                ));
            }
            dup
        });
        let mut classes: Vec<String> = entries.iter().map(|e| e.class.clone()).collect();
        classes.dedup();
        problems.sort();
        Ok(MeshLibrary {
            root,
            entries,
            classes,
            problems,
        })
    }

    /// The folder the library was opened on.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// All entries, sorted by class, then model id.
    pub fn entries(&self) -> &[LibraryEntry] {
        &self.entries
    }

    /// Number of models.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no model was found.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The classes that have at least one model, sorted.
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// The entries of one class (empty for an unknown class), sorted by model id.
    pub fn entries_of(&self, class: &str) -> &[LibraryEntry] {
        let start = self.entries.partition_point(|e| e.class.as_str() < class);
        let end = self.entries.partition_point(|e| e.class.as_str() <= class);
        &self.entries[start..end]
    }

    /// Paths that were skipped while scanning, with the reason (folders that could not be
    /// listed, duplicate models).
    pub fn problems(&self) -> &[(PathBuf, String)] {
        &self.problems
    }

    /// Reads an entry's mesh and moves it into the object frame
    /// ([`Mesh::normalize_to_object_frame`]: bounding box fitted into the cube with the
    /// 3-voxel margin, centred). Errors name the file.
    pub fn load(&self, entry: &LibraryEntry) -> Result<Mesh, LibraryError> {
        load_normalized(&entry.path)
    }
}

/// Reads a mesh file and moves it into the object frame; errors name the file.
pub fn load_normalized(path: &Path) -> Result<Mesh, LibraryError> {
    let mut mesh = load_mesh(path)?;
    mesh.normalize_to_object_frame()
        .map_err(|_| LibraryError::Degenerate {
            path: path.to_path_buf(),
        })?;
    Ok(mesh)
}

/// Non-hidden entries of a folder as (name, path), sorted by name. Names that are not
/// valid UTF-8 are skipped.
fn list_dir(dir: &Path) -> std::io::Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    for item in std::fs::read_dir(dir)? {
        let item = item?;
        let Ok(name) = item.file_name().into_string() else {
            continue;
        };
        if name.starts_with('.') {
            continue;
        }
        out.push((name, item.path()));
    }
    out.sort();
    Ok(out)
}

/// Format preference when a model exists in several formats (OBJ first).
fn format_rank(path: &Path) -> usize {
    MeshFormat::from_path(path)
        .and_then(|f| MeshFormat::READABLE.iter().position(|g| *g == f))
        .unwrap_or(usize::MAX)
}

fn scan_class(
    class: &str,
    items: Vec<(String, PathBuf)>,
    entries: &mut Vec<LibraryEntry>,
    problems: &mut Vec<(PathBuf, String)>,
) {
    // Collect candidates, then keep the preferred format per model id.
    let mut found: Vec<(String, usize, PathBuf)> = Vec::new();
    for (name, path) in items {
        if path.is_dir() {
            if let Some(file) = model_file_in(&path) {
                found.push((name, 0, file));
            }
            continue;
        }
        if MeshFormat::from_path(&path).is_some_and(MeshFormat::can_read) {
            let stem = Path::new(&name)
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or(&name)
                .to_string();
            if stem.is_empty() {
                continue;
            }
            let rank = format_rank(&path);
            found.push((stem, rank, path));
        }
    }
    found.sort();
    let mut last: Option<String> = None;
    for (model_id, _, path) in found {
        if last.as_deref() == Some(model_id.as_str()) {
            problems.push((
                path,
                format!("model {model_id} of class {class} is also present in a preferred format"),
            ));
            continue;
        }
        last = Some(model_id.clone());
        entries.push(LibraryEntry {
            class: class.to_string(),
            model_id,
            path,
        });
    }
}

/// The mesh file of a ShapeNet-style model folder, if it has one:
/// `models/model_normalized.obj` (v2), then `model.obj` (v1), then `model.<ext>`.
fn model_file_in(dir: &Path) -> Option<PathBuf> {
    let v2 = dir.join("models").join("model_normalized.obj");
    if v2.is_file() {
        return Some(v2);
    }
    MeshFormat::READABLE
        .iter()
        .map(|f| dir.join(format!("model.{}", f.name())))
        .find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    const TETRA_OBJ: &str =
        "v 0 0 0\nv 2 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    const TETRA_OFF: &str =
        "OFF\n4 4 0\n0 0 0\n4 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

    fn write(path: &Path, text: &str) {
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, text).unwrap();
    }

    #[test]
    fn scans_layouts_sorts_and_loads_into_the_object_frame() {
        let dir = tempfile::tempdir().unwrap();
        let r = dir.path();
        write(&r.join("table/t2.OBJ"), TETRA_OBJ);
        write(&r.join("table/t1.off"), TETRA_OFF);
        write(&r.join("table/notes.txt"), "not a mesh");
        write(&r.join("table/.hidden.obj"), TETRA_OBJ);
        write(
            &r.join("03001627/abc123/models/model_normalized.obj"),
            TETRA_OBJ,
        );
        write(&r.join("03001627/abc123/model.obj"), "garbage"); // v2 file preferred
        write(&r.join("03001627/def456/model.obj"), TETRA_OBJ);
        write(&r.join("03001627/empty_model/readme"), "nothing here");
        write(
            &r.join("lamp/broken.ply"),
            "ply\nformat ascii 1.0\nelement vertex 2\n",
        );
        write(&r.join("lamp/dup.obj"), TETRA_OBJ);
        write(&r.join("lamp/dup.stl"), "solid x\nendsolid x\n");
        write(&r.join("stray.obj"), TETRA_OBJ); // not in a class folder

        let lib = MeshLibrary::open(r).unwrap();
        assert_eq!(lib.classes(), ["chair", "lamp", "table"]);
        let ids: Vec<(&str, &str)> = lib
            .entries()
            .iter()
            .map(|e| (e.class.as_str(), e.model_id.as_str()))
            .collect();
        assert_eq!(
            ids,
            [
                ("chair", "abc123"),
                ("chair", "def456"),
                ("lamp", "broken"),
                ("lamp", "dup"),
                ("table", "t1"),
                ("table", "t2")
            ]
        );
        assert!(
            lib.entries_of("chair")[0]
                .path
                .ends_with("models/model_normalized.obj")
        );
        assert!(lib.entries_of("lamp")[1].path.ends_with("dup.obj"));
        assert!(lib.entries_of("sofa").is_empty());
        assert_eq!(lib.entries_of("table").len(), 2);
        assert_eq!(lib.problems().len(), 1, "{:?}", lib.problems());
        assert!(lib.problems()[0].0.ends_with("dup.stl"));

        // Loads normalise into the object frame: largest side 26 voxels, centred at 16.
        let m = lib.load(&lib.entries_of("table")[0]).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[0] - lo[0] - 26.0).abs() < 1e-4 && (lo[0] - 3.0).abs() < 1e-4);
        assert!(((lo[1] + hi[1]) * 0.5 - 16.0).abs() < 1e-4);
        assert_eq!(m.triangle_count(), 4);

        // A broken file fails its own load with its name; the others still load.
        let err = lib
            .load(&lib.entries_of("lamp")[0])
            .unwrap_err()
            .to_string();
        assert!(err.contains("broken.ply") && err.contains("PLY"), "{err}");
        for e in lib.entries().iter().filter(|e| e.model_id != "broken") {
            lib.load(e).unwrap();
        }
        // Deterministic: a second scan gives the same list.
        assert_eq!(MeshLibrary::open(r).unwrap().entries(), lib.entries());
    }

    #[test]
    fn degenerate_meshes_and_bad_roots_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let r = dir.path();
        write(
            &r.join("car/flat.obj"),
            "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n",
        );
        let lib = MeshLibrary::open(r).unwrap();
        let err = lib.load(&lib.entries()[0]).unwrap_err();
        assert!(matches!(err, LibraryError::Degenerate { .. }));
        assert!(err.to_string().contains("flat.obj"));

        let missing = MeshLibrary::open(r.join("nope")).unwrap_err().to_string();
        assert!(missing.contains("nope"), "{missing}");
        let file = MeshLibrary::open(r.join("car/flat.obj")).unwrap_err();
        assert!(matches!(file, LibraryError::NotADirectory { .. }));
        let empty = tempfile::tempdir().unwrap();
        assert!(MeshLibrary::open(empty.path()).unwrap().is_empty());
    }

    #[test]
    fn synset_names() {
        assert_eq!(shapenet_class_name("04530566"), Some("boat"));
        assert_eq!(shapenet_class_name("02691156"), Some("airplane"));
        assert_eq!(shapenet_class_name("12345678"), None);
        for (_, c) in SHAPENET_SYNSETS {
            assert!(crate::conventions::class_id(c).is_some());
        }
    }
}
