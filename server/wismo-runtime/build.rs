//! Embeds the workbench's read-only files in the binary: `web/`, `worlds/` (the shipped worlds
//! and robots) and `rules/` (the hand-written rules) of the checkout this crate is built in.
//!
//! It writes `$OUT_DIR/assets.rs`: a sorted table of `(path, include_bytes!(file))` and an id
//! (a stable hash of every path and byte), which `src/assets.rs` includes. Derived and
//! per-user files are left out: the OCMEM caches (`worlds/*/cache/`), learned rules
//! (`rules/learned/`) and hidden files.
//!
//! A hand-written walk rather than `include_dir`/`rust-embed`: those embed whatever lies in a
//! folder (a cache of tens of megabytes included) and do not notice new files, while cargo
//! re-runs this script when anything under the three folders changes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The embedded folders, relative to the workspace root.
const ROOTS: &[&str] = &["web", "worlds", "rules"];

fn main() {
    if let Err(e) = run() {
        // A build script reports through a failing exit; this is the message cargo shows.
        eprintln!("error: embedding the workbench's files: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let manifest = std::env::var_os("CARGO_MANIFEST_DIR").ok_or("CARGO_MANIFEST_DIR is not set")?;
    let workspace = Path::new(&manifest).join("../..");
    let workspace = workspace
        .canonicalize()
        .map_err(|e| format!("{}: {e}", workspace.display()))?;
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for root in ROOTS {
        let dir = workspace.join(root);
        if !dir.is_dir() {
            return Err(format!(
                "{} is missing: the binary embeds it",
                dir.display()
            ));
        }
        // A folder: cargo re-runs the script when any file under it changes or appears.
        println!("cargo::rerun-if-changed={}", dir.display());
        walk(&dir, root, &mut files)?;
    }
    files.sort();

    let mut hash = Fnv::new();
    let mut out = String::from(
        "/// Every embedded file: its path under the checkout (`/`-separated) and its bytes, sorted by path.\n\
         pub static FILES: &[(&str, &[u8])] = &[\n",
    );
    for (rel, path) in &files {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        hash.write(&(rel.len() as u64).to_le_bytes());
        hash.write(rel.as_bytes());
        hash.write(&(bytes.len() as u64).to_le_bytes());
        hash.write(&bytes);
        let _ = writeln!(
            out,
            "    ({rel:?}, include_bytes!({:?})),",
            path.display().to_string()
        );
    }
    out.push_str("];\n");
    let _ = writeln!(
        out,
        "/// A stable hash of every embedded path and byte, in hex.\npub const ID: &str = \"{:016x}\";",
        hash.0
    );
    let out_dir = std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?;
    let target = Path::new(&out_dir).join("assets.rs");
    std::fs::write(&target, out).map_err(|e| format!("{}: {e}", target.display()))
}

/// Collects the files under `dir` (shown as `rel`), leaving out hidden files, OCMEM caches and
/// learned rules.
fn walk(dir: &Path, rel: &str, out: &mut Vec<(String, PathBuf)>) -> Result<(), String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for entry in entries {
        let entry = entry.map_err(|e| format!("{}: {e}", dir.display()))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else {
            return Err(format!(
                "{}: a file name that is not UTF-8",
                entry.path().display()
            ));
        };
        let child = format!("{rel}/{name}");
        if name.starts_with('.') || is_excluded(&child) {
            continue;
        }
        let path = entry.path();
        let kind = entry
            .file_type()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if kind.is_dir() {
            walk(&path, &child, out)?;
        } else if kind.is_file() {
            out.push((child, path));
        }
        // Symbolic links and other special files are not embedded.
    }
    Ok(())
}

/// Derived or per-user folders: `worlds/<world>/cache` and `rules/learned`.
fn is_excluded(rel: &str) -> bool {
    let parts: Vec<&str> = rel.split('/').collect();
    matches!(
        parts.as_slice(),
        ["worlds", _, "cache"] | ["rules", "learned"]
    )
}

/// 64-bit FNV-1a: stable across Rust releases, unlike std's hasher.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}
