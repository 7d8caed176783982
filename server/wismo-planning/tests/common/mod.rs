//! Shared setup of the tests that run plans with the hand-written rules on the simulated cell:
//! the repository's folders, the shipped worlds and the rule files of `rules/handling/`.
#![allow(clippy::expect_used, clippy::unwrap_used, dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wismo_cell::{CellConfig, SimulatedCell};
use wismo_knowledge::{RuleBase, load};
use wismo_planning::{Caps, Operators, Session};
use wismo_robot::{Operation, World};

/// The repository's root (worlds, rules).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A shipped world of `worlds/`.
pub fn world(name: &str) -> Arc<World> {
    Arc::new(World::load(&root().join("worlds").join(name)).unwrap())
}

/// Every rule file of `rules/handling/`, sorted by path.
pub fn rule_files() -> Vec<PathBuf> {
    rule_files_in("rules/handling")
}

/// Every rule file of a folder of the repository, sorted by path.
fn rule_files_in(dir: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rules"))
        .collect();
    files.sort();
    files
}

/// The rule files loaded together, as the server loads them; they must load without
/// diagnostics.
pub fn load_rules(files: &[PathBuf]) -> RuleBase {
    let texts = read_all(files);
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let loaded = load(&sources);
    for d in &loaded.diagnostics {
        eprintln!("{d}");
    }
    assert!(
        loaded.diagnostics.is_empty(),
        "the shipped rules load without diagnostics: {:?}",
        loaded.diagnostics
    );
    loaded.rules
}

/// The shipped operator declarations (`rules/operators/*.rules`), as the server loads them;
/// they must load without diagnostics.
pub fn operators() -> Operators {
    let texts = read_all(&rule_files_in("rules/operators"));
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    Operators::load(&sources).unwrap()
}

/// Each file's name and text.
fn read_all(files: &[PathBuf]) -> Vec<(String, String)> {
    files
        .iter()
        .map(|p| (p.display().to_string(), std::fs::read_to_string(p).unwrap()))
        .collect()
}

/// Every rule file of `rules/handling/`, loaded.
pub fn rules() -> RuleBase {
    load_rules(&rule_files())
}

/// A session running `plan` in `world` on a simulated cell with the shipped rules.
pub fn session(world: &Arc<World>, plan: Vec<Operation>) -> Session<SimulatedCell> {
    let cell = SimulatedCell::new(world, CellConfig::default()).unwrap();
    Session::new(
        world.clone(),
        &rules(),
        &operators(),
        cell,
        plan,
        Caps::default(),
    )
    .unwrap()
}
