//! `wismo run`'s JSON: the report it prints with `--json`, and the JSON plan file it reads.

use serde::{Deserialize, Serialize};

use super::{ActionDto, ChosenByDto, FailureDto};

/// The JSON report of `wismo run --json`.
#[derive(Serialize)]
pub struct RunReportDto {
    pub world: String,
    pub operations: usize,
    pub state: &'static str,
    pub operations_completed: usize,
    pub actions: usize,
    pub rule_firings: usize,
    pub simulated_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_at: Option<StoppedAtDto>,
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
    pub operation: usize,
    pub action: ActionDto,
    pub chosen_by: ChosenByDto,
    pub state: &'static str,
    pub failure: Option<FailureDto>,
    /// For a gross motion, the kinematic branches it used in order (several: it changed
    /// branch on the way).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub branches: Vec<String>,
}

/// Where a run stopped for instruction or failed.
#[derive(Serialize)]
pub struct StoppedAtDto {
    pub operation: usize,
    pub operator: String,
    pub gripped: String,
    pub target: String,
    pub reason: String,
    /// The last action's failure, if it failed.
    pub failure: Option<FailureDto>,
    pub why: Vec<String>,
}

/// A plan file in JSON (`wismo run --plan FILE.json`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFileDto {
    #[serde(default)]
    pub world: Option<String>,
    pub operations: Vec<PlanFileOperationDto>,
}

/// One operation of a [`PlanFileDto`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFileOperationDto {
    pub operator: String,
    pub gripped: String,
    pub target: String,
}
