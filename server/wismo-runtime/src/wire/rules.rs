//! The rule library on the wire: rules with where they are written, their provenance and
//! counts; demonstrations and their substrategy graphs.

use serde::{Deserialize, Serialize};

/// Where a learned rule came from.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ProvenanceDto {
    /// The demonstration, `<session>/op<N>`.
    pub demonstration: String,
    /// The operation shown.
    pub operation: String,
    /// The step of the demonstration (1-based).
    pub step: usize,
    /// Who taught it.
    pub operator: String,
    /// When it was accepted.
    pub at: String,
    /// The instruction log, if it is in the recordings folder.
    pub log: Option<String>,
    /// The demonstration's substrategy graph.
    pub graph_url: String,
}

/// One rule.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RuleDto {
    /// Its name.
    pub name: String,
    /// `action`, `parameter`, `classify`, `update` or `general`.
    pub kind: &'static str,
    /// Salience.
    pub salience: i64,
    /// `hand-written` or `learned`.
    pub origin: &'static str,
    /// The file, relative to the project where it is inside it.
    pub file: String,
    /// The line of `rule NAME`.
    pub line: u32,
    /// The rule as written in the file.
    pub source: String,
    /// Learned rules: every demonstration that produced (or was merged into) it, oldest first.
    pub provenance: Vec<ProvenanceDto>,
    /// Firings in this server's sessions.
    pub fired: u64,
    /// Firings of an action rule after which the operation reached its goal with no question.
    pub succeeded: u64,
    /// Whether sessions use it (a disabled learned rule stays in its file, unused).
    pub enabled: bool,
    /// Learned rules: the hand-written rules it wins over where both apply.
    pub overrides: Vec<String>,
}

/// A rule file.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RuleFileDto {
    /// The file.
    pub file: String,
    /// `hand-written` or `learned`.
    pub origin: &'static str,
    /// Number of rules in it.
    pub rules: usize,
}

/// A demonstration that produced learned rules.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct DemonstrationDto {
    /// `<session>/op<N>`.
    pub id: String,
    /// The operation shown.
    pub operation: String,
    /// Who taught it.
    pub operator: String,
    /// When its rules were accepted.
    pub at: String,
    /// The rules it produced.
    pub rules: Vec<String>,
    /// The instruction log, if it is in the recordings folder.
    pub log: Option<String>,
    /// Its substrategy graph.
    pub graph_url: String,
}

/// `PUT /api/rules/{name}`: a learned rule's new text.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EditRuleDto {
    /// The rule as text: exactly one `rule` with the same name.
    pub text: String,
    /// Only check it (diagnostics, the review's findings); save nothing.
    #[serde(default)]
    pub check_only: bool,
}

/// The answer to `PUT /api/rules/{name}`.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RuleEditedDto {
    /// The rule.
    pub rule: String,
    /// Whether the text was saved (false for `check_only`).
    pub saved: bool,
    /// The library's version now.
    pub version: u64,
    /// The review's findings against the other rules (redundant, subsumed, …; a conflict is
    /// refused with 409 instead).
    pub findings: Vec<crate::wire::FindingDto>,
}

/// `POST /api/rules/reload`: the library after reading its files again.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ReloadDto {
    /// The library's version now (unchanged when no file changed).
    pub version: u64,
    /// What changed: hand-written files by wire name (`rules/handling/pick.rules`),
    /// `rules/learned`, `rules/operators`.
    pub changed: Vec<String>,
    /// The hand-written rule files read.
    pub files: usize,
}

/// `GET /api/rules`.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RulesDto {
    /// Every rule: hand-written files first (sorted by path), then the learned ones.
    pub rules: Vec<RuleDto>,
    /// The files read.
    pub files: Vec<RuleFileDto>,
    /// The learned folder.
    pub learned_folder: String,
    /// Demonstrations named in the learned rules' provenance, in order of first mention.
    pub demonstrations: Vec<DemonstrationDto>,
    /// Every problem reading the files, `file:line:col: error: …`.
    pub diagnostics: Vec<String>,
}

/// A node of a substrategy graph on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct NodeDto {
    /// `s0`, `s1`, … in order of first visit.
    pub id: String,
    /// The situation, one `subject.attribute = value` per line; `goal` first for the goal.
    pub label: String,
}

/// An edge on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct EdgeDto {
    /// From node.
    pub from: String,
    /// To node.
    pub to: String,
    /// The action with its parameters and who chose it (`[taught]` or the rule).
    pub label: String,
}

/// `GET /api/rules/graph`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct GraphDto {
    /// The demonstration.
    pub demonstration: String,
    /// Its operation, `put, probe_1, freezer`.
    pub operation: String,
    /// Who taught it.
    pub operator: String,
    /// Steps in all, and how many of them the operator taught.
    pub steps: usize,
    /// Taught steps.
    pub taught_steps: usize,
    /// Situations.
    pub nodes: Vec<NodeDto>,
    /// Actions between them.
    pub edges: Vec<EdgeDto>,
    /// The same graph as Graphviz DOT.
    pub dot: String,
}

/// What a change of the learned rules answers.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct LibraryChangeDto {
    /// What happened (`disabled`, `enabled`, `deleted`, `deleted_demonstration`, `undo_accept`;
    /// `disabled_handwritten`, `enabled_handwritten` for a hand-written rule).
    pub change: String,
    /// The rules it concerned.
    pub changed: Vec<String>,
    /// Learned rules now.
    pub learned: usize,
    /// The library's version now (every session uses it from its next action).
    pub version: u64,
}

/// Who changes the library: `?operator=` or the REST client.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ByQuery {
    /// Who makes the change, for the library's history (default `api`).
    pub operator: Option<String>,
}

impl ByQuery {
    /// Who makes the change: the operator named, else `api`.
    pub fn who(&self) -> String {
        self.operator.clone().unwrap_or_else(|| "api".to_owned())
    }
}

/// `?demonstration=` of `GET /api/rules/graph`.
#[derive(Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct GraphQuery {
    /// `<session>/op<N>`.
    pub demonstration: Option<String>,
}

impl GraphDto {
    /// A demonstration's substrategy graph.
    pub fn from_demonstration(
        demo: &wismo_planning::Demonstration,
        world: &wismo_robot::World,
    ) -> GraphDto {
        let g = demo.graph(world);
        GraphDto {
            demonstration: demo.id.clone(),
            operation: format!(
                "{}, {}, {}",
                demo.op.operator, demo.op.gripped, demo.op.target
            ),
            operator: demo.operator.clone(),
            steps: demo.steps.len(),
            taught_steps: demo.taught_steps(),
            nodes: g
                .nodes
                .iter()
                .map(|n| NodeDto {
                    id: n.id.clone(),
                    label: n.label.clone(),
                })
                .collect(),
            edges: g
                .edges
                .iter()
                .map(|e| EdgeDto {
                    from: e.from.clone(),
                    to: e.to.clone(),
                    label: e.label.clone(),
                })
                .collect(),
            dot: g.dot(&demo.id),
        }
    }
}
