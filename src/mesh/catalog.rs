//! Sweet Home 3D furniture catalogs → a real-mesh library (`<class>/<model>.obj`, the
//! layout [`crate::mesh::library`] reads), with the library's fixed split
//! ([`crate::mesh::split`]).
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
//! [`DEFAULT_MAP`] (`src/mesh/catalog_map.tsv`, keyed by catalog id: `id<TAB>class<TAB>name`,
//! class `-` = left out). An entry the table does not list is left out and reported as
//! unmapped, so a new catalog version has to be reviewed before its models are used.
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
//! ([`crate::mesh::split::SplitFile`]) and `<out>/catalog.json` ([`ImportReport`]: every
//! entry of the catalogs with its class or the reason it was left out).

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::conventions::CLASSES;
use crate::mesh::Mesh;
use crate::mesh::io::{parse_obj, write_obj};
use crate::mesh::split::{LibraryPart, SplitFile, part_of};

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
// Java properties

/// Parses a Java `.properties` file (ISO-8859-1): `key=value`, `key:value` or
/// `key value`, `#`/`!` comments, `\` line continuations and the escapes `\t \n \r \f
/// \uXXXX` (any other escaped character stands for itself). A key given twice keeps the
/// last value, as Java does.
pub fn parse_properties(bytes: &[u8]) -> BTreeMap<String, String> {
    // ISO-8859-1: every byte is the code point of the same value.
    let text: String = bytes.iter().map(|&b| b as char).collect();
    let mut out = BTreeMap::new();
    let mut logical = String::new();
    for line in text.lines() {
        let line = line.trim_start_matches([' ', '\t', '\x0c']);
        if logical.is_empty() && (line.is_empty() || line.starts_with('#') || line.starts_with('!'))
        {
            continue;
        }
        // A line continues when it ends in an odd number of backslashes.
        let trailing = line.chars().rev().take_while(|&c| c == '\\').count();
        if trailing % 2 == 1 {
            logical.push_str(&line[..line.len() - 1]);
            continue;
        }
        logical.push_str(line);
        let (k, v) = split_property(&logical);
        out.insert(k, v);
        logical.clear();
    }
    if !logical.is_empty() {
        let (k, v) = split_property(&logical);
        out.insert(k, v);
    }
    out
}

fn split_property(line: &str) -> (String, String) {
    let chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    let mut key_end = chars.len();
    while i < chars.len() {
        match chars[i] {
            '\\' => i += 2,
            '=' | ':' | ' ' | '\t' | '\x0c' => {
                key_end = i;
                break;
            }
            _ => i += 1,
        }
    }
    let key_end = key_end.min(chars.len());
    let mut j = key_end;
    while j < chars.len() && matches!(chars[j], ' ' | '\t' | '\x0c') {
        j += 1;
    }
    if j < chars.len() && matches!(chars[j], '=' | ':') {
        j += 1;
        while j < chars.len() && matches!(chars[j], ' ' | '\t' | '\x0c') {
            j += 1;
        }
    }
    (
        unescape(&chars[..key_end]),
        unescape(&chars[j.min(chars.len())..]),
    )
}

fn unescape(chars: &[char]) -> String {
    let mut out = String::with_capacity(chars.len());
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c != '\\' || i + 1 >= chars.len() {
            out.push(c);
            i += 1;
            continue;
        }
        let e = chars[i + 1];
        i += 2;
        match e {
            't' => out.push('\t'),
            'n' => out.push('\n'),
            'r' => out.push('\r'),
            'f' => out.push('\x0c'),
            'u' => {
                let hex: String = chars[i..(i + 4).min(chars.len())].iter().collect();
                match u32::from_str_radix(&hex, 16).ok().and_then(char::from_u32) {
                    Some(u) if hex.len() == 4 => {
                        out.push(u);
                        i += 4;
                    }
                    _ => out.push('u'),
                }
            }
            other => out.push(other),
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Catalog entries

/// One piece of furniture of a catalog.
#[derive(Debug, Clone, PartialEq)]
pub struct CatalogEntry {
    /// The entry's number `N` in the properties file (`id#N`, …).
    pub index: usize,
    /// `id#N`: the catalog id (e.g. `eTeks#chair`).
    pub id: String,
    /// `name#N` (English).
    pub name: String,
    /// `category#N`.
    pub category: String,
    /// `model#N`: the model's path inside the archive, without a leading `/`.
    pub model: String,
    /// `width#N`, `depth#N`, `height#N` in centimetres (x, z, y).
    pub width: f32,
    pub depth: f32,
    pub height: f32,
    /// `modelRotation#N`, row-major.
    pub rotation: Option<[[f32; 3]; 3]>,
    /// `doorOrWindow#N`.
    pub door_or_window: bool,
}

/// The entries of a catalog's properties, sorted by their number. Every entry needs an
/// id, a name, a model and a positive, finite width, depth and height; errors name the
/// key (`width#12`).
pub fn catalog_entries(props: &BTreeMap<String, String>) -> Result<Vec<CatalogEntry>> {
    let mut indices: Vec<usize> = props
        .keys()
        .filter_map(|k| k.strip_prefix("id#"))
        .filter_map(|n| n.parse().ok())
        .collect();
    indices.sort_unstable();
    indices.dedup();
    let mut out = Vec::with_capacity(indices.len());
    for n in indices {
        let get = |field: &str| -> Result<String> {
            props
                .get(&format!("{field}#{n}"))
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
                .with_context(|| format!("catalog entry {n}: {field}#{n} is missing"))
        };
        let size = |field: &str| -> Result<f32> {
            let s = get(field)?;
            let v: f32 = s.parse().map_err(|_| {
                anyhow::anyhow!("catalog entry {n}: {field}#{n}={s:?} is not a number")
            })?;
            if !(v.is_finite() && v > 0.0) {
                bail!("catalog entry {n}: {field}#{n}={s:?} must be a positive length");
            }
            Ok(v)
        };
        let rotation = match props.get(&format!("modelRotation#{n}")) {
            None => None,
            Some(s) => {
                let v: Vec<f32> = s
                    .split_ascii_whitespace()
                    .map(|t| t.parse::<f32>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        anyhow::anyhow!(
                            "catalog entry {n}: modelRotation#{n}={s:?} is not 9 numbers"
                        )
                    })?;
                if v.len() != 9 || v.iter().any(|x| !x.is_finite()) {
                    bail!("catalog entry {n}: modelRotation#{n}={s:?} is not 9 finite numbers");
                }
                Some([[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]])
            }
        };
        out.push(CatalogEntry {
            index: n,
            id: get("id")?,
            name: get("name")?,
            category: props
                .get(&format!("category#{n}"))
                .cloned()
                .unwrap_or_default(),
            model: archive_path(&get("model")?),
            width: size("width")?,
            depth: size("depth")?,
            height: size("height")?,
            rotation,
            door_or_window: props
                .get(&format!("doorOrWindow#{n}"))
                .is_some_and(|s| s.trim() == "true"),
        });
    }
    Ok(out)
}

/// A model reference → a path inside the archive: a `jar:…!/path` URL's inner path, a
/// leading `/` dropped.
fn archive_path(model: &str) -> String {
    let inner = match model.rfind("!/") {
        Some(i) => &model[i + 2..],
        None => model,
    };
    inner.trim_start_matches('/').to_string()
}

/// The library model id of a catalog id (see the module docs).
pub fn model_id(catalog_id: &str) -> String {
    let mut s = String::with_capacity(catalog_id.len());
    for c in catalog_id.chars() {
        let c = if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
            c
        } else {
            '-'
        };
        if c == '-' && s.ends_with('-') {
            continue;
        }
        s.push(c);
    }
    s.trim_matches('-').to_string()
}

// ---------------------------------------------------------------------------------------
// The mapping table

/// A parsed mapping table: catalog id → `Some(class)` or `None` (left out).
#[derive(Debug, Clone, Default)]
pub struct CatalogMap {
    map: HashMap<String, Option<String>>,
}

impl CatalogMap {
    /// Parses a table: one `catalog id<TAB>class<TAB>comment` line per entry (the comment
    /// optional), class one of the eight classes or `-`; `#` lines and blank lines are
    /// skipped. Errors give the line number.
    pub fn parse(text: &str) -> Result<CatalogMap> {
        let mut map = HashMap::new();
        for (i, line) in text.lines().enumerate() {
            let no = i + 1;
            if line.trim().is_empty() || line.starts_with('#') {
                continue;
            }
            let mut cols = line.split('\t');
            let id = cols.next().unwrap_or("").trim();
            let class = cols
                .next()
                .with_context(|| format!("mapping table line {no}: expected `id<TAB>class`"))?
                .trim();
            if id.is_empty() {
                bail!("mapping table line {no}: empty catalog id");
            }
            let class = match class {
                "-" => None,
                c if CLASSES.contains(&c) => Some(c.to_string()),
                c => bail!(
                    "mapping table line {no}: class {c:?} of {id:?} is not one of {} or -",
                    CLASSES.join(", ")
                ),
            };
            if map.insert(id.to_string(), class).is_some() {
                bail!("mapping table line {no}: catalog id {id:?} is listed twice");
            }
        }
        Ok(CatalogMap { map })
    }

    /// The committed table, [`DEFAULT_MAP`].
    pub fn default_map() -> CatalogMap {
        CatalogMap::parse(DEFAULT_MAP).expect("the committed mapping table parses")
    }

    /// `None`: the table does not list the id; `Some(None)`: left out; `Some(Some(c))`.
    pub fn lookup(&self, id: &str) -> Option<Option<&str>> {
        self.map.get(id).map(|c| c.as_deref())
    }

    /// Number of listed ids.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether no id is listed.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }
}

// ---------------------------------------------------------------------------------------
// Sources

/// Where a catalog is read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CatalogSource {
    /// A zip archive (`.jar`, `.sh3f`) and the path of the properties file inside it.
    Zip { archive: PathBuf, catalog: String },
    /// A folder holding the properties file (relative path) and the models.
    Dir { root: PathBuf, catalog: String },
}

impl CatalogSource {
    /// A short name for reports (the archive or folder path).
    pub fn label(&self) -> String {
        match self {
            CatalogSource::Zip { archive, .. } => archive.display().to_string(),
            CatalogSource::Dir { root, catalog } => root.join(catalog).display().to_string(),
        }
    }
}

/// The catalogs under `path`: the jar / sh3f file itself, a folder holding
/// [`JAR_CATALOG`] or [`SH3F_CATALOG`] (an unpacked jar or sh3f), or an unpacked
/// package (`usr/share/sweethome3d/sweethome3d.jar`,
/// `usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f`; other packs are ignored).
pub fn find_sources(path: &Path) -> Result<Vec<CatalogSource>> {
    let meta = std::fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    if meta.is_file() {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let catalog = match ext.as_deref() {
            Some("jar") => JAR_CATALOG,
            Some("sh3f") => SH3F_CATALOG,
            _ => bail!(
                "{}: expected sweethome3d.jar, a .sh3f furniture pack or a folder",
                path.display()
            ),
        };
        return Ok(vec![CatalogSource::Zip {
            archive: path.to_path_buf(),
            catalog: catalog.to_string(),
        }]);
    }
    let mut out = Vec::new();
    for catalog in [JAR_CATALOG, SH3F_CATALOG] {
        if path.join(catalog).is_file() {
            out.push(CatalogSource::Dir {
                root: path.to_path_buf(),
                catalog: catalog.to_string(),
            });
        }
    }
    let candidates = [
        ("usr/share/sweethome3d/sweethome3d.jar", JAR_CATALOG),
        ("sweethome3d.jar", JAR_CATALOG),
        (
            "usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f",
            SH3F_CATALOG,
        ),
        ("furniture/BlendSwap-CC-0.sh3f", SH3F_CATALOG),
        (BLENDSWAP_PACK, SH3F_CATALOG),
    ];
    for (rel, catalog) in candidates {
        let p = path.join(rel);
        if p.is_file() {
            out.push(CatalogSource::Zip {
                archive: p,
                catalog: catalog.to_string(),
            });
        }
    }
    if out.is_empty() {
        bail!(
            "{}: no Sweet Home 3D catalog found (expected sweethome3d.jar, {BLENDSWAP_PACK}, an \
             unpacked package with usr/share/sweethome3d/…, or a folder with {SH3F_CATALOG})",
            path.display()
        );
    }
    Ok(out)
}

/// Downloads the two Debian packages into `dir` with `apt-get download` and unpacks
/// them with `dpkg-deb -x` into `dir/root`; returns `dir/root` (give it to
/// [`find_sources`]). Needs the package lists (`apt-get update`) and network access.
pub fn fetch_packages(dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let status = std::process::Command::new("apt-get")
        .arg("download")
        .args(DEBIAN_PACKAGES)
        .current_dir(dir)
        .status()
        .context("running apt-get download (is this a Debian system with apt?)")?;
    if !status.success() {
        bail!(
            "apt-get download {} failed ({status}); run apt-get update first",
            DEBIAN_PACKAGES.join(" ")
        );
    }
    let root = dir.join("root");
    std::fs::create_dir_all(&root)?;
    let mut debs: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.ends_with(".deb")
                    && DEBIAN_PACKAGES
                        .iter()
                        .any(|pkg| n.starts_with(&format!("{pkg}_")))
            })
        })
        .collect();
    debs.sort();
    if debs.len() != DEBIAN_PACKAGES.len() {
        bail!(
            "expected {} .deb files in {}, found {debs:?}",
            DEBIAN_PACKAGES.len(),
            dir.display()
        );
    }
    for deb in &debs {
        let status = std::process::Command::new("dpkg-deb")
            .arg("-x")
            .arg(deb)
            .arg(&root)
            .status()
            .context("running dpkg-deb")?;
        if !status.success() {
            bail!("dpkg-deb -x {} failed ({status})", deb.display());
        }
    }
    Ok(root)
}

/// An opened catalog source: reads files by their archive path.
enum Reader {
    Zip(zip::ZipArchive<std::fs::File>),
    Dir(PathBuf),
}

impl Reader {
    fn open(source: &CatalogSource) -> Result<(Reader, String)> {
        match source {
            CatalogSource::Zip { archive, catalog } => {
                let f = std::fs::File::open(archive)
                    .with_context(|| format!("opening {}", archive.display()))?;
                let z = zip::ZipArchive::new(f)
                    .with_context(|| format!("{}: not a zip archive", archive.display()))?;
                Ok((Reader::Zip(z), catalog.clone()))
            }
            CatalogSource::Dir { root, catalog } => {
                Ok((Reader::Dir(root.clone()), catalog.clone()))
            }
        }
    }

    fn read(&mut self, path: &str) -> Result<Vec<u8>> {
        match self {
            Reader::Zip(z) => {
                let mut f = z
                    .by_name(path)
                    .with_context(|| format!("{path}: not in the archive"))?;
                let mut buf = Vec::with_capacity(f.size() as usize);
                f.read_to_end(&mut buf)
                    .with_context(|| format!("{path}: reading from the archive"))?;
                Ok(buf)
            }
            Reader::Dir(root) => {
                if Path::new(path)
                    .components()
                    .any(|c| !matches!(c, std::path::Component::Normal(_)))
                {
                    bail!("{path}: model path leaves the catalog folder");
                }
                let p = root.join(path);
                std::fs::read(&p).with_context(|| format!("reading {}", p.display()))
            }
        }
    }
}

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
    // Bounds of the vertices that faces use (models may carry stray vertices).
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
    // Drop vertices no face uses, so the library's bounding-box normalisation sees the
    // same box.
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
    mesh.validate()
        .with_context(|| format!("{}: invalid mesh after placing it", entry.model))?;
    Ok(mesh)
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

fn prepare_out(out: &Path, replace: bool) -> Result<()> {
    match std::fs::read_dir(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            return Ok(());
        }
        Err(e) => return Err(e).with_context(|| format!("{}", out.display())),
        Ok(mut it) => {
            if it.next().is_none() {
                return Ok(());
            }
        }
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
    for f in [crate::mesh::split::SPLIT_FILE, "catalog.json"] {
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
    /// src/mesh/catalog_map.tsv.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Remove the class folders, split.json and catalog.json in --out first.
    #[arg(long)]
    pub replace: bool,
}

/// Runs `import-catalog`: imports the sources into `a.out` and prints the per-class
/// counts of each part (unmapped and failed entries to stderr).
pub fn run_import(a: &ImportArgs) -> Result<()> {
    let map = match &a.map {
        None => CatalogMap::default_map(),
        Some(p) => CatalogMap::parse(
            &std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("--map {}: {e}", p.display()))?,
        )
        .map_err(|e| anyhow::anyhow!("--map {}: {e:#}", p.display()))?,
    };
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
    println!("class     database validation test");
    let mut total = [0usize; 3];
    for (class, c) in &report.counts {
        let n: Vec<usize> = LibraryPart::ALL.iter().map(|p| c[p]).collect();
        for i in 0..3 {
            total[i] += n[i];
        }
        println!("{class:<9} {:>8} {:>10} {:>4}", n[0], n[1], n[2]);
    }
    println!(
        "{:<9} {:>8} {:>10} {:>4}",
        "all", total[0], total[1], total[2]
    );
    println!(
        "wrote {} ({} models of {} catalog entries; split.json, catalog.json)",
        a.out.display(),
        report.imported().count(),
        report.entries.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_vertex_faces_are_left_out_and_counted() {
        let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\nf 1 2 3\nf 2 3\r\n";
        let (clean, n) = drop_short_faces(obj);
        assert_eq!(n, 2);
        let m = parse_obj(&clean).unwrap();
        assert_eq!(m.triangle_count(), 1);
        let whole = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        assert_eq!(
            drop_short_faces(whole),
            (std::borrow::Cow::Borrowed(&whole[..]), 0)
        );
        assert!(
            parse_obj(obj).is_err(),
            "the plain reader still refuses them"
        );
    }
    use crate::mesh::library::MeshLibrary;
    use std::fs;

    #[test]
    fn properties_syntax() {
        let text = b"# comment\n! also\nid#1=eTeks#chair\nname#1 = Chaise \\\n   longue\nkey:v\n\
                     esc=a\\tb\\u00e9\\\\\nlatin=caf\xe9\nspaced key2\n  \nempty=\n";
        let p = parse_properties(text);
        assert_eq!(p["id#1"], "eTeks#chair");
        assert_eq!(p["name#1"], "Chaise longue");
        assert_eq!(p["key"], "v");
        assert_eq!(p["esc"], "a\tb\u{e9}\\");
        assert_eq!(p["latin"], "caf\u{e9}");
        assert_eq!(p["spaced"], "key2");
        assert_eq!(p["empty"], "");
        assert_eq!(p.len(), 7);
    }

    #[test]
    fn entries_need_their_fields_and_errors_name_them() {
        let ok = "id#3=a#b\nname#3=B\nmodel#3=/x/b.obj\nwidth#3=10\ndepth#3=20\nheight#3=30\n\
                  modelRotation#3=1 0 0 0 0 1 0 -1 0\n";
        let e = catalog_entries(&parse_properties(ok.as_bytes())).unwrap();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].model, "x/b.obj");
        assert_eq!(e[0].rotation.unwrap()[2], [0.0, -1.0, 0.0]);
        let err = |t: &str| {
            format!(
                "{:#}",
                catalog_entries(&parse_properties(t.as_bytes())).unwrap_err()
            )
        };
        assert!(err(&ok.replace("width#3=10", "width#3=ten")).contains("width#3"));
        assert!(err(&ok.replace("depth#3=20", "depth#3=-2")).contains("depth#3"));
        assert!(err(&ok.replace("model#3=/x/b.obj\n", "")).contains("model#3 is missing"));
        assert!(err(&ok.replace("0 -1 0", "0 -1")).contains("modelRotation#3"));
        assert_eq!(archive_path("jar:file:/a.jar!/dir/m.obj"), "dir/m.obj");
        assert_eq!(
            model_id("Blend Swap CC-0#oakChair"),
            "Blend-Swap-CC-0-oakChair"
        );
        assert_eq!(model_id("eTeks#chair"), "eTeks-chair");
    }

    #[test]
    fn map_table_parses_and_rejects_bad_lines() {
        let m = CatalogMap::parse("# c\nA#1\tchair\tA chair\nA#2\t-\tbat\n\n").unwrap();
        assert_eq!(m.lookup("A#1"), Some(Some("chair")));
        assert_eq!(m.lookup("A#2"), Some(None));
        assert_eq!(m.lookup("A#3"), None);
        assert!(
            CatalogMap::parse("A\tstool\n")
                .unwrap_err()
                .to_string()
                .contains("line 1")
        );
        assert!(
            CatalogMap::parse("A\tchair\nA\tlamp\n")
                .unwrap_err()
                .to_string()
                .contains("twice")
        );
        assert!(CatalogMap::parse("A chair\n").is_err());
    }

    #[test]
    fn committed_map_is_valid_and_reviewed_cases_hold() {
        let m = CatalogMap::default_map();
        assert!(m.len() >= 275, "{}", m.len());
        assert_eq!(m.lookup("Blend Swap CC-0#desklamp"), Some(Some("lamp")));
        assert_eq!(m.lookup("Blend Swap CC-0#tennisRacket"), Some(None));
        assert_eq!(m.lookup("eTeks#chair"), Some(Some("chair")));
        assert_eq!(m.lookup("eTeks#bed140x190"), Some(None));
        assert_eq!(
            m.lookup("Blend Swap CC-0#cartoon_biplane"),
            Some(Some("airplane"))
        );
        // Only the two allowed catalogs are in it.
        for line in DEFAULT_MAP
            .lines()
            .filter(|l| !l.starts_with('#') && !l.is_empty())
        {
            let id = line.split('\t').next().unwrap();
            assert!(
                id.starts_with("eTeks#") || id.starts_with("Blend Swap CC-0#"),
                "{id}"
            );
        }
    }

    // A box 2 × 1 × 4 (x, y, z) with an extra marker vertex pair making a thin
    // triangle at +z (the model's "front" before rotation), as quads, with groups,
    // materials, texture coordinates and a negative index.
    const BOX: &str = "mtllib box.mtl\no box\ng body\nusemtl wood\n\
        v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nv 0 0 4\nv 2 0 4\nv 2 1 4\nv 0 1 4\n\
        vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n\
        f 1/1 4/2 3/3 2/1\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\ns 1\nf -7 -6 -2 -3\n\
        v 99 99 99\n";

    fn write(path: &Path, bytes: &[u8]) {
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, bytes).unwrap();
    }

    const CATALOG: &str = "id=Test#catalog\n\
        id#1=T#chair\nname#1=Chair\ncategory#1=Living room\nmodel#1=/models/box.obj\n\
        width#1=50\ndepth#1=40\nheight#1=90\nmodelRotation#1=0 0 1 0 1 0 -1 0 0\n\
        id#2=T#bat\nname#2=Table tennis bat\nmodel#2=/models/box.obj\nwidth#2=15\ndepth#2=1\nheight#2=25\n\
        id#3=T#new\nname#3=New thing\nmodel#3=/models/box.obj\nwidth#3=1\ndepth#3=1\nheight#3=1\n\
        id#4=T#broken\nname#4=Broken lamp\nmodel#4=/models/missing.obj\nwidth#4=1\ndepth#4=1\nheight#4=1\n";
    const MAP: &str = "T#chair\tchair\tChair\nT#bat\t-\tTable tennis bat\nT#broken\tlamp\tBroken\nZ#sofa\tsofa\tZip sofa\n";

    #[test]
    fn imports_a_tiny_catalog_from_a_folder_and_a_zip() {
        let dir = tempfile::tempdir().unwrap();
        let cat = dir.path().join("cat");
        write(&cat.join(SH3F_CATALOG), CATALOG.as_bytes());
        write(&cat.join("models/box.obj"), BOX.as_bytes());
        // The same box in a zipped pack, as a sofa.
        let sh3f = dir.path().join("BlendSwap-CC-0.sh3f");
        {
            use std::io::Write;
            let mut z = zip::ZipWriter::new(fs::File::create(&sh3f).unwrap());
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored);
            z.start_file(SH3F_CATALOG, opts).unwrap();
            z.write_all(
                b"id#1=Z#sofa\nname#1=Sofa\nmodel#1=/m/box.obj\nwidth#1=200\ndepth#1=90\nheight#1=80\n",
            )
            .unwrap();
            z.start_file("m/box.obj", opts).unwrap();
            z.write_all(BOX.as_bytes()).unwrap();
            z.finish().unwrap();
        }
        let mut sources = find_sources(&cat).unwrap();
        sources.extend(find_sources(&sh3f).unwrap());
        assert_eq!(sources.len(), 2);
        let out = dir.path().join("lib");
        let map = CatalogMap::parse(MAP).unwrap();
        let report = import_catalogs(&sources, &map, &out, false).unwrap();

        let imported: Vec<(&str, &str)> = report
            .imported()
            .map(|e| (e.class.as_deref().unwrap(), e.model.as_deref().unwrap()))
            .collect();
        assert_eq!(imported, [("chair", "T-chair"), ("sofa", "Z-sofa")]);
        assert_eq!(
            report
                .unmapped()
                .map(|e| e.catalog_id.as_str())
                .collect::<Vec<_>>(),
            ["T#new"]
        );
        let failed: Vec<&EntryReport> = report.failed().collect();
        assert_eq!(failed.len(), 1);
        assert!(failed[0].left_out.as_ref().unwrap().contains("missing.obj"));
        let bat = report
            .entries
            .iter()
            .find(|e| e.catalog_id == "T#bat")
            .unwrap();
        assert_eq!(bat.left_out.as_deref(), Some(MAPPED_TO_NONE));

        // The chair: rotated (z → -x), sized 0.5 × 0.9 × 0.4 m, on the floor, centred;
        // the stray vertex is gone and the box's 6 quads are 12 triangles.
        let chair = parse_obj(&fs::read(out.join("chair/T-chair.obj")).unwrap()).unwrap();
        assert_eq!(chair.triangle_count(), 12);
        assert_eq!(chair.vertex_count(), 8);
        let (lo, hi) = chair.bounds().unwrap();
        for (a, want) in [(0, 0.5f32), (1, 0.9), (2, 0.4)] {
            assert!(
                (hi[a] - lo[a] - want).abs() < 1e-5,
                "axis {a}: {lo:?} {hi:?}"
            );
        }
        assert!(lo[1].abs() < 1e-6 && (lo[0] + hi[0]).abs() < 1e-6 && (lo[2] + hi[2]).abs() < 1e-6);
        // Rotation p' = (z, y, -x): the box's long z side (4) became x, so the source
        // vertex (2, 0, 0) (far +x) ends at -z, and (0, 0, 4) at +x.
        let has = |p: [f32; 3]| {
            chair
                .positions
                .iter()
                .any(|q| (0..3).all(|a| (q[a] - p[a]).abs() < 1e-5))
        };
        assert!(has([0.25, 0.0, 0.2]) && has([-0.25, 0.0, -0.2]));

        // The library reader sees the layout; split.json and catalog.json are written.
        let lib = MeshLibrary::open(&out).unwrap();
        assert_eq!(lib.classes(), ["chair", "sofa"]);
        let split = SplitFile::load(&out).unwrap().unwrap();
        assert_eq!(split.part("chair", "T-chair"), Some(part_of("T-chair")));
        assert_eq!(split.models.len(), 2);
        let json: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(out.join("catalog.json")).unwrap()).unwrap();
        assert_eq!(json["entries"].as_array().unwrap().len(), 5);

        // A non-empty output folder is refused unless --replace, which keeps other files.
        let again = import_catalogs(&sources, &map, &out, false).unwrap_err();
        assert!(again.to_string().contains("--replace"), "{again}");
        write(&out.join("notes.txt"), b"keep");
        import_catalogs(&sources[..1], &map, &out, true).unwrap();
        assert!(out.join("notes.txt").is_file() && !out.join("sofa").exists());
    }

    #[test]
    fn sources_are_found_in_an_unpacked_package_and_other_packs_are_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let r = dir.path();
        write(&r.join("usr/share/sweethome3d/sweethome3d.jar"), b"x");
        write(
            &r.join("usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f"),
            b"x",
        );
        // A made-up pack name (an empty file): any pack but BlendSwap-CC-0 is skipped.
        let other = format!("Unlisted.{}", "sh3f");
        write(&r.join("usr/share/sweethome3d/furniture").join(other), b"x");
        let s = find_sources(r).unwrap();
        assert_eq!(s.len(), 2);
        assert!(s.iter().all(|s| !s.label().contains("Unlisted")));
        assert!(find_sources(&r.join("usr/share")).is_err());
        let txt = r.join("a.txt");
        write(&txt, b"x");
        assert!(
            find_sources(&txt)
                .unwrap_err()
                .to_string()
                .contains("expected")
        );
        // A file that is not a zip fails when opened, naming it.
        let err =
            import_catalogs(&s[..1], &CatalogMap::default(), &r.join("o"), false).unwrap_err();
        assert!(format!("{err:#}").contains("sweethome3d.jar"), "{err:#}");
    }
}
