//! `POST /api/plans/check` on the wire: a plan's text in, every line's verdict out.

use serde::{Deserialize, Serialize};

/// `POST /api/plans/check`: the plan as text (one `operator, gripped, target` per line) and
/// the world to check it against.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanCheckRequestDto {
    /// A world of `GET /api/worlds` (default the server's).
    #[serde(default)]
    pub world: Option<String>,
    /// The plan's text: one `operator, gripped, target` per line; blank lines and lines
    /// starting with `#` are skipped.
    pub text: String,
}

/// The verdict on a plan, line by line.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PlanCheckDto {
    /// The world it was checked against.
    pub world: String,
    /// Whether a session would accept the plan as it is.
    pub ok: bool,
    /// How many operations the plan has (lines that are neither blank nor comments).
    pub operations: usize,
    /// Every line of the text, in order (blank and comment lines too, without problems).
    pub lines: Vec<PlanCheckLineDto>,
    /// Problems of the plan as a whole (it has no operations).
    pub problems: Vec<String>,
}

/// One line of a checked plan.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PlanCheckLineDto {
    /// Its number, from 1.
    pub line: usize,
    /// Its text, as given.
    pub text: String,
    /// `operation`, `blank` (or a comment) or `error`.
    pub kind: String,
    /// What is wrong with it, in words (empty when it is fine).
    pub problems: Vec<String>,
}
