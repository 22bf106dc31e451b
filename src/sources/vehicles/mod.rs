//! Vehicles from three Debian game-data packages → the real-mesh library
//! (`<class>/<model>.obj`, the layout [`crate::sources::library`] reads), with the
//! library's fixed split ([`crate::sources::split`]), beside or into the furniture
//! library of `import-catalog`. Imports: `mesh`, `conventions`, `vec3`.
//!
//! # Sources
//!
//! Only these packages are read ([`Package`]): `crrcsim-data` (CRRCSim's RC aircraft,
//! AC3D, [`parse_ac3d`]), `trigger-rally-data` (Trigger Rally's cars, `.vehicle` XML +
//! OBJ body and wheel, [`parse_vehicle`], [`assemble`]) and `0ad-data` (0 A.D.'s ships, actor XML + PMD,
//! [`parse_pmd`]; the hull mesh only, without the sails, oars and shields the game
//! attaches as props). [`find_sources`] takes the unpacked packages (`dpkg-deb -x`) or
//! the games' data folders/archives. `supertuxkart-data` is not read: its karts are
//! skinned SPM meshes (the driver included, posed by an armature), and its static props
//! hold one car and one boat that would each need a turn of their own.
//!
//! # Classes: a reviewed mapping table
//!
//! Every model a package offers ([`candidates`]) is mapped to a class or left out by
//! [`DEFAULT_MAP`] (`src/sources/vehicles/vehicle_map.tsv`, keyed by source id
//! `crrcsim:<file stem>`, `trigger-rally:<vehicle stem>`,
//! `0ad:structures/<civ>/<actor>`, with the reason in its comment column). A model the
//! table does not list is left out and reported as unmapped. A model whose placed mesh
//! is exactly the one of an earlier model (two actors on one hull) is left out as a
//! duplicate, so one shape cannot sit in two parts of the split.
//!
//! # Orientation and size
//!
//! Each package's unit and axes are fixed ([`Package::metres_per_unit`],
//! [`Package::to_library`]); [`standardise`] scales, turns, and moves the mesh so that
//! it stands on y = 0, centred in x and z, in metres, y up, front towards +z, with its
//! own proportions (a uniform scale). CRRCSim's aircraft are RC models (spans 0.3–4.6 m;
//! the library normalises every model's size anyway), 0 A.D.'s ships 9–64 m long.
//!
//! # Output
//!
//! `<out>/<class>/<model>.obj` with model id `<prefix>-<name>` (`crrcsim-sport`,
//! `trigger-rally-evo_wrc`, `0ad-structures-romans-trireme`), `<out>/split.json` and
//! `<out>/vehicles.json` ([`VehicleReport`]: every offered model with its class or the
//! reason it was left out, and each package's licence). `--out` may be new, empty, or
//! a library made by `import-catalog`: its models stay, and `split.json` lists both.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::mesh::Mesh;
use crate::mesh::io::write_obj;
use crate::sources::catalog::{
    CatalogMap, drop_unused_vertices, load_map, model_id, new_or_empty, print_counts, used_bounds,
};
use crate::sources::split::{LibraryPart, SPLIT_FILE, SplitFile, SplitModel, part_of};

mod ac3d;
mod markup;
mod packages;
mod pmd;
mod rally;

pub use ac3d::parse_ac3d;
pub use packages::{Candidate, Package, VehicleSource, candidates, find_sources};
pub use pmd::parse_pmd;
pub use rally::{RallyVehicle, assemble, parse_vehicle};

/// The committed mapping table (source id → class or `-`, and why).
pub const DEFAULT_MAP: &str = include_str!("vehicle_map.tsv");
/// The report's file name at the library root.
pub const REPORT_FILE: &str = "vehicles.json";

/// Scales by `metres`, turns by `axes`, then moves the mesh onto y = 0, centred in x and
/// z (see the module docs); vertices no face uses are dropped. Fails on a mesh without
/// faces or one that is flat along an axis.
pub fn standardise(
    mut mesh: Mesh,
    metres: f32,
    axes: impl Fn([f32; 3]) -> [f32; 3],
) -> Result<Mesh> {
    if mesh.triangles.is_empty() {
        bail!("the model has no faces");
    }
    mesh.transform(|p| axes(p.map(|x| x * metres)));
    drop_unused_vertices(&mut mesh);
    let (lo, hi) = used_bounds(&mesh);
    for a in 0..3 {
        let ext = hi[a] - lo[a];
        if !(ext.is_finite() && ext > 1e-6) {
            bail!(
                "the model is flat along {} (extent {ext} m)",
                ["x", "y", "z"][a]
            );
        }
    }
    let shift = [0.5 * (lo[0] + hi[0]), lo[1], 0.5 * (lo[2] + hi[2])];
    mesh.transform(|p| crate::vec3::sub(p, shift));
    mesh.validate().context("invalid mesh after placing it")?;
    Ok(mesh)
}

/// A fingerprint of a placed mesh's exact geometry (positions and faces).
fn fingerprint(mesh: &Mesh) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: u32| {
        for b in x.to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for p in &mesh.positions {
        p.iter().for_each(|v| eat(v.to_bits()));
    }
    for t in &mesh.triangles {
        t.iter().for_each(|&v| eat(v));
    }
    h
}

/// What happened to one offered model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleEntry {
    /// The mapping table's key.
    pub source_id: String,
    pub package: Package,
    /// For people: the file or the game's name.
    pub name: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub part: Option<LibraryPart>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triangles: Option<usize>,
    /// Size of the written mesh in metres (x, y, z).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub size_m: Option<[f32; 3]>,
    /// Why it was left out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left_out: Option<String>,
}

/// One package read, with its licence.
#[derive(Debug, Clone, Serialize)]
pub struct PackageReport {
    pub package: Package,
    pub debian: &'static str,
    pub licence: &'static str,
    pub source: String,
    pub metres_per_unit: f32,
}

/// The result of [`import_vehicles`], also written as `<out>/vehicles.json`.
#[derive(Debug, Clone, Serialize)]
pub struct VehicleReport {
    pub out: String,
    pub packages: Vec<PackageReport>,
    /// Models per class and part in the whole library (with any furniture kept).
    pub counts: BTreeMap<String, BTreeMap<LibraryPart, usize>>,
    /// The imported vehicles per class and part.
    pub vehicle_counts: BTreeMap<String, BTreeMap<LibraryPart, usize>>,
    pub entries: Vec<VehicleEntry>,
}

impl VehicleReport {
    /// Models written to the library.
    pub fn imported(&self) -> impl Iterator<Item = &VehicleEntry> {
        self.entries.iter().filter(|e| e.model.is_some())
    }

    /// Models the mapping table does not list (to be reviewed).
    pub fn unmapped(&self) -> impl Iterator<Item = &VehicleEntry> {
        self.entries
            .iter()
            .filter(|e| e.left_out.as_deref() == Some(NOT_IN_MAP))
    }

    /// Models mapped to a class but left out (unreadable, a duplicate, an id clash).
    pub fn failed(&self) -> impl Iterator<Item = &VehicleEntry> {
        self.entries
            .iter()
            .filter(|e| e.class.is_some() && e.left_out.is_some())
    }
}

const NOT_IN_MAP: &str = "not in the mapping table";

/// Imports the sources' models into `out` (see the module docs for what `out` may
/// hold; `replace` first removes the vehicles a previous import wrote there, by its
/// `vehicles.json`). A model that cannot be read or placed is reported, not fatal.
pub fn import_vehicles(
    sources: &mut [VehicleSource],
    map: &CatalogMap,
    out: &Path,
    replace: bool,
) -> Result<VehicleReport> {
    if sources.is_empty() {
        bail!("no package to import");
    }
    let kept = prepare_out(out, replace)?;
    let taken: HashMap<(String, String), ()> = kept
        .iter()
        .map(|m| ((m.class.clone(), m.model.clone()), ()))
        .collect();
    let mut entries = Vec::new();
    let mut seen_ids: HashMap<String, String> = HashMap::new();
    let mut seen_shapes: HashMap<u64, String> = HashMap::new();
    let mut new_models = Vec::new();
    let mut packages = Vec::new();
    for source in sources.iter_mut() {
        packages.push(PackageReport {
            package: source.package,
            debian: source.package.debian(),
            licence: source.package.licence(),
            source: source.path.display().to_string(),
            metres_per_unit: source.package.metres_per_unit(),
        });
        let listed = map.ids_with_prefix(&format!("{}:", source.package.prefix()));
        let list = candidates(source, &listed)
            .with_context(|| format!("{}: listing its models", source.label()))?;
        for c in list {
            let mut e = VehicleEntry {
                source_id: c.source_id.clone(),
                package: source.package,
                name: c.name.clone(),
                class: None,
                model: None,
                part: None,
                triangles: None,
                size_m: None,
                left_out: None,
            };
            let note = map.note(&c.source_id).unwrap_or("");
            let class = match map.lookup(&c.source_id) {
                None => {
                    e.left_out = Some(NOT_IN_MAP.into());
                    entries.push(e);
                    continue;
                }
                Some(None) => {
                    e.left_out = Some(format!("mapped to none: {note}"));
                    entries.push(e);
                    continue;
                }
                Some(Some(class)) => class.to_string(),
            };
            e.class = Some(class.clone());
            let id = model_id(&format!(
                "{}-{}",
                source.package.prefix(),
                c.source_id.split_once(':').map_or("", |(_, n)| n)
            ));
            let placed = packages::load(source, &c).and_then(|m| {
                let p = source.package;
                standardise(m, p.metres_per_unit(), |q| p.to_library(q))
            });
            let mesh = match placed {
                Ok(m) => m,
                Err(err) => {
                    e.left_out = Some(format!("{err:#}"));
                    entries.push(e);
                    continue;
                }
            };
            if let Some(prev) = seen_ids.get(&id) {
                e.left_out = Some(format!("model id {id:?} is already taken by {prev}"));
            } else if taken.contains_key(&(class.clone(), id.clone())) {
                e.left_out = Some(format!("model {class}/{id} is already in the library"));
            } else if let Some(prev) = seen_shapes.get(&fingerprint(&mesh)) {
                e.left_out = Some(format!("the same geometry as {prev}"));
            } else {
                let dir = out.join(&class);
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                write_obj(dir.join(format!("{id}.obj")), &mesh)?;
                let (lo, hi) = mesh.bounds().expect("a placed mesh has vertices");
                e.size_m = Some([0, 1, 2].map(|a| hi[a] - lo[a]));
                e.triangles = Some(mesh.triangle_count());
                e.part = Some(part_of(&id));
                e.model = Some(id.clone());
                seen_ids.insert(id.clone(), c.source_id.clone());
                seen_shapes.insert(fingerprint(&mesh), c.source_id.clone());
                new_models.push((class.clone(), id, Some(c.source_id.clone())));
            }
            entries.push(e);
        }
    }
    let vehicle_counts = SplitFile::new(new_models.clone()).counts;
    let all = kept
        .into_iter()
        .map(|m| (m.class, m.model, m.source))
        .chain(new_models);
    let split = SplitFile::new(all);
    split.save(out)?;
    let report = VehicleReport {
        out: out.display().to_string(),
        packages,
        counts: split.counts.clone(),
        vehicle_counts,
        entries,
    };
    let path = out.join(REPORT_FILE);
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(report)
}

/// Whether a split entry came from this importer (its source is a vehicle source id).
fn is_vehicle(m: &SplitModel) -> bool {
    m.source.as_deref().is_some_and(|s| {
        Package::ALL.iter().any(|p| {
            s.strip_prefix(p.prefix())
                .is_some_and(|r| r.starts_with(':'))
        })
    })
}

/// Makes `out` ready and returns the models of its library that stay.
fn prepare_out(out: &Path, replace: bool) -> Result<Vec<SplitModel>> {
    if new_or_empty(out)? {
        return Ok(Vec::new());
    }
    let split = SplitFile::load(out)?.with_context(|| {
        format!(
            "{} is not empty and holds no {SPLIT_FILE}: choose a new folder or a library made by \
             import-catalog",
            out.display()
        )
    })?;
    let report = out.join(REPORT_FILE);
    if report.is_file() && !replace {
        bail!(
            "{} already holds vehicles ({REPORT_FILE}): pass --replace to import them again",
            out.display()
        );
    }
    let (old, kept): (Vec<SplitModel>, Vec<SplitModel>) = split
        .models
        .into_iter()
        .partition(|m| replace && is_vehicle(m));
    for m in &old {
        let p = out.join(&m.class).join(format!("{}.obj", m.model));
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("removing {}", p.display())),
        }
    }
    if report.is_file() {
        std::fs::remove_file(&report).with_context(|| format!("removing {}", report.display()))?;
    }
    Ok(kept)
}

/// The flags of `import-vehicles`.
#[derive(Debug, Clone, clap::Args)]
pub struct VehicleArgs {
    /// Output library folder: new, empty, or a library made by import-catalog (its
    /// furniture stays; split.json then lists both).
    #[arg(long)]
    pub out: PathBuf,
    /// A package: an unpacked crrcsim-data, trigger-rally-data or 0ad-data (dpkg-deb -x
    /// DEB DIR), or the game's data: usr/share/games/crrcsim, trigger-rally/data.zip,
    /// 0ad/mods/public/public.zip (or their unzipped folders). Repeat for several.
    #[arg(long = "source", required = true)]
    pub sources: Vec<PathBuf>,
    /// Mapping table (source id <TAB> class or - <TAB> note); default: the committed
    /// src/sources/vehicles/vehicle_map.tsv.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Remove the vehicles of a previous import in --out first (by its vehicles.json
    /// and split.json; furniture stays).
    #[arg(long)]
    pub replace: bool,
}

/// Runs `import-vehicles` and prints the per-class counts of each part (unmapped and
/// failed models to stderr).
pub fn run_import_vehicles(a: &VehicleArgs) -> Result<()> {
    let map = load_map(a.map.as_deref(), DEFAULT_MAP)?;
    let mut sources = Vec::new();
    for r in &a.sources {
        sources.extend(find_sources(r).with_context(|| format!("--source {}", r.display()))?);
    }
    let report = import_vehicles(&mut sources, &map, &a.out, a.replace)?;
    for e in report.failed() {
        eprintln!(
            "mapped but left out: {} ({}): {}",
            e.source_id,
            e.name,
            e.left_out.as_deref().unwrap_or("")
        );
    }
    for e in report.unmapped() {
        eprintln!(
            "unmapped (left out; add it to the mapping table): {} ({})",
            e.source_id, e.name
        );
    }
    println!("vehicles:");
    print_counts(&report.vehicle_counts);
    println!("whole library:");
    print_counts(&report.counts);
    println!(
        "wrote {} ({} vehicles of {} offered models; split.json, {REPORT_FILE})",
        a.out.display(),
        report.imported().count(),
        report.entries.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests;
