//! `wismo rules …`: check rule files and explain why a rule did (not) fire.
//!
//! Wherever a command takes rule files it takes folders too, as `wismo run --rules` does: a
//! folder stands for every `*.rules` file under it ([`crate::rulebase::rule_files`]).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use wismo_knowledge::{Engine, Loaded, RunOptions, WhyNot, load, run as run_rules};

/// Subcommands of `wismo rules`.
#[derive(Debug, clap::Subcommand)]
pub enum RulesCommand {
    /// Parse and resolve rule files (operator declarations too); print every diagnostic as
    /// `file:line:col: error: …`.
    Check {
        /// Rule files, or folders of them (every `*.rules` file below): `wismo rules check
        /// rules/handling`.
        #[arg(required = true, value_name = "FILE|DIR")]
        files: Vec<PathBuf>,
    },
    /// Run rule files on a facts file to quiescence, print the firings, and explain why the
    /// named rule did not fire (or did).
    Why {
        /// The rule to explain.
        #[arg(long)]
        rule: String,
        /// A facts file in the rule language (`class`, `instance` and `facts` blocks).
        #[arg(long)]
        facts: PathBuf,
        /// The most rules that may fire before the run counts as a runaway cycle.
        #[arg(long, default_value_t = 10_000)]
        max_firings: usize,
        /// Rule files, or folders of them (every `*.rules` file below).
        #[arg(required = true, value_name = "FILE|DIR")]
        files: Vec<PathBuf>,
    },
}

/// Reads the named files and every `*.rules` file under the named folders: arguments in the
/// order given, a folder's files in sorted path order, each file once.
fn read_all(paths: &[PathBuf]) -> anyhow::Result<Vec<(String, String)>> {
    let mut files: Vec<PathBuf> = Vec::new();
    for path in paths {
        if !path.exists() {
            anyhow::bail!("reading {}: no such file or folder", path.display());
        }
        // Its errors name the file or folder.
        let found = crate::rulebase::rule_files(std::slice::from_ref(path))?;
        if found.is_empty() {
            anyhow::bail!("no *.rules files under {}", path.display());
        }
        for f in found {
            if !files.contains(&f) {
                files.push(f);
            }
        }
    }
    files
        .iter()
        .map(|f| {
            let text =
                std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
            Ok((f.display().to_string(), text))
        })
        .collect()
}

/// Loads `(file, text)` sources as one rule base, printing every diagnostic.
fn load_printing(sources: &[(String, String)]) -> Loaded {
    let refs: Vec<(&str, &str)> = sources
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();
    let loaded = load(&refs);
    for d in &loaded.diagnostics {
        println!("{d}");
    }
    loaded
}

/// Runs a `wismo rules` subcommand. Exit code 1 if any file has an error.
pub fn run_command(cmd: RulesCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        RulesCommand::Check { files } => {
            let sources = read_all(&files)?;
            let file_count = sources.len();
            let loaded = load_printing(&sources);
            if loaded.diagnostics.is_empty() {
                let operators = loaded.rules.operators();
                let declared = if operators.is_empty() {
                    String::new()
                } else {
                    let names: Vec<&str> = operators.iter().map(|o| o.name.as_str()).collect();
                    format!(
                        " and {} operator(s) ({})",
                        operators.len(),
                        names.join(", ")
                    )
                };
                println!(
                    "ok: {} rule(s){declared} in {} file(s)",
                    loaded.rules.len(),
                    file_count
                );
                Ok(ExitCode::SUCCESS)
            } else {
                println!("{} error(s)", loaded.diagnostics.len());
                Ok(ExitCode::from(1))
            }
        }
        RulesCommand::Why {
            rule,
            facts,
            max_firings,
            files,
        } => {
            let mut sources = read_all(&files)?;
            // The facts file is one file whatever its extension (`*.facts` by convention).
            let facts_text = std::fs::read_to_string(&facts)
                .with_context(|| format!("reading {}", facts.display()))?;
            sources.push((facts.display().to_string(), facts_text));
            let loaded = load_printing(&sources);
            if !loaded.diagnostics.is_empty() {
                return Ok(ExitCode::from(1));
            }
            let mut engine = Engine::from_rule_base(&loaded.rules);
            let report = run_rules(
                &mut engine,
                RunOptions {
                    max_firings,
                    record: true,
                },
            );
            let report = match report {
                Ok(r) => r,
                Err(e) => {
                    println!("error: {e}");
                    return Ok(ExitCode::from(1));
                }
            };
            for (i, f) in report.firings.iter().enumerate() {
                let e = engine.explain(f);
                println!("{:>4}. {} [{}]", i + 1, e.rule, e.kind.keyword());
                for (v, x) in &e.bindings {
                    println!("        {v} = {x}");
                }
                for (c, m) in &e.matched {
                    println!("        {c}  <=  {}", m.as_deref().unwrap_or("-"));
                }
                for x in &e.effects {
                    println!("        => {x}");
                }
            }
            println!(
                "{} rule(s) fired{}",
                report.fired,
                if report.halted { ", halted" } else { "" }
            );
            match engine.why_not(&rule)? {
                WhyNot::OnAgenda { activations } => {
                    println!("{rule}: on the agenda ({activations} activation(s)), not fired yet");
                }
                WhyNot::AlreadyFired { matches } => {
                    println!(
                        "{rule}: fired; refraction keeps its {matches} match(es) from firing again"
                    );
                }
                WhyNot::Failed {
                    condition,
                    condition_text,
                    candidates,
                    blocking,
                    closest,
                } => {
                    println!(
                        "{rule}: did not fire: condition #{condition} `{condition_text}` failed"
                    );
                    println!("  facts passing its constant tests: {candidates}");
                    if let Some(b) = blocking {
                        println!("  blocked by: {b}");
                    }
                    if closest.is_empty() {
                        println!("  no partial match");
                    } else {
                        println!("  closest partial match:");
                        for (k, v) in closest {
                            println!("    {k} = {v}");
                        }
                    }
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Entry point used by the binary's dispatch.
pub fn run(cmd: RulesCommand) -> anyhow::Result<ExitCode> {
    run_command(cmd)
}
