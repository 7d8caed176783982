//! The rules page's catalogue: every rule of the library with its file, line and source, its
//! firing counts, its provenance (the demonstrations that taught it, their logs and graphs) and
//! the hand-written rules it overrides; and a demonstration's substrategy graph, replayed from
//! its instruction log (cached per log length).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, PoisonError};

use wismo_knowledge::{Item, parse, parse_rules};
use wismo_planning::{Demonstration, RuleStats};

use crate::error::AppError;
use crate::library::{LEARNED, LibraryVersion};
use crate::state::AppState;
use crate::wire::{DemonstrationDto, GraphDto, ProvenanceDto, RuleDto, RuleFileDto, RulesDto};

/// Whether a line starts a new item of a rule file.
fn starts_item(line: &str) -> bool {
    matches!(
        line.split_whitespace().next(),
        Some("rule" | "template" | "function" | "facts" | "class" | "instance" | "operator")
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

fn log_url(recordings: &Path, demonstration: &str) -> Option<String> {
    let session = demonstration.split('/').next()?;
    crate::store::check_name(session).ok()?;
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

/// Every rule of the library: the hand-written files' and the learned folder's, each with its
/// file, line, source, counts, provenance and the hand-written rules it overrides.
pub fn catalogue(
    library: &LibraryVersion,
    counts: &BTreeMap<String, RuleStats>,
    recordings: &Path,
    world: &wismo_robot::World,
) -> RulesDto {
    let is_subclass = |c: &str, a: &str| world.ancestors(c).contains(&a);
    let mut diagnostics = Vec::new();
    let sources: Vec<(String, String, &'static str)> = library
        .handwritten
        .iter()
        .map(|(n, t)| (n.clone(), t.clone(), "hand-written"))
        .collect();
    let hand = parse_rules(
        library
            .handwritten
            .iter()
            .map(|(n, t)| (n.as_str(), t.as_str())),
    );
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
            let stats = counts.get(&name).copied().unwrap_or_default();
            rules.push(RuleDto {
                kind: decl.kind.keyword(),
                salience: decl.salience,
                origin,
                file: file.clone(),
                line: decl.name.span.line,
                source: source_at(&lines, decl.name.span.line),
                provenance: Vec::new(),
                fired: stats.fired,
                succeeded: stats.succeeded,
                enabled: !library.disabled.contains(&name),
                overrides: Vec::new(),
                name,
            });
        }
        files.push(RuleFileDto {
            file: file.clone(),
            origin,
            rules: n,
        });
    }
    // Learned rules come from the library itself: a disabled rule is commented out in its file
    // (no loader sees it) and still listed here.
    let learned_files = library.learned.files();
    let mut per_file: BTreeMap<String, usize> = BTreeMap::new();
    for r in library.learned.rules() {
        let name = r.name().to_owned();
        let file_name = format!("{}.rules", wismo_planning::substrategy_of(&name));
        let line = learned_files
            .get(&file_name)
            .and_then(|text| {
                text.lines().position(|l| {
                    let l = l.trim_start_matches("#|").trim();
                    l.strip_prefix("rule ")
                        .and_then(|rest| rest.split_whitespace().next())
                        == Some(name.as_str())
                })
            })
            .map_or(0, |i| i as u32 + 1);
        *per_file.entry(file_name.clone()).or_default() += 1;
        let provenance: Vec<ProvenanceDto> = r
            .provenance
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
            .collect();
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
            kind: r.decl.kind.keyword(),
            salience: r.decl.salience,
            origin: "learned",
            file: format!("{LEARNED}/{file_name}"),
            line,
            source: r.text().trim_end().to_owned(),
            provenance,
            fired: stats.fired,
            succeeded: stats.succeeded,
            enabled: r.enabled,
            overrides: wismo_planning::overridden_rules(r, &hand, &library.operators, &is_subclass),
            name,
        });
    }
    for (file, n) in per_file {
        files.push(RuleFileDto {
            file: format!("{LEARNED}/{file}"),
            origin: "learned",
            rules: n,
        });
    }
    RulesDto {
        rules,
        files,
        learned_folder: LEARNED.to_owned(),
        demonstrations,
        diagnostics,
    }
}

/// The graphs of the demonstrations of an instruction log, each with its demonstration.
type Graphs = Vec<(GraphDto, Arc<Demonstration>)>;

/// Every finished demonstration of the instruction log `log` with its graph.
fn graphs_of(state: &AppState, log: &Path) -> Result<Graphs, AppError> {
    let len = std::fs::metadata(log).map(|m| m.len()).unwrap_or(0);
    let key = (log.to_path_buf(), len);
    if let Some(g) = state
        .graphs()
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .get(&key)
    {
        return Ok(g.clone());
    }
    let world = state.world_arc();
    let demos = crate::replay::demonstrations(&world, log, &state.library().current())?;
    let graphs: Graphs = demos
        .into_iter()
        .map(|d| (GraphDto::from_demonstration(&d, &world), Arc::new(d)))
        .collect();
    state
        .graphs()
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .insert(key, graphs.clone());
    Ok(graphs)
}

/// A demonstration by its id (`<session>/op<N>`) and its graph, replayed from its log (once
/// per log length; blocking).
pub fn demonstration(
    state: &AppState,
    id: &str,
) -> Result<(GraphDto, Arc<Demonstration>), AppError> {
    let bad = || AppError::BadRequest(format!("bad demonstration {id:?}: `<session>/op<N>`"));
    let (session, op) = id.split_once('/').ok_or_else(bad)?;
    let n = op.strip_prefix("op").ok_or_else(bad)?;
    if n.is_empty() || !n.chars().all(|c| c.is_ascii_digit()) {
        return Err(bad());
    }
    crate::store::check_name(session)?;
    let log = state.store().log_path(session);
    if !log.is_file() {
        return Err(AppError::NotFound(format!(
            "no instruction log {session}.log for demonstration {id}"
        )));
    }
    graphs_of(state, &log)?
        .into_iter()
        .find(|g| g.0.demonstration == id)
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
