//! Shared setup of the tests that run plans with the hand-written rules on the simulated cell:
//! the repository's folders, the shipped worlds and the rule files of `rules/handling/`, and
//! the instruction sessions the teach-in tests open, answer and resume.
#![allow(clippy::expect_used, clippy::unwrap_used, dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wismo_cell::{CellConfig, SimulatedCell};
use wismo_knowledge::{RuleBase, load};
use wismo_planning::{
    Acceptance, Caps, Chosen, InstructionSession, Involved, Library, Operators, ParamValue, Record,
    RecorderKind, Session, SessionError,
};
use wismo_robot::{Operation, World};

/// The operator who takes control of the tests' instruction sessions.
pub const ADA: &str = "ada";
/// The time the tests' acceptances are stamped with.
pub const AT: &str = "2026-01-01T00:00:00Z";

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
    let loaded = load(&sources(texts.iter().map(|(a, b)| (a, b))));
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
    Operators::load(&sources(texts.iter().map(|(a, b)| (a, b)))).unwrap()
}

/// Names and texts borrowed as the loaders take them.
pub fn sources<'a>(
    texts: impl IntoIterator<Item = (&'a String, &'a String)>,
) -> Vec<(&'a str, &'a str)> {
    texts
        .into_iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect()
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
    try_session_on(world, &rules(), plan, Caps::default()).unwrap()
}

/// A session running `plan` in `world` on a simulated cell with the default configuration,
/// with `rules`, the shipped operators and `caps`; or why the session refuses the plan.
pub fn try_session_on(
    world: &Arc<World>,
    rules: &RuleBase,
    plan: Vec<Operation>,
    caps: Caps,
) -> Result<Session<SimulatedCell>, SessionError> {
    let cell = SimulatedCell::new(world, CellConfig::default()).unwrap();
    Session::new(world.clone(), rules, &operators(), cell, plan, caps)
}

/// The named files of `rules/handling/`, each with its path in the repository and its text.
pub fn handling(files: &[&str]) -> Vec<(String, String)> {
    files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(root().join("rules/handling").join(f)).unwrap();
            (format!("rules/handling/{f}"), text)
        })
        .collect()
}

/// The hand-written rule base teaching replaces, as the oracle answers from it: the
/// classification, pick, place and tool rules of `rules/handling/`.
pub fn hand_written() -> Vec<(String, String)> {
    handling(&["classify.rules", "pick.rules", "place.rules", "tools.rules"])
}

/// The teaching rule base: the classification rules of `rules/handling/` alone.
pub fn teaching_base() -> Vec<(String, String)> {
    handling(&["classify.rules"])
}

/// The operation `operator, gripped, target`.
pub fn op(operator: &str, gripped: &str, target: &str) -> Operation {
    Operation {
        operator: operator.into(),
        gripped: gripped.into(),
        target: target.into(),
    }
}

/// A choice of `action` with the named parameter values.
pub fn chosen(action: &str, params: Vec<(&str, ParamValue)>) -> Chosen {
    Chosen {
        action: action.into(),
        params: params.into_iter().map(|(n, v)| (n.to_owned(), v)).collect(),
    }
}

/// The position `kind` (`pre`, `grip`) of the gripped object.
pub fn of_gripped(kind: &str) -> ParamValue {
    of_gripped_by(kind, [0.0; 3])
}

/// The position `kind` (`pre`, `grip`) of the gripped object, moved by `offset_m`.
pub fn of_gripped_by(kind: &str, offset_m: [f64; 3]) -> ParamValue {
    ParamValue::Position {
        kind: kind.into(),
        of: Involved::Gripped,
        offset_m,
    }
}

/// The acceptance the tests give a review: merged, stamped at [`AT`].
pub fn acceptance() -> Acceptance {
    Acceptance {
        merge: true,
        at: AT.into(),
        ..Acceptance::default()
    }
}

/// An instruction session running `plan` in `w` on `cell`, on the rule base `base` and the
/// learned `library`, with the shipped operators and the default caps; nobody controls it.
pub fn instruction_session(
    w: &Arc<World>,
    base: Vec<(String, String)>,
    library: Library,
    cell: SimulatedCell,
    plan: Vec<Operation>,
    recorder: RecorderKind,
    id: &str,
) -> InstructionSession<SimulatedCell> {
    InstructionSession::new(
        w.clone(),
        base,
        library,
        &operators(),
        cell,
        plan,
        Caps::default(),
        recorder,
        id,
    )
    .unwrap()
}

/// A session `id` teaching `plan` in `w` on the teaching rule base and `library`, on a
/// simulated cell with the default configuration, controlled by [`ADA`].
pub fn teaching_session(
    w: &Arc<World>,
    library: Library,
    plan: Vec<Operation>,
    recorder: RecorderKind,
    id: &str,
) -> InstructionSession<SimulatedCell> {
    let cell = SimulatedCell::new(w, CellConfig::default()).unwrap();
    let mut s = instruction_session(w, teaching_base(), library, cell, plan, recorder, id);
    s.take_control(ADA).unwrap();
    s
}

/// The instruction session `records` log, resumed in `w` on `cell`, on the rule base `base` and
/// the learned `library`, with the shipped operators and the default caps.
pub fn resumed(
    w: &Arc<World>,
    base: Vec<(String, String)>,
    library: Library,
    cell: SimulatedCell,
    records: &[Record],
) -> InstructionSession<SimulatedCell> {
    InstructionSession::resume(
        w.clone(),
        base,
        library,
        &operators(),
        cell,
        Caps::default(),
        records,
    )
    .unwrap()
}

/// [`ADA`] chooses `c` in `s` and confirms its outcome with no correction.
pub fn choose_and_confirm(s: &mut InstructionSession<SimulatedCell>, c: Chosen) {
    s.choose(ADA, c).unwrap();
    s.confirm(ADA, vec![]).unwrap();
}
