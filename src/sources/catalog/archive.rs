//! Where catalogs come from: the jar / sh3f archives or unpacked folders of the two
//! Debian packages ([`find_sources`], [`fetch_packages`]) and a reader of files by their
//! archive path. Imports: nothing of the crate.

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::{BLENDSWAP_PACK, DEBIAN_PACKAGES, JAR_CATALOG, SH3F_CATALOG};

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

/// An opened catalog source (or any zip archive or folder the vehicle importer reads):
/// reads and lists files by their archive path.
pub(crate) enum Reader {
    Zip(zip::ZipArchive<std::fs::File>),
    Dir(PathBuf),
}

impl Reader {
    pub(super) fn open(source: &CatalogSource) -> Result<(Reader, String)> {
        match source {
            CatalogSource::Zip { archive, catalog } => Ok((Reader::zip(archive)?, catalog.clone())),
            CatalogSource::Dir { root, catalog } => {
                Ok((Reader::Dir(root.clone()), catalog.clone()))
            }
        }
    }

    /// Opens a zip archive.
    pub(crate) fn zip(archive: &Path) -> Result<Reader> {
        let f = std::fs::File::open(archive)
            .with_context(|| format!("opening {}", archive.display()))?;
        let z = zip::ZipArchive::new(f)
            .with_context(|| format!("{}: not a zip archive", archive.display()))?;
        Ok(Reader::Zip(z))
    }

    /// The files whose archive path starts with `prefix` (`/`-separated, sorted). In a
    /// folder, hidden entries are skipped and folders that cannot be read are an error.
    pub(crate) fn list(&self, prefix: &str) -> Result<Vec<String>> {
        let mut out: Vec<String> = match self {
            Reader::Zip(z) => z
                .file_names()
                .filter_map(|n| n.ok())
                .filter(|n| n.starts_with(prefix) && !n.ends_with('/'))
                .map(|n| n.into_owned())
                .collect(),
            Reader::Dir(root) => {
                let mut out = Vec::new();
                let mut stack = vec![String::new()];
                while let Some(rel) = stack.pop() {
                    let dir = root.join(&rel);
                    for item in std::fs::read_dir(&dir)
                        .with_context(|| format!("listing {}", dir.display()))?
                    {
                        let item = item?;
                        let Ok(name) = item.file_name().into_string() else {
                            continue;
                        };
                        if name.starts_with('.') {
                            continue;
                        }
                        let path = if rel.is_empty() {
                            name
                        } else {
                            format!("{rel}/{name}")
                        };
                        // Descend only where the prefix can still match.
                        if item.file_type()?.is_dir() {
                            let d = format!("{path}/");
                            if d.starts_with(prefix) || prefix.starts_with(&d) {
                                stack.push(path);
                            }
                        } else if path.starts_with(prefix) {
                            out.push(path);
                        }
                    }
                }
                out
            }
        };
        out.sort();
        Ok(out)
    }

    pub(crate) fn read(&mut self, path: &str) -> Result<Vec<u8>> {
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
