//! Debugging a session on the wire: its agenda as the cycle will fire it, its breakpoints and
//! the one it is paused at, and the filtered firing log ("watch").

use serde::{Deserialize, Serialize};
use wismo_knowledge::Explanation;
use wismo_planning::{AgendaView, BreakHit, Breakpoint};

/// A breakpoint: where a session stops.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BreakpointDto {
    /// `rule` (before the rule fires), `action` (before an action of that type is executed)
    /// or `deviation` (before the next action once the classification found a new deviation
    /// of that kind).
    pub kind: String,
    /// The rule's name, the action type (`gross_motion`, `grip`, …) or the deviation kind
    /// (`missing`, `contact`, `slip`).
    pub name: String,
}

impl BreakpointDto {
    /// The wire form of a breakpoint.
    pub fn from_breakpoint(b: &Breakpoint) -> BreakpointDto {
        BreakpointDto {
            kind: b.kind().to_owned(),
            name: b.name().to_owned(),
        }
    }
}

/// `PUT /api/sessions/{id}/breakpoints`: the session's breakpoints, replaced whole.
#[derive(Clone, Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BreakpointsBody {
    /// Who sets them (required while someone controls the session).
    #[serde(default)]
    pub operator: Option<String>,
    /// The breakpoints (an empty list clears them).
    pub breakpoints: Vec<BreakpointDto>,
}

/// The breakpoints of a session, and the one it is paused at.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct BreakpointsDto {
    /// The breakpoints set, sorted.
    pub breakpoints: Vec<BreakpointDto>,
    /// The breakpoint the session is paused at, if one paused it.
    pub hit: Option<BreakHitDto>,
}

/// The breakpoint a session is paused at.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct BreakHitDto {
    /// The breakpoint.
    pub breakpoint: BreakpointDto,
    /// Index of the operation it stopped in.
    pub operation: usize,
    /// The phase of the cycle's step: `select`, `parameters`, `act` or `classify`.
    pub phase: &'static str,
    /// What is about to happen, in words.
    pub text: String,
}

impl BreakHitDto {
    /// The wire form of a hit.
    pub fn from_hit(h: &BreakHit) -> BreakHitDto {
        BreakHitDto {
            breakpoint: BreakpointDto::from_breakpoint(&h.breakpoint),
            operation: h.operation,
            phase: h.phase.name(),
            text: h.text.clone(),
        }
    }
}

/// One waiting activation.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ActivationDto {
    /// Position in the expected firing order, from 0.
    pub position: usize,
    /// The rule.
    pub rule: String,
    /// Its kind (`action`, `parameter`, `classify`, `update`).
    pub rule_kind: String,
    /// The phase it is expected to fire in: `select`, `parameters`, `classify` (this step)
    /// or `later`.
    pub phase: &'static str,
    /// `learned` or `written`: learned rules fire before hand-written ones.
    pub tier: &'static str,
    /// The rule's salience (higher first, within a tier).
    pub salience: i64,
    /// Specificity, first key: the summed depth in the class hierarchy of the rule's class
    /// tests (higher first, within a salience).
    pub class_depth: u32,
    /// Specificity, second key: the rule's number of conditions.
    pub conditions: u32,
    /// Among equally ranked activations, the rank by age: 0 is the newest, which fires first.
    pub recency: usize,
    /// Held back in this operation (a substrategy rule that does not serve its remaining
    /// goal): it does not fire in this operation.
    pub held_back: bool,
    /// The facts it matched.
    pub facts: Vec<String>,
}

/// `GET /api/sessions/{id}/agenda`: the session's agenda in the order its cycle will fire it
/// from where it stands, if nothing changes meanwhile.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct AgendaDto {
    /// The session.
    pub session: u64,
    /// The operation it stands in.
    pub operation: usize,
    /// The phase it stands in (`select` between actions).
    pub phase: &'static str,
    /// How the order is made, in words.
    pub strategy: &'static str,
    /// The activations, in expected firing order.
    pub activations: Vec<ActivationDto>,
}

/// The conflict strategy as the agenda states it.
pub const STRATEGY: &str = "phase of the cycle (select: the first fires; parameters; classify), \
    then tier (learned before written), salience (higher first), specificity (deeper class \
    tests, then more conditions), recency (newest first)";

impl AgendaDto {
    /// The wire form of a session's agenda view.
    pub fn from_view(session: u64, v: &AgendaView) -> AgendaDto {
        AgendaDto {
            session,
            operation: v.operation,
            phase: v.phase.name(),
            strategy: STRATEGY,
            activations: v
                .entries
                .iter()
                .enumerate()
                .map(|(position, e)| ActivationDto {
                    position,
                    rule: e.activation.name.clone(),
                    rule_kind: e.activation.kind.keyword().to_owned(),
                    phase: e.phase.name(),
                    tier: if e.activation.tier == wismo_knowledge::Tier::LEARNED {
                        "learned"
                    } else {
                        "written"
                    },
                    salience: e.activation.salience,
                    class_depth: e.activation.specificity.class_depth,
                    conditions: e.activation.specificity.conditions,
                    recency: e.activation.recency,
                    held_back: e.held_back,
                    facts: e.facts.clone(),
                })
                .collect(),
        }
    }
}

/// One rule firing of the watch log.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FiringDto {
    /// Its position among the session's firings, from 0.
    pub index: usize,
    /// The operation it fired in.
    pub operation: usize,
    /// The rule.
    pub rule: String,
    /// Its kind.
    pub rule_kind: String,
    /// Variable bindings.
    pub bindings: Vec<(String, String)>,
    /// What it did.
    pub effects: Vec<String>,
}

impl FiringDto {
    /// The wire form of one firing.
    pub fn from_explanation(index: usize, operation: usize, x: &Explanation) -> FiringDto {
        FiringDto {
            index,
            operation,
            rule: x.rule.clone(),
            rule_kind: x.kind.keyword().to_owned(),
            bindings: x.bindings.clone(),
            effects: x.effects.clone(),
        }
    }
}

/// `GET /api/sessions/{id}/firings`: the firings that pass the filter, oldest first.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FiringsDto {
    /// How many firings the session has made in all.
    pub total: usize,
    /// Those that pass the filter (the newest `limit`).
    pub firings: Vec<FiringDto>,
}

/// `GET /api/sessions/{id}/situation`: where a session stands in a substrategy graph.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SituationDto {
    /// The session.
    pub session: u64,
    /// The demonstration whose graph it is (`GET /api/rules/graph`).
    pub demonstration: String,
    /// The operation the session stands in.
    pub operation: usize,
    /// The node (situation) its symbolic state is in, if any.
    pub node: Option<String>,
    /// The actions the substrategy takes from there: the graph's edges out of the node.
    pub next: Vec<crate::wire::EdgeDto>,
}

/// `?rule=&kind=&object=&operation=&limit=` of `GET /api/sessions/{id}/firings`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct FiringsQuery {
    /// Only these rules, comma-separated.
    pub rule: Option<String>,
    /// Only these kinds, comma-separated (`action`, `parameter`, `classify`, `update`).
    pub kind: Option<String>,
    /// Only firings with a variable bound to this object.
    pub object: Option<String>,
    /// Only firings in this operation (its index, from 0).
    pub operation: Option<usize>,
    /// At most this many, the newest (default 200, at most 10 000).
    pub limit: Option<usize>,
}

/// `?demonstration=` of `GET /api/sessions/{id}/situation`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct SituationQuery {
    /// The demonstration whose graph to place the session in (`<session>/op<N>`).
    pub demonstration: String,
}
