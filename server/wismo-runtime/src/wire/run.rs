//! `wismo run`'s JSON: the report it prints with `--json`, and the JSON plan file it reads.

use serde::{Deserialize, Serialize};

use super::{ActionDto, ChosenByDto, FailureDto};

/// The JSON report of `wismo run --json`.
#[derive(Serialize)]
pub struct RunReportDto {
    /// The world it ran in.
    pub world: String,
    /// Operations in the plan.
    pub operations: usize,
    /// `completed`, `needs_instruction` or `failed`.
    pub state: &'static str,
    /// Operations whose goal was reached.
    pub operations_completed: usize,
    /// Elementary actions executed.
    pub actions: usize,
    /// Rules fired.
    pub rule_firings: usize,
    /// Simulated time, seconds.
    pub simulated_s: f64,
    /// Where it stopped, if it did not complete.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_at: Option<StoppedAtDto>,
    /// The symbolic state at the end, `(object.attribute, value)` pairs.
    pub final_state: Vec<(String, String)>,
    /// The rule files it ran on.
    pub rules: Vec<String>,
    /// Learned rules loaded.
    pub learned_rules: usize,
    /// Every executed action in order, with the rule that chose it.
    pub report: Vec<RunActionDto>,
}

/// One executed action of a run.
#[derive(Serialize)]
pub struct RunActionDto {
    /// The operation it belongs to (its index, from 0).
    pub operation: usize,
    /// The action.
    pub action: ActionDto,
    /// The rule (or operator) that chose it.
    pub chosen_by: ChosenByDto,
    /// How it ended.
    pub state: &'static str,
    /// Why it failed, if it did.
    pub failure: Option<FailureDto>,
    /// For a gross motion, the kinematic branches it used in order (several: it changed
    /// branch on the way).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub branches: Vec<String>,
}

/// Where a run stopped for instruction or failed.
#[derive(Serialize)]
pub struct StoppedAtDto {
    /// The operation (its index, from 0).
    pub operation: usize,
    /// Its operator.
    pub operator: String,
    /// Its gripped object.
    pub gripped: String,
    /// Its target.
    pub target: String,
    /// Why it stopped, in words.
    pub reason: String,
    /// The last action's failure, if it failed.
    pub failure: Option<FailureDto>,
    /// Why no action rule applied: the rules that got furthest, with the condition that failed.
    pub why: Vec<String>,
}

/// A plan file in JSON (`wismo run --plan FILE.json`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFileDto {
    /// The world it is for (checked against the run's).
    #[serde(default)]
    pub world: Option<String>,
    /// The operations, in order.
    pub operations: Vec<PlanFileOperationDto>,
}

/// One operation of a [`PlanFileDto`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFileOperationDto {
    /// The operator (task verb).
    pub operator: String,
    /// The gripped object.
    pub gripped: String,
    /// The target.
    pub target: String,
}
