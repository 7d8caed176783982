//! The codemap's invariants, checked on the sources (ARCHITECTURE.md states them): every
//! production file of a crate opens with a comment saying what it owns, no production file is
//! over 900 lines, and no two top-level modules of a
//! crate import each other, directly or around a circle — following `crate::` paths, grouped
//! `use crate::{…}` and the names the crate root re-exports (a child module counts as its
//! top-level module; inline `#[cfg(test)]` modules do not count); and ARCHITECTURE.md itself
//! names every module within a length read in ten minutes.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The most lines a production source file may have.
const MAX_LINES: usize = 900;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every `.rs` file below `dir`, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                todo.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Each crate under `server/`: its name (the folder) and its `src` folder.
fn crates() -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(repo_root().join("server"))
        .expect("server/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("src").is_dir())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                p.join("src"),
            )
        })
        .collect();
    out.sort();
    assert!(out.len() >= 7, "crates found: {out:?}");
    out
}

/// The most words ARCHITECTURE.md may have: a map one reads in ten minutes.
const MAX_MAP_WORDS: usize = 2500;

/// The modules of the crate whose sources are in `src`, as paths below it without the
/// extension (`engine/network`; a `mod.rs` stands for its folder; the roots left out).
fn modules(src: &Path) -> Vec<String> {
    rust_files(src)
        .iter()
        .filter_map(|f| {
            let rel = f.strip_prefix(src).ok()?.with_extension("");
            let rel = rel.to_string_lossy().replace('\\', "/");
            let rel = rel.strip_suffix("/mod").unwrap_or(&rel).to_owned();
            (!matches!(rel.as_str(), "lib" | "main")).then_some(rel)
        })
        .collect()
}

#[test]
fn the_codemap_names_every_module_in_a_readable_length() {
    let map = std::fs::read_to_string(repo_root().join("ARCHITECTURE.md")).unwrap();
    let words = map.split_whitespace().count();
    assert!(
        words <= MAX_MAP_WORDS,
        "ARCHITECTURE.md has {words} words, at most {MAX_MAP_WORDS}"
    );
    // A module is named as `name` or as `parent/name` (its folder's path) in backticks.
    let named: BTreeSet<&str> = map
        .split('`')
        .skip(1)
        .step_by(2)
        .flat_map(|quoted| quoted.split([' ', ',']))
        .map(|n| n.trim_end_matches('/'))
        .collect();
    let mut unnamed = Vec::new();
    for (krate, src) in crates() {
        for m in modules(&src) {
            // `engine/network` is named as `engine/network`, or as `network` in a map that
            // names `engine` (a folder's list of its modules); a top-level module by its name.
            let (parent, leaf) = m.rsplit_once('/').unwrap_or(("", &m));
            let is_named = named.iter().any(|n| {
                *n == m
                    || n.ends_with(&format!("/{m}"))
                    || (n.contains('/') && m.ends_with(&format!("/{n}")))
            }) || (!parent.is_empty() && named.contains(leaf) && {
                let parent_leaf = parent.rsplit('/').next().unwrap_or(parent);
                named.contains(parent) || named.contains(parent_leaf)
            });
            if !is_named {
                unnamed.push(format!("{krate}: {m}"));
            }
        }
    }
    assert!(
        unnamed.is_empty(),
        "modules ARCHITECTURE.md does not name: {unnamed:#?}"
    );
}

fn relative(p: &Path) -> String {
    p.strip_prefix(repo_root())
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

#[test]
fn every_production_file_says_what_it_owns() {
    let mut silent = Vec::new();
    for (_, src) in crates() {
        for f in rust_files(&src) {
            let text = std::fs::read_to_string(&f).unwrap();
            if !text.trim_start().starts_with("//!") {
                silent.push(relative(&f));
            }
        }
    }
    assert!(
        silent.is_empty(),
        "files without an opening `//!` comment: {silent:?}"
    );
}

#[test]
fn no_production_file_is_over_the_limit() {
    let mut over = Vec::new();
    for (_, src) in crates() {
        for f in rust_files(&src) {
            let lines = std::fs::read_to_string(&f).unwrap().lines().count();
            if lines > MAX_LINES {
                over.push(format!("{}: {lines} lines", relative(&f)));
            }
        }
    }
    assert!(
        over.is_empty(),
        "over {MAX_LINES} lines: split by concept\n{}",
        over.join("\n")
    );
}

/// The text of a source file without its inline `#[cfg(test)] mod … {` module (by convention
/// the end of the file) and without comment lines.
fn production_text(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let mut end = lines.len();
    for i in 0..lines.len().saturating_sub(1) {
        if lines[i].trim() == "#[cfg(test)]"
            && lines[i + 1].trim_start().starts_with("mod ")
            && lines[i + 1].trim_end().ends_with('{')
        {
            end = i;
            break;
        }
    }
    lines[..end]
        .iter()
        .filter(|l| !l.trim_start().starts_with("//"))
        .copied()
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The first path segments of every `crate::…` path in `text`, groups expanded:
/// `crate::a::b` gives `a`; `crate::{a::b, C}` gives `a` and `C`.
fn crate_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let bytes: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i + 7 <= bytes.len() {
        let starts = bytes[i..i + 7].iter().collect::<String>() == "crate::"
            && (i == 0 || !is_ident(bytes[i - 1]));
        if !starts {
            i += 1;
            continue;
        }
        i += 7;
        if i < bytes.len() && bytes[i] == '{' {
            // A group: its items at depth one.
            let mut depth = 0;
            let mut item = String::new();
            while i < bytes.len() {
                let c = bytes[i];
                match c {
                    '{' => {
                        depth += 1;
                        if depth > 1 {
                            item.push(c);
                        }
                    }
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                        item.push(c);
                    }
                    ',' if depth == 1 => {
                        out.push(first_segment(&item));
                        item.clear();
                    }
                    _ => item.push(c),
                }
                i += 1;
            }
            out.push(first_segment(&item));
        } else {
            let seg: String = bytes[i..].iter().take_while(|c| is_ident(**c)).collect();
            out.push(seg);
        }
    }
    out.retain(|s| !s.is_empty() && s != "self");
    out
}

fn first_segment(item: &str) -> String {
    item.trim().chars().take_while(|c| is_ident(*c)).collect()
}

/// Names the crate root re-exports, with the top-level module each comes from
/// (`pub use robot::ik::{Elbow, …}` maps `Elbow` to `robot`).
fn root_exports(lib: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let text = production_text(lib);
    for stmt in text.split(';') {
        let s = stmt.trim();
        let Some(rest) = s
            .strip_prefix("pub use ")
            .or_else(|| s.strip_prefix("pub(crate) use "))
        else {
            continue;
        };
        let module = first_segment(rest);
        if let Some(open) = rest.find('{') {
            let inner = &rest[open + 1..rest.rfind('}').unwrap_or(rest.len())];
            for name in inner.split(',') {
                let name = name.trim().rsplit("as ").next().unwrap_or("").trim();
                let last = name.rsplit("::").next().unwrap_or(name);
                if !last.is_empty() {
                    out.insert(last.to_owned(), module.clone());
                }
            }
        } else {
            let last = rest
                .rsplit(" as ")
                .next()
                .unwrap_or(rest)
                .rsplit("::")
                .next()
                .unwrap_or("")
                .trim();
            if !last.is_empty() && last != module {
                out.insert(last.to_owned(), module);
            }
        }
    }
    out
}

/// The top-level module a source file belongs to (`None` for the crate root).
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .into_owned();
    let name = first.trim_end_matches(".rs").to_owned();
    (name != "lib" && name != "main").then_some(name)
}

/// The modules of a crate's import graph that lie on a circle, and the edges between them.
fn circles(src: &Path) -> Vec<(String, String)> {
    let files = rust_files(src);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| top_module(src, f)).collect();
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap_or_default();
    let exports = root_exports(&lib);
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let Some(from) = top_module(src, f) else {
            continue;
        };
        let text = production_text(&std::fs::read_to_string(f).unwrap());
        for seg in crate_paths(&text) {
            let to = if modules.contains(&seg) {
                Some(seg)
            } else {
                exports.get(&seg).cloned()
            };
            if let Some(to) = to
                && to != from
            {
                edges.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    // An edge a → b lies on a circle when b reaches a.
    let reaches = |from: &str, to: &str| -> bool {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from.to_owned()];
        while let Some(m) = todo.pop() {
            if m == to {
                return true;
            }
            if seen.insert(m.clone()) {
                todo.extend(edges.get(&m).into_iter().flatten().cloned());
            }
        }
        false
    };
    let mut out = Vec::new();
    for (a, tos) in &edges {
        for b in tos {
            if reaches(b, a) {
                out.push((a.clone(), b.clone()));
            }
        }
    }
    out
}

#[test]
fn the_module_graph_finds_a_circle_when_there_is_one() {
    // The checker itself, on a crate made for it: a → b through a root re-export, b → a.
    let dir = std::env::temp_dir().join(format!("wismo-codemap-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("b")).unwrap();
    std::fs::write(
        src.join("lib.rs"),
        "mod a;\nmod b;\npub use b::{Bee, other};\n",
    )
    .unwrap();
    std::fs::write(src.join("a.rs"), "//! a\nuse crate::Bee;\npub struct Ay;\n").unwrap();
    std::fs::write(src.join("b.rs"), "//! b\nmod inner;\npub struct Bee;\n").unwrap();
    std::fs::write(
        src.join("b/inner.rs"),
        "//! inner\nuse crate::{a::Ay, Bee};\n#[cfg(test)]\nmod tests {\n}\n",
    )
    .unwrap();
    let found = circles(&src);
    assert_eq!(
        found,
        vec![("a".into(), "b".into()), ("b".into(), "a".into())]
    );
    std::fs::write(src.join("b/inner.rs"), "//! inner\nuse crate::Bee;\n").unwrap();
    assert!(circles(&src).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn no_two_modules_of_a_crate_import_each_other() {
    let mut found = Vec::new();
    for (name, src) in crates() {
        for (a, b) in circles(&src) {
            found.push(format!("{name}: {a} -> {b}"));
        }
    }
    assert!(
        found.is_empty(),
        "modules on an import circle:\n{}",
        found.join("\n")
    );
}
