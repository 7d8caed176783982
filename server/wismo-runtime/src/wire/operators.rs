//! Operators on the wire: what the plan editor lists (`GET /api/operators`) and what a
//! declaration over REST answers.

use serde::{Deserialize, Serialize};
use wismo_planning::Operator;

/// One role of an operator: which object of the operation, its variable and its class.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct OperatorRoleDto {
    /// `gripped` or `target`: the second or third word of an operation.
    pub role: &'static str,
    /// The variable the goal and the checks name it by (`?g`).
    pub variable: String,
    /// The class the object must belong to (inheritance honoured).
    pub class: String,
}

/// A declared operator.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct OperatorDto {
    /// The operator word, the first of an operation (`put`).
    pub name: String,
    /// What it does.
    pub summary: String,
    /// The gripped and the target object, in that order.
    pub roles: Vec<OperatorRoleDto>,
    /// The goal's conditions, all of which hold when the operation is done
    /// (`?g.location == ?t`).
    pub goal: Vec<String>,
    /// The checks before the operation starts (`room(?t, ?g)`: the container has a free place).
    pub checks: Vec<String>,
    /// `shipped` (`rules/operators/`) or `declared` (over REST, kept in the learned folder).
    pub source: &'static str,
    /// Where it is declared, `file:line` (`rules/operators/handling.rules:13`).
    pub origin: String,
    /// The declaration in canonical rule text.
    pub text: String,
}

/// `POST /api/operators`: one `operator` declaration in rule text.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DeclareOperatorRequest {
    /// The declaration (`operator NAME summary "…" roles gripped ?g isa CLASS, target ?t isa
    /// CLASS goal state … [check room(?t, ?g)]`), nothing else.
    pub text: String,
}

/// An operator for the wire.
pub fn operator_dto(o: &Operator) -> OperatorDto {
    let role = |role, (var, class): &(String, String)| OperatorRoleDto {
        role,
        variable: format!("?{var}"),
        class: class.clone(),
    };
    OperatorDto {
        name: o.name.clone(),
        summary: o.summary.clone(),
        roles: vec![role("gripped", &o.gripped), role("target", &o.target)],
        goal: o.goal.iter().map(|g| o.goal_text(g)).collect(),
        checks: o.checks.iter().map(|c| o.check_text(c)).collect(),
        source: if o.origin.starts_with("rules/learned/") {
            "declared"
        } else {
            "shipped"
        },
        origin: o.origin.clone(),
        text: o.text.clone(),
    }
}
