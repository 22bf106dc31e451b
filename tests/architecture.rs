//! The architecture's boundaries, enforced: ARCHITECTURE.md's code map names every
//! top-level module of `src/` in layer order (bottom up), with the `crate::` modules its
//! library code imports (`Imports: ...`) and those it must never import (`Never: ...`).
//! This test reads the map and the source and fails when
//!
//! * a top-level module is missing from the map, or the map names one that is gone;
//! * a module's library code imports a module the map does not list for it, or one on
//!   its `Never` list;
//! * a module imports a module listed after it (an upward import);
//! * the modules' imports form a circle (checked on the imports themselves, whatever the
//!   map says);
//! * a Rust file outside `src/shapes/` and the test files has more than 900 lines, or the
//!   CLI binary more than 300.
//!
//! Library code is everything under `src/` except `src/bin/`, files named `tests.rs`, and
//! `#[cfg(test)]` items; comments and string literals are skipped.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// One entry of the code map.
#[derive(Debug)]
struct MapEntry {
    name: String,
    imports: BTreeSet<String>,
    never: BTreeSet<String>,
}

/// The backticked names in `s` (up to the first `.` that ends the list).
fn names(s: &str) -> BTreeSet<String> {
    let list = match s.find(". ") {
        Some(i) => &s[..i],
        None => s.trim_end_matches('.'),
    };
    list.split('`')
        .skip(1)
        .step_by(2)
        .map(|n| n.trim_end_matches('/').trim_end_matches(".rs").to_string())
        .collect()
}

/// The code map: the lines `- **`name`** …` of the "## Code map" section, in order.
fn code_map() -> Vec<MapEntry> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("ARCHITECTURE.md")).unwrap();
    let section = text
        .split("\n## Code map")
        .nth(1)
        .expect("ARCHITECTURE.md has a '## Code map' section");
    let section = section.split("\n## ").next().unwrap();
    let mut out = Vec::new();
    for line in section.lines() {
        let Some(rest) = line.strip_prefix("- **`") else {
            continue;
        };
        let name = rest.split('`').next().unwrap();
        let name = name
            .trim_end_matches('/')
            .trim_end_matches(".rs")
            .to_string();
        let imports = match line.find("Imports: ") {
            Some(i) => names(&line[i + "Imports: ".len()..]),
            None => panic!("code map line of `{name}` has no 'Imports: …'"),
        };
        let never = match line.find("Never: ") {
            Some(i) => names(&line[i + "Never: ".len()..]),
            None => BTreeSet::new(),
        };
        out.push(MapEntry {
            name,
            imports,
            never,
        });
    }
    out
}

/// The source with comments, string and char literals blanked out.
fn strip_comments_and_strings(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b[i] == b'r'
            && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#'))
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
        {
            // Raw string r"…" / r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(b[i] as char);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' {
            // A char literal ('a', '\n', '\'') or a lifetime ('a): skip only the former.
            let close = if b.get(i + 1) == Some(&b'\\') {
                b[i + 2..]
                    .iter()
                    .position(|&c| c == b'\'')
                    .map(|p| i + 2 + p)
            } else if b.get(i + 2) == Some(&b'\'') {
                Some(i + 2)
            } else {
                None
            };
            match close {
                Some(c) => {
                    out.push_str("' '");
                    i = c + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            let ch = src[i..].chars().next().unwrap();
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

/// Removes every item behind `#[cfg(test)]` (a `mod … { … }` block, or a `mod …;`).
fn strip_test_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(i) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..i]);
        let after = &rest[i..];
        // The item ends at its `;` (before any `{`) or at the `}` that closes its block.
        let semi = after.find(';');
        let brace = after.find('{');
        let end = match (semi, brace) {
            (Some(s), Some(b)) if s < b => s + 1,
            (Some(s), None) => s + 1,
            (_, Some(b)) => {
                let mut depth = 0usize;
                let mut end = after.len();
                for (k, c) in after[b..].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = b + k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                end
            }
            (None, None) => after.len(),
        };
        rest = &after[end..];
    }
    out.push_str(rest);
    out
}

/// The top-level modules `crate::…` named in `code` (paths and `use` groups).
fn crate_imports(code: &str, known: &BTreeSet<String>) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // e.g. `shapecrate::` (never), `$crate::` is fine below.
        }
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a, b::{c, d}, e}`: the first segment of each top-level entry.
            let mut depth = 0usize;
            let mut entry_start = true;
            let mut word = String::new();
            for c in group.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        entry_start = false;
                    }
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        if !word.is_empty() {
                            found.insert(std::mem::take(&mut word));
                        }
                        entry_start = true;
                    }
                    c if c.is_alphanumeric() || c == '_' => {
                        if entry_start {
                            word.push(c);
                        }
                    }
                    _ => {
                        if entry_start && !word.is_empty() {
                            found.insert(std::mem::take(&mut word));
                            entry_start = false;
                        }
                    }
                }
            }
            if !word.is_empty() {
                found.insert(word);
            }
        } else {
            let word: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            found.insert(word);
        }
    }
    found.retain(|m| known.contains(m));
    found
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules of `src/` and, for each, the modules its library code imports.
fn module_imports() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(ROOT).join("src");
    let mut modules = BTreeSet::new();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        if name == "lib"
            || name == "bin"
            || (p.is_file() && p.extension().is_none_or(|x| x != "rs"))
        {
            continue;
        }
        modules.insert(name);
    }
    let mut graph: BTreeMap<String, BTreeSet<String>> = modules
        .iter()
        .map(|m| (m.clone(), BTreeSet::new()))
        .collect();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = top.trim_end_matches(".rs").to_string();
        if top == "bin" || top == "lib" || f.file_name().unwrap() == "tests.rs" {
            continue;
        }
        let code = strip_test_items(&strip_comments_and_strings(
            &std::fs::read_to_string(&f).unwrap(),
        ));
        let imports = crate_imports(&code, &modules);
        let entry = graph.get_mut(&top).unwrap();
        entry.extend(imports.into_iter().filter(|m| *m != top));
    }
    graph
}

/// A circle through `start`, if any.
fn circle_through(graph: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        g: &BTreeMap<String, BTreeSet<String>>,
        at: &str,
        start: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in g.get(at).into_iter().flatten() {
            if next == start {
                path.push(next.clone());
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(g, next, start, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    let mut seen = BTreeSet::new();
    walk(graph, start, start, &mut path, &mut seen).then_some(path)
}

#[test]
fn no_import_circle_between_modules() {
    let graph = module_imports();
    let circles: Vec<String> = graph
        .keys()
        .filter_map(|m| circle_through(&graph, m))
        .map(|c| c.join(" → "))
        .collect();
    assert!(
        circles.is_empty(),
        "import circles:\n{}",
        circles.join("\n")
    );
}

#[test]
fn the_code_map_is_true_and_its_rules_hold() {
    let map = code_map();
    let graph = module_imports();
    let mut problems = Vec::new();
    let listed: BTreeSet<&str> = map.iter().map(|e| e.name.as_str()).collect();
    for m in graph.keys() {
        if !listed.contains(m.as_str()) {
            problems.push(format!("`{m}` is not in ARCHITECTURE.md's code map"));
        }
    }
    let position: BTreeMap<&str, usize> = map
        .iter()
        .enumerate()
        .map(|(i, e)| (e.name.as_str(), i))
        .collect();
    for e in &map {
        let Some(actual) = graph.get(&e.name) else {
            problems.push(format!(
                "the code map names `{}`, which is not a module",
                e.name
            ));
            continue;
        };
        for i in actual {
            if !e.imports.contains(i) {
                problems.push(format!(
                    "`{}` imports `{i}`, which its code map line does not list",
                    e.name
                ));
            }
            if e.never.contains(i) {
                problems.push(format!(
                    "`{}` imports `{i}`, which it must never import",
                    e.name
                ));
            }
            if position
                .get(i.as_str())
                .is_some_and(|&p| p > position[e.name.as_str()])
            {
                problems.push(format!(
                    "`{}` imports `{i}`, a module above it in the code map",
                    e.name
                ));
            }
        }
        for i in &e.imports {
            if !actual.contains(i) {
                problems.push(format!(
                    "the code map says `{}` imports `{i}`, but it does not",
                    e.name
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn no_rust_file_is_too_long() {
    let mut files = Vec::new();
    rust_files(&Path::new(ROOT).join("src"), &mut files);
    let mut long = Vec::new();
    for f in files {
        let rel = f.strip_prefix(ROOT).unwrap().to_string_lossy().to_string();
        if rel.starts_with("src/shapes/") || rel.ends_with("/tests.rs") {
            continue;
        }
        let lines = std::fs::read_to_string(&f).unwrap().lines().count();
        let limit = if rel == "src/bin/shapecomplete.rs" {
            300
        } else {
            900
        };
        if lines > limit {
            long.push(format!("{rel}: {lines} lines (limit {limit})"));
        }
    }
    assert!(
        long.is_empty(),
        "files over the limit:\n{}",
        long.join("\n")
    );
}

#[test]
fn the_checker_reads_imports_as_meant() {
    let known: BTreeSet<String> = [
        "grid",
        "mesh",
        "conventions",
        "pipeline",
        "rng",
        "shard",
        "vec3",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    let code = strip_test_items(&strip_comments_and_strings(
        "use crate::{grid::{Grid, Pyramid}, mesh::Mesh};\n\
         use crate::{rng, shard,\n    vec3};\n\
         // use crate::pipeline;\n\
         /// [`crate::pipeline::Completer`]\n\
         let s = \"crate::pipeline\";\n\
         fn f<'a>(x: &'a str) -> char { 'c' }\n\
         let c = crate::conventions::TRUNCATION;\n\
         #[cfg(test)]\nmod tests { use crate::pipeline::Completer; }\n",
    ));
    let found = crate_imports(&code, &known);
    let expected: BTreeSet<String> = ["grid", "mesh", "conventions", "rng", "shard", "vec3"]
        .into_iter()
        .map(String::from)
        .collect();
    assert_eq!(found, expected);
    let mut g = BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["a".to_string()]));
    assert!(circle_through(&g, "a").is_some());
    g.insert("b".to_string(), BTreeSet::new());
    assert!(circle_through(&g, "a").is_none());
}
