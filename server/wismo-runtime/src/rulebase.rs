//! Loading rule bases from `rules/`: every `*.rules` file under the given folders, in sorted
//! path order so the same files always give the same rule base.

use std::path::{Path, PathBuf};

use wismo_knowledge::{RuleBase, load};
use wismo_planning::Operators;

/// The wire name of the learned folder.
pub const LEARNED: &str = "rules/learned";

/// The wire name of the shipped operator declarations' folder.
pub const OPERATORS: &str = "rules/operators";
/// The subfolder of the learned folder that holds the operators declared over REST, one
/// `<name>.rules` file each.
pub const DECLARED_OPERATORS: &str = "operators";

/// The shipped operator declarations (every `*.rules` file under `shipped_dir`, named
/// `rules/operators/<file>`) and then those declared over REST (`learned_dir/operators/*.rules`,
/// named `rules/learned/operators/<file>`), each group in sorted path order. Any diagnostic
/// (`file:line:col: error: …`, a name declared twice among them) fails the load.
pub fn load_operators(shipped_dir: &Path, learned_dir: &Path) -> Result<Operators, Vec<String>> {
    let mut texts: Vec<(String, String)> = Vec::new();
    let named = |dir: &Path,
                 wire: &str,
                 files: Vec<PathBuf>|
     -> Result<Vec<(String, String)>, Vec<String>> {
        files
            .into_iter()
            .map(|f| {
                let text = std::fs::read_to_string(&f)
                    .map_err(|e| vec![format!("{}: cannot read: {e}", f.display())])?;
                let rel = f
                    .strip_prefix(dir)
                    .map(|r| r.to_string_lossy().replace('\\', "/"))
                    .unwrap_or_else(|_| f.display().to_string());
                Ok((format!("{wire}/{rel}"), text))
            })
            .collect()
    };
    let shipped = rule_files(&[shipped_dir.to_path_buf()]).map_err(|e| vec![e.to_string()])?;
    texts.extend(named(shipped_dir, OPERATORS, shipped)?);
    let declared_dir = learned_dir.join(DECLARED_OPERATORS);
    if declared_dir.is_dir() {
        let declared =
            rule_files(std::slice::from_ref(&declared_dir)).map_err(|e| vec![e.to_string()])?;
        let wire = format!("{}/{DECLARED_OPERATORS}", LEARNED);
        texts.extend(named(&declared_dir, &wire, declared)?);
    }
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    Operators::load(&sources).map_err(|d| d.iter().map(ToString::to_string).collect())
}

/// The rule folders the workbench executes plans with by default.
pub const DEFAULT_RULE_DIRS: &[&str] = &["rules/handling"];

/// Every `*.rules` file under `dirs` (recursively), sorted.
pub fn rule_files(dirs: &[PathBuf]) -> std::io::Result<Vec<PathBuf>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
        for entry in std::fs::read_dir(dir)? {
            let path = entry?.path();
            if path.is_dir() {
                walk(&path, out)?;
            } else if path.extension().is_some_and(|e| e == "rules") {
                out.push(path);
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    for d in dirs {
        if d.is_file() {
            out.push(d.clone());
        } else {
            walk(d, &mut out)
                .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", d.display())))?;
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// Loads the rule files under `dirs`. Every diagnostic is returned as a
/// `file:line:col: error: …` line; any diagnostic makes the load fail, so a plan never runs on
/// a half-loaded rule base.
pub fn load_rule_dirs(dirs: &[PathBuf]) -> Result<RuleBase, Vec<String>> {
    let files = rule_files(dirs).map_err(|e| vec![e.to_string()])?;
    if files.is_empty() {
        return Err(vec![format!(
            "no *.rules files under {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )]);
    }
    let mut texts = Vec::with_capacity(files.len());
    for f in &files {
        let text = std::fs::read_to_string(f)
            .map_err(|e| vec![format!("{}: cannot read: {e}", f.display())])?;
        texts.push((f.display().to_string(), text));
    }
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let loaded = load(&sources);
    if loaded.diagnostics.is_empty() {
        Ok(loaded.rules)
    } else {
        Err(loaded.diagnostics.iter().map(ToString::to_string).collect())
    }
}
