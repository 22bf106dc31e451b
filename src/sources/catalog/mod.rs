//! Sweet Home 3D furniture catalogs → a real-mesh library (`<class>/<model>.obj`, the
//! layout [`crate::sources::library`] reads), with the library's fixed split
//! ([`crate::sources::split`]). Imports: `mesh`, `conventions`.
//!
//! # Sources
//!
//! Only two catalogs are used, for anything: the default furniture catalog inside
//! Debian's `sweethome3d` package (`usr/share/sweethome3d/sweethome3d.jar`:
//! `com/eteks/sweethome3d/io/DefaultFurnitureCatalog.properties` and the OBJ models it
//! names) and the `BlendSwap-CC-0.sh3f` pack of Debian's `sweethome3d-furniture` package
//! (`usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f`: `PluginFurnitureCatalog.properties`
//! and its models). Both archives are zip files. [`find_sources`] takes an unpacked
//! package (`dpkg-deb -x`), the jar or sh3f file itself, or a folder that holds a catalog
//! properties file and its models; in a furniture package it picks `BlendSwap-CC-0.sh3f`
//! and nothing else. [`fetch_packages`] runs `apt-get download sweethome3d
//! sweethome3d-furniture` and `dpkg-deb -x` (run `apt-get update` first).
//!
//! # Classes: a reviewed mapping table
//!
//! Each catalog entry is mapped to one of the eight classes or left out by
//! [`DEFAULT_MAP`] (`src/sources/catalog/catalog_map.tsv`, keyed by catalog id:
//! `id<TAB>class<TAB>name`, class `-` = left out). An entry the table does not list is
//! left out and reported as unmapped, so a new catalog version has to be reviewed before
//! its models are used.
//! The table was checked against a contact sheet of every class (`docs/real-library.png`).
//!
//! # Orientation and size
//!
//! A Sweet Home 3D model is y up with its front towards +z (the plan's bottom), the
//! procedural classes' convention. The importer does what Sweet Home 3D does when it
//! places a piece: it applies the catalog's `modelRotation#N` (a row-major 3×3 matrix,
//! `p' = M·p`), then scales the rotated bounding box to `width#N × height#N × depth#N`
//! (x, y, z; centimetres), so the mesh has the piece's real proportions. The written
//! OBJ is in metres, standing on y = 0, centred in x and z.
//!
//! # Output
//!
//! `<out>/<class>/<model>.obj` with model id = the catalog id with every character other
//! than `A-Z a-z 0-9 _ -` replaced by `-` (`eTeks#chair` → `eTeks-chair`,
//! `Blend Swap CC-0#oakChair` → `Blend-Swap-CC-0-oakChair`), `<out>/split.json`
//! ([`crate::sources::split::SplitFile`]) and `<out>/catalog.json` ([`ImportReport`]: every
//! entry of the catalogs with its class or the reason it was left out).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::conventions::CLASSES;
use crate::mesh::Mesh;
use crate::mesh::io::{parse_obj, write_obj};
use crate::sources::split::{LibraryPart, SplitFile, part_of};

mod archive;
mod entries;

pub(crate) use archive::Reader;
pub use archive::{CatalogSource, fetch_packages, find_sources};
pub use entries::{CatalogEntry, CatalogMap, catalog_entries, model_id, parse_properties};

/// The committed mapping table (catalog id → class or `-`).
pub const DEFAULT_MAP: &str = include_str!("catalog_map.tsv");

/// Path of the default catalog inside `sweethome3d.jar`.
pub const JAR_CATALOG: &str = "com/eteks/sweethome3d/io/DefaultFurnitureCatalog.properties";
/// Path of a furniture pack's catalog inside an `.sh3f` file.
pub const SH3F_CATALOG: &str = "PluginFurnitureCatalog.properties";
/// The one furniture pack of `sweethome3d-furniture` that is used.
pub const BLENDSWAP_PACK: &str = "BlendSwap-CC-0.sh3f";
/// The Debian packages [`fetch_packages`] downloads.
pub const DEBIAN_PACKAGES: [&str; 2] = ["sweethome3d", "sweethome3d-furniture"];

// ---------------------------------------------------------------------------------------
// Placing a model

/// Applies the entry's rotation and size (see the module docs): the result is in metres,
/// `width × height × depth` (x, y, z), standing on y = 0, centred in x and z. Normals are
/// dropped (the scaling is not uniform). Fails on a mesh with no triangles or a flat
/// bounding box.
pub fn place_model(mut mesh: Mesh, entry: &CatalogEntry) -> Result<Mesh> {
    if mesh.triangles.is_empty() {
        bail!("{}: the model has no faces", entry.model);
    }
    mesh.normals.clear();
    if let Some(m) = entry.rotation {
        mesh.transform(|p| {
            [
                m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2],
                m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2],
                m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2],
            ]
        });
    }
    let (lo, hi) = used_bounds(&mesh);
    let target = [entry.width, entry.height, entry.depth].map(|cm| cm / 100.0);
    let mut scale = [0f32; 3];
    for a in 0..3 {
        let ext = hi[a] - lo[a];
        if !(ext.is_finite() && ext > 1e-9) {
            bail!(
                "{}: the model is flat along {} (extent {ext}), its size cannot be applied",
                entry.model,
                ["x", "y", "z"][a]
            );
        }
        scale[a] = target[a] / ext;
    }
    mesh.transform(|p| {
        [
            (p[0] - 0.5 * (lo[0] + hi[0])) * scale[0],
            (p[1] - lo[1]) * scale[1],
            (p[2] - 0.5 * (lo[2] + hi[2])) * scale[2],
        ]
    });
    drop_unused_vertices(&mut mesh);
    mesh.validate()
        .with_context(|| format!("{}: invalid mesh after placing it", entry.model))?;
    Ok(mesh)
}

/// Bounds of the vertices that faces use (models may carry stray vertices); infinite
/// for a mesh without faces.
pub(crate) fn used_bounds(mesh: &Mesh) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for t in &mesh.triangles {
        for &v in t {
            let p = mesh.positions[v as usize];
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
    }
    (lo, hi)
}

/// Drops the vertices no face uses (and the normals), so the library's bounding-box
/// normalisation sees the same box as the importer.
pub(crate) fn drop_unused_vertices(mesh: &mut Mesh) {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    let mut positions = Vec::new();
    for t in mesh.triangles.iter_mut() {
        for v in t.iter_mut() {
            let r = &mut remap[*v as usize];
            if *r == u32::MAX {
                *r = positions.len() as u32;
                positions.push(mesh.positions[*v as usize]);
            }
            *v = *r;
        }
    }
    mesh.positions = positions;
    mesh.normals.clear();
}

// ---------------------------------------------------------------------------------------
// Import

/// What happened to one catalog entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EntryReport {
    /// Catalog id.
    pub catalog_id: String,
    /// English name.
    pub name: String,
    /// Catalog category.
    pub category: String,
    /// The catalog it came from ([`CatalogSource::label`]).
    pub source: String,
    /// Class it was imported as, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    /// Library model id, when imported.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Library part, when imported.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub part: Option<LibraryPart>,
    /// Triangles of the written mesh, when imported.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triangles: Option<usize>,
    /// Why it was left out: `mapped to none`, `not in the mapping table`, or an error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left_out: Option<String>,
}

/// The result of [`import_catalogs`], also written as `<out>/catalog.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ImportReport {
    /// The library folder.
    pub out: String,
    /// Imported models per class and part.
    pub counts: BTreeMap<String, BTreeMap<LibraryPart, usize>>,
    /// Every catalog entry, in catalog order.
    pub entries: Vec<EntryReport>,
}

impl ImportReport {
    /// Imported entries.
    pub fn imported(&self) -> impl Iterator<Item = &EntryReport> {
        self.entries
            .iter()
            .filter(|e| e.class.is_some() && e.left_out.is_none())
    }

    /// Entries the mapping table does not list (to be reviewed).
    pub fn unmapped(&self) -> impl Iterator<Item = &EntryReport> {
        self.entries
            .iter()
            .filter(|e| e.left_out.as_deref() == Some(NOT_IN_MAP))
    }

    /// Entries that were mapped to a class but failed to import.
    pub fn failed(&self) -> impl Iterator<Item = &EntryReport> {
        self.entries
            .iter()
            .filter(|e| e.class.is_some() && e.left_out.is_some())
    }
}

const NOT_IN_MAP: &str = "not in the mapping table";
const MAPPED_TO_NONE: &str = "mapped to none";

/// Imports the catalogs into `out` (which must not exist or be empty, unless `replace`:
/// then the eight class folders and the two JSON files the importer writes are removed
/// first, nothing else). Entries whose model cannot be read, parsed or placed are
/// reported (`left_out`), not fatal; a catalog that cannot be read is an error.
pub fn import_catalogs(
    sources: &[CatalogSource],
    map: &CatalogMap,
    out: &Path,
    replace: bool,
) -> Result<ImportReport> {
    if sources.is_empty() {
        bail!("no catalog to import");
    }
    prepare_out(out, replace)?;
    let mut entries = Vec::new();
    let mut seen: HashMap<String, String> = HashMap::new();
    let mut split_models = Vec::new();
    for source in sources {
        let (mut reader, catalog) = Reader::open(source)?;
        let props = parse_properties(
            &reader
                .read(&catalog)
                .with_context(|| format!("{}: reading the catalog", source.label()))?,
        );
        let list =
            catalog_entries(&props).with_context(|| format!("{}: {catalog}", source.label()))?;
        for e in list {
            let mut r = EntryReport {
                catalog_id: e.id.clone(),
                name: e.name.clone(),
                category: e.category.clone(),
                source: source.label(),
                class: None,
                model: None,
                part: None,
                triangles: None,
                left_out: None,
            };
            match map.lookup(&e.id) {
                None => r.left_out = Some(NOT_IN_MAP.into()),
                Some(None) => r.left_out = Some(MAPPED_TO_NONE.into()),
                Some(Some(class)) => {
                    r.class = Some(class.to_string());
                    let id = model_id(&e.id);
                    if let Some(prev) = seen.insert(id.clone(), e.id.clone()) {
                        r.left_out = Some(format!(
                            "model id {id:?} is already taken by catalog id {prev:?}"
                        ));
                    } else {
                        match import_one(&mut reader, &e, class, &id, out) {
                            Ok(tris) => {
                                r.part = Some(part_of(&id));
                                r.triangles = Some(tris);
                                split_models.push((
                                    class.to_string(),
                                    id.clone(),
                                    Some(e.id.clone()),
                                ));
                                r.model = Some(id);
                            }
                            Err(err) => r.left_out = Some(format!("{err:#}")),
                        }
                    }
                }
            }
            entries.push(r);
        }
    }
    let split = SplitFile::new(split_models);
    split.save(out)?;
    let report = ImportReport {
        out: out.display().to_string(),
        counts: split.counts.clone(),
        entries,
    };
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(out.join("catalog.json"), json + "\n")
        .with_context(|| format!("writing {}", out.join("catalog.json").display()))?;
    Ok(report)
}

fn import_one(
    reader: &mut Reader,
    e: &CatalogEntry,
    class: &str,
    id: &str,
    out: &Path,
) -> Result<usize> {
    let bytes = reader.read(&e.model)?;
    let (bytes, dropped) = drop_short_faces(&bytes);
    if dropped > 0 {
        eprintln!(
            "{}: left out {dropped} face(s) with fewer than 3 vertices (line elements)",
            e.model
        );
    }
    let mesh = parse_obj(&bytes).with_context(|| format!("{}: parsing the OBJ", e.model))?;
    let mesh = place_model(mesh, e)?;
    let dir = out.join(class);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    write_obj(dir.join(format!("{id}.obj")), &mesh)?;
    Ok(mesh.triangle_count())
}

/// The catalog OBJ without its `f` lines of fewer than 3 vertices (some catalog models
/// carry line elements written as two-vertex faces; they have no area), and how many
/// were left out. Everything else is kept byte for byte.
fn drop_short_faces(bytes: &[u8]) -> (std::borrow::Cow<'_, [u8]>, usize) {
    let short = |line: &[u8]| {
        let mut words = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        words.next() == Some(b"f".as_slice()) && words.count() < 3
    };
    let dropped = bytes.split(|&b| b == b'\n').filter(|l| short(l)).count();
    if dropped == 0 {
        return (std::borrow::Cow::Borrowed(bytes), 0);
    }
    let mut out = Vec::with_capacity(bytes.len());
    for line in bytes.split(|&b| b == b'\n') {
        if !short(line) {
            out.extend_from_slice(line);
            out.push(b'\n');
        }
    }
    (std::borrow::Cow::Owned(out), dropped)
}

/// Creates `out` when it is missing; true when it is new or empty.
pub(crate) fn new_or_empty(out: &Path) -> Result<bool> {
    match std::fs::read_dir(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            Ok(true)
        }
        Err(e) => Err(e).with_context(|| format!("{}", out.display())),
        Ok(mut it) => Ok(it.next().is_none()),
    }
}

/// The mapping table of `--map PATH`, or `default` (committed) without one.
pub(crate) fn load_map(path: Option<&Path>, default: &str) -> Result<CatalogMap> {
    match path {
        None => Ok(CatalogMap::parse(default).expect("the committed mapping table parses")),
        Some(p) => CatalogMap::parse(
            &std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("--map {}: {e}", p.display()))?,
        )
        .map_err(|e| anyhow::anyhow!("--map {}: {e:#}", p.display())),
    }
}

fn prepare_out(out: &Path, replace: bool) -> Result<()> {
    if new_or_empty(out)? {
        return Ok(());
    }
    if !replace {
        bail!(
            "{} is not empty: choose a new folder or pass --replace (removes the class folders, \
             split.json and catalog.json there)",
            out.display()
        );
    }
    for class in CLASSES {
        let d = out.join(class);
        if d.is_dir() {
            std::fs::remove_dir_all(&d).with_context(|| format!("removing {}", d.display()))?;
        }
    }
    for f in [crate::sources::split::SPLIT_FILE, "catalog.json"] {
        let p = out.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// The flags of `import-catalog` (both binaries: `shapecomplete-train` and, with the
/// `catalog` feature, `shapecomplete`).
#[derive(Debug, Clone, clap::Args)]
pub struct ImportArgs {
    /// Output library folder (must be new or empty unless --replace).
    #[arg(long)]
    pub out: PathBuf,
    /// A catalog source: an unpacked package (dpkg-deb -x), sweethome3d.jar,
    /// BlendSwap-CC-0.sh3f, or a folder with the catalog .properties and its models.
    /// Repeat for several.
    #[arg(long = "source", required_unless_present = "fetch")]
    pub sources: Vec<PathBuf>,
    /// Download the two Debian packages into this folder first (apt-get download, then
    /// dpkg-deb -x into FOLDER/root; run apt-get update before) and import from there.
    #[arg(long)]
    pub fetch: Option<PathBuf>,
    /// Mapping table (catalog id <TAB> class or -); default: the committed
    /// src/sources/catalog/catalog_map.tsv.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Remove the class folders, split.json and catalog.json in --out first.
    #[arg(long)]
    pub replace: bool,
}

/// Runs `import-catalog`: imports the sources into `a.out` and prints the per-class
/// counts of each part (unmapped and failed entries to stderr).
pub fn run_import(a: &ImportArgs) -> Result<()> {
    let map = load_map(a.map.as_deref(), DEFAULT_MAP)?;
    let mut roots = a.sources.clone();
    if let Some(dir) = &a.fetch {
        roots.push(fetch_packages(dir)?);
    }
    let mut sources = Vec::new();
    for r in &roots {
        sources.extend(find_sources(r)?);
    }
    let report = import_catalogs(&sources, &map, &a.out, a.replace)?;
    for e in report.failed() {
        eprintln!(
            "failed: {} ({}): {}",
            e.catalog_id,
            e.name,
            e.left_out.as_deref().unwrap_or("")
        );
    }
    for e in report.unmapped() {
        eprintln!(
            "unmapped (left out; add it to the mapping table): {} ({})",
            e.catalog_id, e.name
        );
    }
    print_counts(&report.counts);
    println!(
        "wrote {} ({} models of {} catalog entries; split.json, catalog.json)",
        a.out.display(),
        report.imported().count(),
        report.entries.len()
    );
    Ok(())
}

/// Prints a library's models per class and part, with a total line.
pub(crate) fn print_counts(counts: &BTreeMap<String, BTreeMap<LibraryPart, usize>>) {
    println!("class     database validation test");
    let mut total = [0usize; 3];
    for (class, c) in counts {
        let n: Vec<usize> = LibraryPart::ALL
            .iter()
            .map(|p| c.get(p).copied().unwrap_or(0))
            .collect();
        for i in 0..3 {
            total[i] += n[i];
        }
        println!("{class:<9} {:>8} {:>10} {:>4}", n[0], n[1], n[2]);
    }
    println!(
        "{:<9} {:>8} {:>10} {:>4}",
        "all", total[0], total[1], total[2]
    );
}

#[cfg(test)]
mod tests;
