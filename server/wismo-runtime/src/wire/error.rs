//! The body of a failed request on the wire.

use serde::Deserialize;

#[allow(unused_imports)] // Named by the schema attribute only.
use super::FindingDto;

/// The body of every failed `/api` request: `error` always, and what the failure names.
///
/// It describes the JSON an [`AppError`](crate::AppError) answers (and the framework's own
/// rejections, `{"error"}` only); a test reads every kind of error body back into it, unknown
/// keys refused, so that a new key cannot go undocumented.
#[derive(Clone, Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(as = Error)]
pub struct ErrorBodyDto {
    /// What went wrong, one line.
    pub error: String,
    /// 400, a wrong field: the field as a JSON path (`params[1].value.number`).
    #[serde(default)]
    pub field: Option<String>,
    /// 400, a wrong field: the refusal in plain words for the person at that field (the
    /// parameter named in words, the limit and the value with units, no JSON path).
    #[serde(default)]
    pub message: Option<String>,
    /// 409, not the controller: who controls the session (name them as `operator` or take
    /// `control`).
    #[serde(default)]
    pub controller: Option<String>,
    /// 409, `accept`: the learned rules the new ones conflict with (send `replace_learned`).
    #[serde(default)]
    #[schema(value_type = Option<Vec<FindingDto>>)]
    pub conflicts: Option<Vec<serde_json::Value>>,
    /// 400 from planning, no way between two free ends: what closes it, in words (objects,
    /// then the arm's own limits).
    #[serde(default)]
    pub closed_by: Option<Vec<String>>,
    /// 400 from planning: the forbidden c-space cells bordering the enclosed free region,
    /// `[r, phi, z]` each (of the branch's grid).
    #[serde(default)]
    pub cells: Option<Vec<[u16; 3]>>,
    /// 400 from `POST /api/rules/reload`: every problem of the rule files, `file:line:col: …`.
    #[serde(default)]
    pub diagnostics: Option<Vec<String>>,
    /// 422, a refused jog: what kind of refusal (`limits`, `ik`, `contact`, `other`); the
    /// field (`joint`, `step_deg`, `tool`, `frame`) is in `field`.
    #[serde(default)]
    pub cause: Option<String>,
}
