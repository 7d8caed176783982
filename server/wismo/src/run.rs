//! `wismo run`: execute an operation plan headless on the simulated cell and report, as text
//! or JSON; the exit code says whether every operation's goal was reached.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, bail};
use serde::Serialize;
use wismo_cell::{CellConfig, SimulatedCell};
use wismo_planning::{Caps, Event, Session, Status, check_plan, parse_plan_text};
use wismo_robot::{Operation, World};

use crate::project_root;
use crate::rulebase::{DEFAULT_RULE_DIRS, load_rule_dirs};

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
    /// Rule folders or files (default: rules/handling).
    #[arg(long = "rules")]
    pub rules: Vec<PathBuf>,
    /// Print a JSON report instead of text.
    #[arg(long)]
    pub json: bool,
    /// Most elementary actions per operation before the run is declared a loop.
    #[arg(long, default_value_t = Caps::default().actions_per_operation)]
    pub max_actions: usize,
}

/// The JSON report of `wismo run --json`.
#[derive(Serialize)]
struct Report {
    world: String,
    operations: usize,
    state: &'static str,
    operations_completed: usize,
    actions: usize,
    rule_firings: usize,
    simulated_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    stopped_at: Option<StoppedAt>,
    final_state: Vec<(String, String)>,
}

#[derive(Serialize)]
struct StoppedAt {
    operation: usize,
    operator: String,
    gripped: String,
    target: String,
    reason: String,
    why: Vec<String>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanJson {
    #[serde(default)]
    world: Option<String>,
    operations: Vec<OperationJson>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct OperationJson {
    operator: String,
    gripped: String,
    target: String,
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
        let plan: PlanJson = serde_path_to_error::deserialize(de)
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
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let root = project_root();
    let world_path = World::locate(&args.world, &root.join("worlds"))?;
    let world = Arc::new(World::load(&world_path)?);
    let plan = read_plan(&world, &args.plan)?;
    if let Err(errors) = check_plan(&world, &plan) {
        let lines: Vec<String> = errors
            .iter()
            .map(|e| format!("plan line {}: {}", e.line, e.reason))
            .collect();
        bail!("{}", lines.join("; "));
    }
    let dirs: Vec<PathBuf> = if args.rules.is_empty() {
        DEFAULT_RULE_DIRS.iter().map(|d| root.join(d)).collect()
    } else {
        args.rules.clone()
    };
    let rules = load_rule_dirs(&dirs).map_err(|d| anyhow::anyhow!("{}", d.join("; ")))?;
    let cell = SimulatedCell::new(&world, CellConfig::default())
        .context("setting up the simulated cell")?;
    let caps = Caps {
        actions_per_operation: args.max_actions,
        ..Caps::default()
    };
    let ops: Vec<Operation> = plan.into_iter().map(|(_, o)| o).collect();
    let mut session = Session::new(world.clone(), &rules, cell, ops, caps)?;
    session.run();

    let actions = session
        .events()
        .iter()
        .filter(|e| matches!(e, Event::ActionExecuted { .. }))
        .count();
    let rule_firings = session
        .events()
        .iter()
        .filter(|e| matches!(e, Event::RuleFired(_)))
        .count();
    let stopped_at = match session.status() {
        Status::NeedsInstruction(q) => Some(StoppedAt {
            operation: q.operation + 1,
            operator: q.op.operator.clone(),
            gripped: q.op.gripped.clone(),
            target: q.op.target.clone(),
            reason: "no action rule applies: the operation needs instruction".into(),
            why: q.why.clone(),
        }),
        Status::Failed { operation, reason } => {
            let op = &session.plan()[*operation];
            Some(StoppedAt {
                operation: operation + 1,
                operator: op.operator.clone(),
                gripped: op.gripped.clone(),
                target: op.target.clone(),
                reason: reason.clone(),
                why: Vec::new(),
            })
        }
        _ => None,
    };
    let report = Report {
        world: world.name().to_owned(),
        operations: session.plan().len(),
        state: session.status().name(),
        operations_completed: session.operation_index().min(session.plan().len()),
        actions,
        rule_firings,
        simulated_s: wismo_cell::ActionLevel::time_s(session.cell()),
        stopped_at,
        final_state: session.state(),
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
    Ok(match session.status() {
        Status::Completed => ExitCode::SUCCESS,
        Status::NeedsInstruction(_) => ExitCode::from(EXIT_NEEDS_INSTRUCTION),
        _ => ExitCode::from(EXIT_FAILED),
    })
}
