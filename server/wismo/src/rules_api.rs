//! The rule base over REST: `GET /api/rules` lists every rule with where it is written, its
//! provenance and how often it fired; `GET /api/rules/graph?demonstration=<session>/op<N>` draws
//! the substrategy a demonstration showed as a graph of situations and actions.
//!
//! The rules are read from the files when asked: the hand-written ones under `rules/handling/`
//! (what plan sessions execute with; the teaching base is part of it) and the learned ones in the
//! learned folder (`rules/learned/` or `wismo serve --learned DIR`), whose provenance comments
//! say which demonstration produced each rule, who taught it and when it was accepted. Firing
//! and success counts are those of the sessions this server ran ([`crate::activity`]).
//!
//! A graph comes from replaying the demonstration's instruction log ([`crate::replay`]), so it
//! shows what was done, step by step, generalised to `?g` and `?t` as the recorder saw it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, LazyLock, Mutex, PoisonError};

use axum::Json;
use axum::extract::{Query, State};
use serde::{Deserialize, Serialize};
use wismo_knowledge::{Item, parse};
use wismo_planning::{Demonstration, Library};

use crate::error::AppError;
use crate::state::AppState;

/// Where a learned rule came from.
#[derive(Clone, Serialize)]
pub struct ProvenanceDto {
    /// The demonstration, `<session>/op<N>`.
    pub demonstration: String,
    /// The operation shown.
    pub operation: String,
    /// The step of the demonstration (1-based).
    pub step: usize,
    /// Who taught it.
    pub operator: String,
    /// When it was accepted.
    pub at: String,
    /// The instruction log, if it is in the recordings folder.
    pub log: Option<String>,
    /// The demonstration's substrategy graph.
    pub graph_url: String,
}

/// One rule.
#[derive(Serialize)]
pub struct RuleDto {
    /// Its name.
    pub name: String,
    /// `action`, `parameter`, `classify`, `update` or `general`.
    pub kind: &'static str,
    /// Salience.
    pub salience: i64,
    /// `hand-written` or `learned`.
    pub origin: &'static str,
    /// The file, relative to the project where it is inside it.
    pub file: String,
    /// The line of `rule NAME`.
    pub line: u32,
    /// The rule as written in the file.
    pub source: String,
    /// Learned rules: every demonstration that produced (or was merged into) it, oldest first.
    pub provenance: Vec<ProvenanceDto>,
    /// Firings in this server's sessions.
    pub fired: u64,
    /// Firings of an action rule after which the operation reached its goal with no question.
    pub succeeded: u64,
}

/// A rule file.
#[derive(Serialize)]
pub struct RuleFileDto {
    /// The file.
    pub file: String,
    /// `hand-written` or `learned`.
    pub origin: &'static str,
    /// Number of rules in it.
    pub rules: usize,
}

/// A demonstration that produced learned rules.
#[derive(Clone, Serialize)]
pub struct DemonstrationDto {
    /// `<session>/op<N>`.
    pub id: String,
    /// The operation shown.
    pub operation: String,
    /// Who taught it.
    pub operator: String,
    /// When its rules were accepted.
    pub at: String,
    /// The rules it produced.
    pub rules: Vec<String>,
    /// The instruction log, if it is in the recordings folder.
    pub log: Option<String>,
    /// Its substrategy graph.
    pub graph_url: String,
}

/// `GET /api/rules`.
#[derive(Serialize)]
pub struct RulesDto {
    /// Every rule: hand-written files first (sorted by path), then the learned ones.
    pub rules: Vec<RuleDto>,
    /// The files read.
    pub files: Vec<RuleFileDto>,
    /// The learned folder.
    pub learned_folder: String,
    /// Demonstrations named in the learned rules' provenance, in order of first mention.
    pub demonstrations: Vec<DemonstrationDto>,
    /// Every problem reading the files, `file:line:col: error: …`.
    pub diagnostics: Vec<String>,
}

/// The learned rule files in `dir`: `(file name, text)`, sorted (a missing folder has none).
fn learned_sources(dir: &Path) -> Vec<(String, String)> {
    let mut files: Vec<(String, String)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
        .filter_map(|p| {
            let name = p.file_name()?.to_string_lossy().into_owned();
            Some((name, std::fs::read_to_string(&p).ok()?))
        })
        .collect();
    files.sort();
    files
}

fn parse_library(sources: &[(String, String)]) -> Result<Library, String> {
    let refs: Vec<(&str, &str)> = sources
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    Library::parse(&refs).map_err(|e| e.to_string())
}

/// The learned library in `dir` (empty if it cannot be read: `GET /api/rules` reports why).
pub(crate) fn learned_library(dir: &Path) -> Library {
    parse_library(&learned_sources(dir)).unwrap_or_default()
}

/// Whether a line starts a new item of a rule file.
fn starts_item(line: &str) -> bool {
    matches!(
        line.split_whitespace().next(),
        Some("rule" | "template" | "function" | "facts" | "class" | "instance")
    )
}

/// The text of the rule starting at 1-based `line`: up to the next item, without the blank and
/// comment lines before it (they belong to the next item, like provenance comments).
fn source_at(lines: &[&str], line: u32) -> String {
    let start = (line as usize).saturating_sub(1).min(lines.len());
    let mut end = lines[start..]
        .iter()
        .skip(1)
        .position(|l| starts_item(l))
        .map_or(lines.len(), |i| start + 1 + i);
    while end > start + 1 {
        let l = lines[end - 1].trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with(';') {
            end -= 1;
        } else {
            break;
        }
    }
    lines[start..end].join("\n")
}

/// A path as shown: relative to the project where it is inside it.
fn shown(path: &Path, root: &Path) -> String {
    path.strip_prefix(root)
        .unwrap_or(path)
        .display()
        .to_string()
}

fn log_url(recordings: &Path, demonstration: &str) -> Option<String> {
    let session = demonstration.split('/').next()?;
    crate::recordings::check_name(session).ok()?;
    recordings
        .join(format!("{session}.log"))
        .is_file()
        .then(|| format!("/api/recordings/{session}.log"))
}

fn graph_url(demonstration: &str) -> String {
    format!(
        "/api/rules/graph?demonstration={}",
        demonstration.replace('/', "%2F")
    )
}

/// Reads every rule file; see the module docs.
pub fn rules(root: &Path, learned: &Path, recordings: &Path) -> RulesDto {
    let mut diagnostics = Vec::new();
    let dirs: Vec<PathBuf> = crate::rulebase::DEFAULT_RULE_DIRS
        .iter()
        .map(|d| root.join(d))
        .collect();
    let mut sources: Vec<(String, String, &'static str)> = Vec::new();
    match crate::rulebase::rule_files(&dirs) {
        Ok(files) => {
            for f in files {
                match std::fs::read_to_string(&f) {
                    Ok(text) => sources.push((shown(&f, root), text, "hand-written")),
                    Err(e) => diagnostics.push(format!("{}: cannot read: {e}", shown(&f, root))),
                }
            }
        }
        Err(e) => diagnostics.push(e.to_string()),
    }
    let learned_files = learned_sources(learned);
    let library = match parse_library(&learned_files) {
        Ok(l) => l,
        Err(e) => {
            diagnostics.push(format!("learned rules: {e}"));
            Library::new()
        }
    };
    for (name, text) in learned_files {
        sources.push((shown(&learned.join(name), root), text, "learned"));
    }

    let counts = crate::activity::rule_totals();
    let mut rules = Vec::new();
    let mut files = Vec::new();
    let mut demonstrations: Vec<DemonstrationDto> = Vec::new();
    for (file, text, origin) in &sources {
        let (ast, diags) = parse(file, text);
        diagnostics.extend(diags.iter().map(ToString::to_string));
        let lines: Vec<&str> = text.lines().collect();
        let mut n = 0;
        for item in ast.items {
            let Item::Rule(decl) = item else { continue };
            n += 1;
            let name = decl.name.text.clone();
            let provenance: Vec<ProvenanceDto> = if *origin == "learned" {
                library
                    .get(&name)
                    .map(|r| {
                        r.provenance
                            .iter()
                            .map(|p| ProvenanceDto {
                                demonstration: p.demonstration.clone(),
                                operation: p.operation.clone(),
                                step: p.step,
                                operator: p.operator.clone(),
                                at: p.at.clone(),
                                log: log_url(recordings, &p.demonstration),
                                graph_url: graph_url(&p.demonstration),
                            })
                            .collect()
                    })
                    .unwrap_or_default()
            } else {
                Vec::new()
            };
            for p in &provenance {
                match demonstrations.iter_mut().find(|d| d.id == p.demonstration) {
                    Some(d) => {
                        if !d.rules.contains(&name) {
                            d.rules.push(name.clone());
                        }
                    }
                    None => demonstrations.push(DemonstrationDto {
                        id: p.demonstration.clone(),
                        operation: p.operation.clone(),
                        operator: p.operator.clone(),
                        at: p.at.clone(),
                        rules: vec![name.clone()],
                        log: p.log.clone(),
                        graph_url: p.graph_url.clone(),
                    }),
                }
            }
            let stats = counts.get(&name).copied().unwrap_or_default();
            rules.push(RuleDto {
                kind: decl.kind.keyword(),
                salience: decl.salience,
                origin,
                file: file.clone(),
                line: decl.name.span.line,
                source: source_at(&lines, decl.name.span.line),
                provenance,
                fired: stats.fired,
                succeeded: stats.succeeded,
                name,
            });
        }
        files.push(RuleFileDto {
            file: file.clone(),
            origin,
            rules: n,
        });
    }
    RulesDto {
        rules,
        files,
        learned_folder: learned.display().to_string(),
        demonstrations,
        diagnostics,
    }
}

/// `GET /api/rules`.
pub async fn index(State(state): State<AppState>) -> Result<Json<RulesDto>, AppError> {
    let root = crate::paths::project_root();
    let learned = state.teach().learned_dir();
    let recordings = crate::recordings::folder(&state);
    let dto = tokio::task::spawn_blocking(move || rules(&root, &learned, &recordings))
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("reading the rules: {e}")))?;
    Ok(Json(dto))
}

/// A node of a substrategy graph on the wire.
#[derive(Clone, Serialize)]
pub struct NodeDto {
    /// `s0`, `s1`, … in order of first visit.
    pub id: String,
    /// The situation, one `subject.attribute = value` per line; `goal` first for the goal.
    pub label: String,
}

/// An edge on the wire.
#[derive(Clone, Serialize)]
pub struct EdgeDto {
    /// From node.
    pub from: String,
    /// To node.
    pub to: String,
    /// The action with its parameters and who chose it (`[taught]` or the rule).
    pub label: String,
}

/// `GET /api/rules/graph`.
#[derive(Clone, Serialize)]
pub struct GraphDto {
    /// The demonstration.
    pub demonstration: String,
    /// Its operation, `put, probe_1, freezer`.
    pub operation: String,
    /// Who taught it.
    pub operator: String,
    /// Steps in all, and how many of them the operator taught.
    pub steps: usize,
    /// Taught steps.
    pub taught_steps: usize,
    /// Situations.
    pub nodes: Vec<NodeDto>,
    /// Actions between them.
    pub edges: Vec<EdgeDto>,
    /// The same graph as Graphviz DOT.
    pub dot: String,
}

fn graph_dto(demo: &Demonstration, world: &wismo_robot::World) -> GraphDto {
    let g = demo.graph(world);
    GraphDto {
        demonstration: demo.id.clone(),
        operation: format!(
            "{}, {}, {}",
            demo.op.operator, demo.op.gripped, demo.op.target
        ),
        operator: demo.operator.clone(),
        steps: demo.steps.len(),
        taught_steps: demo.taught_steps(),
        nodes: g
            .nodes
            .iter()
            .map(|n| NodeDto {
                id: n.id.clone(),
                label: n.label.clone(),
            })
            .collect(),
        edges: g
            .edges
            .iter()
            .map(|e| EdgeDto {
                from: e.from.clone(),
                to: e.to.clone(),
                label: e.label.clone(),
            })
            .collect(),
        dot: g.dot(&demo.id),
    }
}

/// `?demonstration=` of `GET /api/rules/graph`.
#[derive(Deserialize)]
pub struct GraphQuery {
    /// `<session>/op<N>`.
    pub demonstration: Option<String>,
}

/// Graphs of the logs replayed so far, by log file and its length (logs only grow).
type GraphCache = BTreeMap<(PathBuf, u64), Vec<GraphDto>>;

fn graphs_of(
    world: &Arc<wismo_robot::World>,
    log: &Path,
    learned: &Path,
) -> Result<Vec<GraphDto>, AppError> {
    static CACHE: LazyLock<Mutex<GraphCache>> = LazyLock::new(Mutex::default);
    let len = std::fs::metadata(log).map(|m| m.len()).unwrap_or(0);
    let key = (log.to_path_buf(), len);
    if let Some(g) = CACHE
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .get(&key)
    {
        return Ok(g.clone());
    }
    let demos = crate::replay::demonstrations(world, log, &learned_library(learned))?;
    let graphs: Vec<GraphDto> = demos.iter().map(|d| graph_dto(d, world)).collect();
    CACHE
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .insert(key, graphs.clone());
    Ok(graphs)
}

/// `GET /api/rules/graph?demonstration=<session>/op<N>`.
pub async fn graph(
    State(state): State<AppState>,
    Query(q): Query<GraphQuery>,
) -> Result<Json<GraphDto>, AppError> {
    let Some(id) = q.demonstration else {
        return Err(AppError::BadRequest(
            "give `?demonstration=<session>/op<N>` (GET /api/rules lists them)".into(),
        ));
    };
    let bad = || AppError::BadRequest(format!("bad demonstration {id:?}: `<session>/op<N>`"));
    let (session, op) = id.split_once('/').ok_or_else(bad)?;
    let n = op.strip_prefix("op").ok_or_else(bad)?;
    if n.is_empty() || !n.chars().all(|c| c.is_ascii_digit()) {
        return Err(bad());
    }
    crate::recordings::check_name(session)?;
    let log = crate::recordings::folder(&state).join(format!("{session}.log"));
    if !log.is_file() {
        return Err(AppError::NotFound(format!(
            "no instruction log {session}.log for demonstration {id}"
        )));
    }
    let world = Arc::new(state.world().clone());
    let learned = state.teach().learned_dir();
    let graphs = tokio::task::spawn_blocking(move || graphs_of(&world, &log, &learned))
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("replay: {e}")))??;
    graphs
        .into_iter()
        .find(|g| g.demonstration == id)
        .map(Json)
        .ok_or_else(|| {
            AppError::NotFound(format!(
                "{session}.log has no finished demonstration {op} (its rules were neither \
                 accepted nor rejected)"
            ))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rules_source_ends_before_the_next_items_comments() {
        let text = "# header\nrule a kind action\n  when state x.y == z\n  then action open_gripper\n\n# provenance: …\nrule b\n  when state x.y == w then halt\n";
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            source_at(&lines, 2),
            "rule a kind action\n  when state x.y == z\n  then action open_gripper"
        );
        assert_eq!(
            source_at(&lines, 7),
            "rule b\n  when state x.y == w then halt"
        );
    }
}
