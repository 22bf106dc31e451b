//! The three Debian packages the vehicle importer reads, where their models are, and how
//! each model is read and turned into the library's frame. Imports: `mesh`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::markup::{has_element, texts};
use super::{ac3d, pmd, rally};
use crate::mesh::Mesh;
use crate::sources::catalog::Reader;

/// One of the packages models are taken from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Package {
    /// `crrcsim-data`: CRRCSim's RC aircraft (AC3D, feet).
    Crrcsim,
    /// `trigger-rally-data`: Trigger Rally's cars (`.vehicle` + OBJ, metres).
    TriggerRally,
    /// `0ad-data`: 0 A.D.'s ships (actor XML + PMD).
    #[serde(rename = "0ad")]
    ZeroAd,
}

impl Package {
    /// All packages, in import order.
    pub const ALL: [Package; 3] = [Package::Crrcsim, Package::TriggerRally, Package::ZeroAd];

    /// The Debian package name.
    pub fn debian(self) -> &'static str {
        match self {
            Package::Crrcsim => "crrcsim-data",
            Package::TriggerRally => "trigger-rally-data",
            Package::ZeroAd => "0ad-data",
        }
    }

    /// The prefix of its source ids (`crrcsim:sport`) and model ids (`crrcsim-sport`).
    pub fn prefix(self) -> &'static str {
        match self {
            Package::Crrcsim => "crrcsim",
            Package::TriggerRally => "trigger-rally",
            Package::ZeroAd => "0ad",
        }
    }

    /// The licence of the models, from the package's `debian/copyright`.
    pub fn licence(self) -> &'static str {
        match self {
            Package::Crrcsim => "GPL-2 (crrcsim-data copyright, Files: *)",
            Package::TriggerRally => "GPL-2+ (trigger-rally-data copyright, Files: data/data.zip)",
            Package::ZeroAd => "CC-BY-SA-3.0 (0ad-data copyright, Files: *; Wildfire Games)",
        }
    }

    /// Metres per source unit.
    pub fn metres_per_unit(self) -> f32 {
        match self {
            // CRRCSim's models are in feet (`sport.ac` spans 4 units, its `span="4"` in
            // feet in sport.xml).
            Package::Crrcsim => 0.3048,
            Package::TriggerRally => 1.0,
            // 0 A.D. has no stated unit; its triremes are 46-48 units long (real ones
            // were about 37 m) and its rowboat 11: a unit is taken as a metre.
            Package::ZeroAd => 1.0,
        }
    }

    /// The source frame (after [`Package::metres_per_unit`]) → the library's (y up,
    /// front towards +z; a proper rotation, so faces keep their winding).
    pub fn to_library(self, p: [f32; 3]) -> [f32; 3] {
        match self {
            // y up, nose towards +z already.
            Package::Crrcsim => p,
            // x right, y forward, z up.
            Package::TriggerRally => [-p[0], p[2], p[1]],
            // y up, bow towards -z: a half turn about y.
            Package::ZeroAd => [-p[0], p[1], -p[2]],
        }
    }
}

/// Where one package's files are read from.
pub struct VehicleSource {
    pub package: Package,
    /// The zip archive or folder.
    pub path: PathBuf,
    pub(super) reader: Reader,
}

impl VehicleSource {
    /// A short name for reports.
    pub fn label(&self) -> String {
        format!("{} ({})", self.package.debian(), self.path.display())
    }
}

/// The package files under `path`: an unpacked package (`dpkg-deb -x`), or the game's
/// data folder or archive itself: for CRRCSim `usr/share/games/crrcsim` (a folder with
/// `objects/*.ac`); for Trigger Rally `usr/share/games/trigger-rally/data.zip` (or a
/// folder with `vehicles/*/*.vehicle`); for 0 A.D. `usr/share/games/0ad/mods/public/public.zip`
/// (or a folder with `art/actors/`). A path can hold several packages.
pub fn find_sources(path: &Path) -> Result<Vec<VehicleSource>> {
    let meta = std::fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    let mut out = Vec::new();
    let zip = |package, p: PathBuf| -> Result<VehicleSource> {
        Ok(VehicleSource {
            package,
            reader: Reader::zip(&p)?,
            path: p,
        })
    };
    let dir = |package, p: &Path| VehicleSource {
        package,
        reader: Reader::Dir(p.to_path_buf()),
        path: p.to_path_buf(),
    };
    if meta.is_file() {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        match name {
            "data.zip" => out.push(zip(Package::TriggerRally, path.to_path_buf())?),
            "public.zip" => out.push(zip(Package::ZeroAd, path.to_path_buf())?),
            _ => bail!(
                "{}: expected Trigger Rally's data.zip, 0 A.D.'s public.zip or a folder",
                path.display()
            ),
        }
        return Ok(out);
    }
    for rel in ["usr/share/games/crrcsim", "."] {
        let p = path.join(rel);
        if p.join("objects").is_dir() && has_ext(&p.join("objects"), "ac") {
            out.push(dir(Package::Crrcsim, &p));
            break;
        }
    }
    let rally_zip = path.join("usr/share/games/trigger-rally/data.zip");
    if rally_zip.is_file() {
        out.push(zip(Package::TriggerRally, rally_zip)?);
    } else if path.join("data.zip").is_file() {
        out.push(zip(Package::TriggerRally, path.join("data.zip"))?);
    } else if path.join("vehicles").is_dir() {
        out.push(dir(Package::TriggerRally, path));
    }
    let public = path.join("usr/share/games/0ad/mods/public/public.zip");
    if public.is_file() {
        out.push(zip(Package::ZeroAd, public)?);
    } else if path.join("public.zip").is_file() {
        out.push(zip(Package::ZeroAd, path.join("public.zip"))?);
    } else if path.join("art/actors").is_dir() {
        out.push(dir(Package::ZeroAd, path));
    }
    if out.is_empty() {
        bail!(
            "{}: none of the packages {} found (expected an unpacked package or the game's data \
             folder; see `import-vehicles --help`)",
            path.display(),
            Package::ALL.map(Package::debian).join(", ")
        );
    }
    Ok(out)
}

fn has_ext(dir: &Path, ext: &str) -> bool {
    std::fs::read_dir(dir).is_ok_and(|it| {
        it.filter_map(|e| e.ok()).any(|e| {
            e.path()
                .extension()
                .is_some_and(|x| x.eq_ignore_ascii_case(ext))
        })
    })
}

/// A model a package offers: its id in the mapping table and how to read it.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// `<prefix>:<name>` (`crrcsim:sport`, `trigger-rally:evo_wrc`,
    /// `0ad:structures/romans/trireme`).
    pub source_id: String,
    /// For people: the file or the game's name.
    pub name: String,
    /// The file read first (the `.ac`, the `.vehicle`, the actor).
    pub path: String,
}

/// The models of a package: CRRCSim's `objects/*.ac`, Trigger Rally's
/// `vehicles/*/*.vehicle`, 0 A.D.'s floating structures (`art/actors/structures/**.xml`
/// with a `<float/>` element: its ships and its docks; the mapping table keeps the ships)
/// and the actors `listed` names (the table's ids of this package: ships that do not
/// float in the game's files).
pub fn candidates(source: &mut VehicleSource, listed: &[&str]) -> Result<Vec<Candidate>> {
    let mut out = Vec::new();
    match source.package {
        Package::Crrcsim => {
            for f in source.reader.list("objects/")? {
                if let Some(stem) = f.strip_prefix("objects/").and_then(|s| {
                    (s.len() > 3 && s[s.len() - 3..].eq_ignore_ascii_case(".ac"))
                        .then(|| &s[..s.len() - 3])
                }) {
                    if !stem.contains('/') {
                        out.push(Candidate {
                            source_id: format!("crrcsim:{stem}"),
                            name: stem.to_string(),
                            path: f.clone(),
                        });
                    }
                }
            }
        }
        Package::TriggerRally => {
            for f in source.reader.list("vehicles/")? {
                if let Some(stem) = f
                    .strip_suffix(".vehicle")
                    .and_then(|s| s.rsplit('/').next())
                {
                    let text = source.reader.read(&f)?;
                    let name = rally::parse_vehicle(&String::from_utf8_lossy(&text))
                        .map(|v| v.name)
                        .unwrap_or_default();
                    out.push(Candidate {
                        source_id: format!("trigger-rally:{stem}"),
                        name,
                        path: f.clone(),
                    });
                }
            }
        }
        Package::ZeroAd => {
            for f in source.reader.list("art/actors/structures/")? {
                let Some(rel) = f.strip_suffix(".xml") else {
                    continue;
                };
                let rel = rel.trim_start_matches("art/actors/");
                let source_id = format!("0ad:{rel}");
                let text = String::from_utf8_lossy(&source.reader.read(&f)?).into_owned();
                if !has_element(&text, "float") && !listed.contains(&source_id.as_str()) {
                    continue;
                }
                out.push(Candidate {
                    source_id,
                    name: texts(&text, "mesh").into_iter().next().unwrap_or_default(),
                    path: f.clone(),
                });
            }
        }
    }
    Ok(out)
}

/// Reads a candidate's mesh in its source frame and units.
pub fn load(source: &mut VehicleSource, c: &Candidate) -> Result<Mesh> {
    let reader = &mut source.reader;
    match source.package {
        Package::Crrcsim => ac3d::parse_ac3d(&reader.read(&c.path)?)
            .with_context(|| format!("{}: parsing the AC3D file", c.path)),
        Package::TriggerRally => {
            let v = rally::parse_vehicle(&String::from_utf8_lossy(&reader.read(&c.path)?))
                .with_context(|| format!("{}", c.path))?;
            if v.kind != "car" {
                bail!("{}: type {:?} is not a car", c.path, v.kind);
            }
            let folder = c.path.rsplit_once('/').map_or("", |(d, _)| d).to_string();
            let mut read = |name: &str| reader.read(&format!("{folder}/{name}"));
            rally::assemble(&v, &mut read).with_context(|| format!("{}", c.path))
        }
        Package::ZeroAd => {
            // The actor's first mesh, as the game caches it (PMD); its props (sails, oars,
            // shields) are not attached.
            let text = String::from_utf8_lossy(&reader.read(&c.path)?).into_owned();
            let Some(mesh) = texts(&text, "mesh").into_iter().next() else {
                bail!("{}: the actor names no <mesh>", c.path);
            };
            let pmd_path = format!("art/meshes/{mesh}.cached.pmd");
            let bytes = reader
                .read(&pmd_path)
                .with_context(|| format!("{}: its mesh {mesh}", c.path))?;
            pmd::parse_pmd(&bytes).with_context(|| format!("{pmd_path}: parsing the PMD"))
        }
    }
}
