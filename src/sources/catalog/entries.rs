//! The catalog's text: Java `.properties` files, the furniture entries they describe,
//! the library model id of a catalog id, and the reviewed mapping table (catalog id →
//! class or left out). Imports: `conventions`.

use std::collections::{BTreeMap, HashMap};

use anyhow::{Context, Result, bail};

use super::DEFAULT_MAP;
use crate::conventions::CLASSES;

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
pub(super) fn archive_path(model: &str) -> String {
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
    notes: HashMap<String, String>,
}

impl CatalogMap {
    /// Parses a table: one `catalog id<TAB>class<TAB>comment` line per entry (the comment
    /// optional), class one of the eight classes or `-`; `#` lines and blank lines are
    /// skipped. Errors give the line number.
    pub fn parse(text: &str) -> Result<CatalogMap> {
        let mut map = HashMap::new();
        let mut notes = HashMap::new();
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
            let note = cols.collect::<Vec<_>>().join("\t");
            if !note.trim().is_empty() {
                notes.insert(id.to_string(), note.trim().to_string());
            }
        }
        Ok(CatalogMap { map, notes })
    }

    /// The committed table, [`DEFAULT_MAP`].
    pub fn default_map() -> CatalogMap {
        CatalogMap::parse(DEFAULT_MAP).expect("the committed mapping table parses")
    }

    /// `None`: the table does not list the id; `Some(None)`: left out; `Some(Some(c))`.
    pub fn lookup(&self, id: &str) -> Option<Option<&str>> {
        self.map.get(id).map(|c| c.as_deref())
    }

    /// The comment column of a listed id, if it has one.
    pub fn note(&self, id: &str) -> Option<&str> {
        self.notes.get(id).map(String::as_str)
    }

    /// The listed ids that start with `prefix`, sorted.
    pub fn ids_with_prefix(&self, prefix: &str) -> Vec<&str> {
        let mut v: Vec<&str> = self
            .map
            .keys()
            .filter(|k| k.starts_with(prefix))
            .map(String::as_str)
            .collect();
        v.sort_unstable();
        v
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
