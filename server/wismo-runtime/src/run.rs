//! `wismo run`: execute an operation plan headless on the simulated cell and report, as text
//! or JSON; the exit code says whether every operation's goal was reached.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, bail};

use wismo_cell::{CellConfig, SimulatedCell};
use wismo_planning::{
    Caps, Event, InstructionSession, Library, RecorderKind, Status, TeachState, check_plan,
    parse_plan_text,
};
use wismo_robot::{Operation, World};

use crate::paths::Layout;
use crate::wire::{
    EventBody, PlanFileDto, RunActionDto, RunReportDto, StoppedAtDto, event_body, failure_of,
};

/// Exit code when an operation needs instruction (no rule knew the next action).
pub const EXIT_NEEDS_INSTRUCTION: u8 = 2;
/// Exit code when the plan failed or was rejected.
pub const EXIT_FAILED: u8 = 1;

/// Options of `wismo run`.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// The world: a folder name in `worlds/` or a path.
    #[arg(long, default_value = "space-lab")]
    pub world: String,
    /// The plan: a file in the text form (`put, probe_1, freezer` per line) or JSON
    /// (`{"operations": [{"operator": …, "gripped": …, "target": …}]}`), or the name of one of
    /// the world's plans.
    #[arg(long)]
    pub plan: String,
    /// Rule folders or files (default: the whole library, `rules/handling` and the learned
    /// folder). Name the learned folder among them to include it.
    #[arg(long = "rules")]
    pub rules: Vec<PathBuf>,
    /// The learned folder of the library (default `rules/learned/`).
    #[arg(long, value_name = "DIR")]
    pub learned: Option<PathBuf>,
    /// Print a JSON report instead of text.
    #[arg(long)]
    pub json: bool,
    /// Most elementary actions per operation before the run is declared a loop.
    #[arg(long, default_value_t = Caps::default().actions_per_operation)]
    pub max_actions: usize,
    /// Record the session into this `.rrd` file (a new file: an existing one is never
    /// overwritten), with its summary beside it (`<FILE stem>.summary.json`).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Batch the recording's file as the live stream does (a chunk every few milliseconds):
    /// how recordings were written before they were compact, kept to measure the difference.
    #[arg(long, hide = true, requires = "record")]
    pub record_low_latency: bool,
    /// Run motions at this ratio of simulated to wall-clock time (1 = real time, as the
    /// workbench shows them); 0 or absent: as fast as the CPU allows.
    #[arg(long, value_name = "FACTOR")]
    pub speed: Option<f64>,
    /// Run on this robot controller instead of the in-process simulator: a driver speaking
    /// the driver protocol (PROTOCOL.md) at `ws://HOST:PORT/…`.
    #[arg(long, value_name = "URL")]
    pub controller: Option<String>,
}

/// Reads a plan argument: a file (text or JSON) or a plan name of the world.
fn read_plan(world: &World, arg: &str) -> anyhow::Result<Vec<(usize, Operation)>> {
    let path = PathBuf::from(arg);
    if !path.is_file() {
        if let Some(p) = world.plans().iter().find(|p| p.name == arg) {
            return Ok(p
                .operations
                .iter()
                .cloned()
                .enumerate()
                .map(|(i, o)| (i + 1, o))
                .collect());
        }
        let names: Vec<&str> = world.plans().iter().map(|p| p.name.as_str()).collect();
        bail!(
            "no plan file `{arg}` and no plan of that name in `{}` (its plans: {})",
            world.name(),
            names.join(", ")
        );
    }
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if text.trim_start().starts_with('{') {
        let de = &mut serde_json::Deserializer::from_str(&text);
        let plan: PlanFileDto = serde_path_to_error::deserialize(de)
            .map_err(|e| anyhow::anyhow!("{}: at `{}`: {}", path.display(), e.path(), e.inner()))?;
        if let Some(w) = &plan.world
            && w != world.name()
        {
            bail!(
                "{}: the plan is for world `{w}`, not `{}`",
                path.display(),
                world.name()
            );
        }
        Ok(plan
            .operations
            .into_iter()
            .enumerate()
            .map(|(i, o)| {
                (
                    i + 1,
                    Operation {
                        operator: o.operator,
                        gripped: o.gripped,
                        target: o.target,
                    },
                )
            })
            .collect())
    } else {
        parse_plan_text(&text).map_err(|errors| {
            let lines: Vec<String> = errors
                .iter()
                .map(|e| format!("{}:{}: {}", path.display(), e.line, e.reason))
                .collect();
            anyhow::anyhow!("{}", lines.join("; "))
        })
    }
}

/// Runs `wismo run`.
pub fn run(args: RunArgs, layout: &Layout) -> anyhow::Result<ExitCode> {
    let root = layout.root.clone();
    let world_path = World::locate(&args.world, &root.join("worlds"))?;
    let world = Arc::new(layout.load_world(&world_path)?);
    let plan = read_plan(&world, &args.plan)?;
    let learned_dir = args
        .learned
        .clone()
        .unwrap_or_else(|| root.join("rules/learned"));
    // The shipped declarations and those declared over REST in the learned folder.
    let operators =
        crate::rulebase::load_operators(&root.join(crate::rulebase::OPERATORS), &learned_dir)
            .map_err(|d| anyhow::anyhow!("{}", d.join("\n")))?;
    if let Err(errors) = check_plan(&world, &operators, &plan) {
        let lines: Vec<String> = errors
            .iter()
            .map(|e| format!("plan line {}: {}", e.line, e.reason))
            .collect();
        bail!("{}", lines.join("; "));
    }
    let (base, learned) = rule_set(&root, &args.rules, &learned_dir)?;
    let rule_names: Vec<String> = base.iter().map(|(n, _)| n.clone()).collect();
    let cfg = CellConfig {
        pace: args.speed.filter(|f| *f > 0.0),
        ..CellConfig::default()
    };
    let cell = match &args.controller {
        Some(url) => {
            let scenes = wismo_cell::CellScenes::for_world(&world, &cfg.cspace)
                .context("building the c-space")?;
            crate::session::SessionCell::driven(url, &world, cfg, scenes)
                .context("connecting to the robot controller")?
        }
        None => SimulatedCell::new(&world, cfg)
            .context("setting up the simulated cell")?
            .into(),
    };
    let (viz, recording) = match &args.record {
        Some(path) => {
            // Reserved first: the file sink truncates, and a recording is never overwritten.
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
                .with_context(|| format!("cannot create the recording {}", path.display()))?;
            let viz = wismo_viz::Viz::spawn(wismo_viz::VizConfig {
                application_id: "wismo".to_owned(),
                recording_name: "cli-run".to_owned(),
                grpc: None,
                recording_path: None,
            })?;
            viz.send(wismo_viz::VizCommand::LogWorld(Arc::new(
                crate::convert::scene_from_world(&world),
            )));
            let name = path.file_stem().map_or_else(
                || "cli-run".to_owned(),
                |s| s.to_string_lossy().into_owned(),
            );
            let batching = if args.record_low_latency {
                wismo_viz::FileBatching::LowLatency
            } else {
                wismo_viz::FileBatching::Compact
            };
            let recording =
                crate::session::begin_recording_with(&viz, &name, Some(path.clone()), batching);
            (Some(viz), recording)
        }
        None => (None, wismo_viz::SessionViz::disabled()),
    };
    let cell = crate::session::RecordedCell::new(cell, &world, recording, None);
    let caps = Caps {
        actions_per_operation: args.max_actions,
        ..Caps::default()
    };
    let ops: Vec<Operation> = plan.into_iter().map(|(_, o)| o).collect();
    let learned_rules = learned.rules().iter().filter(|r| r.enabled).count();
    // The one session runtime, with nobody in control: it runs on its rules until it is done
    // or would have to ask.
    let mut session = InstructionSession::new(
        world.clone(),
        base,
        learned,
        &operators,
        cell,
        ops,
        caps,
        RecorderKind::Relevant,
        "cli-run",
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    session.run("cli").map_err(|e| anyhow::anyhow!("{e}"))?;
    let events = session.session().events();
    if let Some(viz) = &viz {
        let cell = session.session().cell();
        for e in events {
            crate::session::log_event(cell, e);
        }
        let state = match session.state() {
            TeachState::Cycle(Status::NeedsInstruction(_)) => "needs_instruction",
            s => s.name(),
        };
        crate::session::checkpoint(cell, state);
        viz.flush_blocking(std::time::Duration::from_secs(60))?;
    }

    let actions = events
        .iter()
        .filter(|e| matches!(e, Event::ActionExecuted { .. }))
        .count();
    let rule_firings = events
        .iter()
        .filter(|e| matches!(e, Event::RuleFired(_)))
        .count();
    let mut report_actions = Vec::new();
    let mut operation = 0;
    let mut selected = None;
    let mut last_failure = None;
    for e in events {
        match e {
            Event::OperationStarted { index, .. } => operation = *index,
            Event::ActionSelected { .. } => {
                if let EventBody::ActionSelected {
                    action, chosen_by, ..
                } = event_body(e, None)
                {
                    selected = Some((action, chosen_by));
                }
            }
            Event::ActionExecuted { batch } => {
                last_failure = failure_of(batch);
                if let Some((action, chosen_by)) = selected.take() {
                    report_actions.push(RunActionDto {
                        operation,
                        action,
                        chosen_by,
                        state: batch.state.name(),
                        failure: last_failure.clone(),
                        branches: batch
                            .planned
                            .as_ref()
                            .map(|p| p.branches.iter().map(|k| k.name()).collect())
                            .unwrap_or_default(),
                    });
                }
            }
            _ => {}
        }
    }
    let plan_of = session.session().plan();
    let stopped_at = match session.state() {
        TeachState::Cycle(Status::NeedsInstruction(q)) => Some(StoppedAtDto {
            operation: q.operation + 1,
            operator: q.op.operator.clone(),
            gripped: q.op.gripped.clone(),
            target: q.op.target.clone(),
            reason: match &last_failure {
                Some(f) => format!(
                    "the last action failed ({}: {}) and no rule knows what to do next: the \
                     operation needs instruction",
                    f.cause, f.reason
                ),
                None => "no action rule applies: the operation needs instruction".into(),
            },
            failure: last_failure.clone(),
            why: q.why.clone(),
        }),
        TeachState::Cycle(Status::Failed(wismo_planning::FailedAt {
            operation, reason, ..
        })) => {
            let op = &plan_of[*operation];
            Some(StoppedAtDto {
                operation: operation + 1,
                operator: op.operator.clone(),
                gripped: op.gripped.clone(),
                target: op.target.clone(),
                reason: reason.clone(),
                failure: last_failure.clone(),
                why: Vec::new(),
            })
        }
        _ => None,
    };
    let state = match session.state() {
        TeachState::Cycle(Status::NeedsInstruction(_)) => "needs_instruction",
        s => s.name(),
    };
    let operations = plan_of.len();
    let report = RunReportDto {
        world: world.name().to_owned(),
        operations,
        state,
        operations_completed: if state == "completed" {
            operations
        } else {
            session.session().operation_index().min(operations)
        },
        actions,
        rule_firings,
        simulated_s: wismo_cell::ActionLevel::time_s(session.session().cell()),
        stopped_at,
        final_state: session.session().state(),
        rules: rule_names,
        learned_rules,
        report: report_actions,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{}: {} of {} operations completed, {} actions, {} rule firings, {:.1} s simulated: {}",
            report.world,
            report.operations_completed,
            report.operations,
            report.actions,
            report.rule_firings,
            report.simulated_s,
            report.state
        );
        if let Some(line) = branch_summary(&report.report) {
            println!("{line}");
        }
        if let Some(s) = &report.stopped_at {
            println!(
                "stopped at operation {} ({}, {}, {}): {}",
                s.operation, s.operator, s.gripped, s.target, s.reason
            );
            for w in &s.why {
                println!("  {w}");
            }
        }
    }
    Ok(match session.state() {
        TeachState::Cycle(Status::Completed) => ExitCode::SUCCESS,
        TeachState::Cycle(Status::NeedsInstruction(_)) => ExitCode::from(EXIT_NEEDS_INSTRUCTION),
        _ => ExitCode::from(EXIT_FAILED),
    })
}

/// The kinematic branches the gross motions used, and how many changed branch on the way:
/// `gross motions by branch: front-up-noflip 11, back-up-noflip 1; 1 change of branch`.
fn branch_summary(actions: &[RunActionDto]) -> Option<String> {
    let mut counts: Vec<(&str, usize)> = Vec::new();
    let mut changes = 0;
    for a in actions.iter().filter(|a| !a.branches.is_empty()) {
        changes += a.branches.len() - 1;
        for b in &a.branches {
            match counts.iter_mut().find(|(n, _)| *n == b.as_str()) {
                Some((_, c)) => *c += 1,
                None => counts.push((b, 1)),
            }
        }
    }
    if counts.is_empty() {
        return None;
    }
    let by = counts
        .iter()
        .map(|(n, c)| format!("{n} {c}"))
        .collect::<Vec<_>>()
        .join(", ");
    let s = if changes == 1 { "" } else { "s" };
    Some(format!(
        "gross motions by branch: {by}; {changes} change{s} of branch"
    ))
}

/// The hand-written sources and the learned library a run uses: by default every file under
/// `rules/handling/` and the learned folder; with `--rules`, the files and folders named
/// (the learned folder among them, if named, as the learned library).
fn rule_set(
    root: &std::path::Path,
    given: &[PathBuf],
    learned_dir: &std::path::Path,
) -> anyhow::Result<(Vec<(String, String)>, Library)> {
    let canonical =
        |p: &std::path::Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let learned_canon = canonical(learned_dir);
    let (hand_paths, with_learned): (Vec<PathBuf>, bool) = if given.is_empty() {
        (vec![root.join("rules/handling")], true)
    } else {
        let mut hand = Vec::new();
        let mut learned = false;
        for p in given {
            if canonical(p) == learned_canon {
                learned = true;
            } else {
                hand.push(p.clone());
            }
        }
        (hand, learned)
    };
    let files = crate::rulebase::rule_files(&hand_paths)?;
    if files.is_empty() && !with_learned {
        bail!(
            "no *.rules files under {}",
            hand_paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let mut base = Vec::new();
    for f in files {
        let text =
            std::fs::read_to_string(&f).with_context(|| format!("{}: cannot read", f.display()))?;
        let name = f
            .strip_prefix(root)
            .map(|r| r.display().to_string())
            .unwrap_or_else(|_| f.display().to_string());
        base.push((name, text));
    }
    let sources: Vec<(&str, &str)> = base.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    let loaded = wismo_knowledge::load(&sources);
    if !loaded.diagnostics.is_empty() {
        bail!(
            "{}",
            loaded
                .diagnostics
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        );
    }
    let learned = if with_learned {
        crate::library::read_learned(learned_dir).map_err(|e| anyhow::anyhow!("{e}"))?
    } else {
        Library::new()
    };
    Ok((base, learned))
}
