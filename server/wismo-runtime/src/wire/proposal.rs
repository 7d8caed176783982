//! A proposal on the wire: the learned rules, their findings against the rule base, the
//! substrategy's graph and the class levels it can be accepted at.

use serde::Serialize;
use wismo_planning::{Finding, Proposal};
use wismo_robot::World;

use super::*;

/// A finding of the checks against the rule base.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FindingDto {
    /// `conflict`, `redundant`, `subsumes`, `subsumed`, `mergeable`, …
    pub kind: &'static str,
    /// The new rule.
    pub new_rule: String,
    /// The other rule.
    pub existing_rule: String,
    /// The new rule's text.
    pub new_text: String,
    /// The other rule's text.
    pub existing_text: String,
    /// Whether the other rule is learned.
    pub existing_learned: bool,
    /// For a merge: the classes both become.
    pub merged_class: Option<(String, String)>,
}

impl FindingDto {
    /// The wire form of a finding.
    pub fn from_finding(f: &Finding) -> FindingDto {
        FindingDto {
            kind: f.kind.name(),
            new_rule: f.new_rule.clone(),
            existing_rule: f.existing_rule.clone(),
            new_text: f.new_text.clone(),
            existing_text: f.existing_text.clone(),
            existing_learned: f.existing_learned,
            merged_class: f.merged_class.clone(),
        }
    }
}

/// A rule on the wire: its name and text.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RuleTextDto {
    /// Name.
    pub name: String,
    /// Text.
    pub text: String,
}

/// A node of a substrategy graph.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct GraphNodeDto {
    /// Id.
    pub id: String,
    /// Label.
    pub label: String,
}

/// An edge of a substrategy graph.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct GraphEdgeDto {
    /// From node.
    pub from: String,
    /// To node.
    pub to: String,
    /// Label.
    pub label: String,
}

/// A substrategy graph with its DOT text.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ProposalGraphDto {
    /// Nodes.
    pub nodes: Vec<GraphNodeDto>,
    /// Edges.
    pub edges: Vec<GraphEdgeDto>,
    /// DOT.
    pub dot: String,
}

/// The class level rules are generalised to.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct LevelDto {
    /// The gripped object's class.
    pub gripped: String,
    /// The target object's class.
    pub target: String,
}

/// The classes each object could be generalised to.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ClassOptionsDto {
    /// The gripped object's classes, most specific first.
    pub gripped: Vec<String>,
    /// The target object's classes.
    pub target: Vec<String>,
}

/// The rules proposed from a demonstration.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ProposalDto {
    /// The demonstration.
    pub demonstration: String,
    /// Its operation.
    pub operation: OperationDto,
    /// The class level.
    pub level: LevelDto,
    /// The classes it could be generalised to instead.
    pub class_options: ClassOptionsDto,
    /// All rules as one text.
    pub text: String,
    /// The rules.
    pub rules: Vec<RuleTextDto>,
    /// What the checks found.
    pub findings: Vec<FindingDto>,
    /// Number of conflicts.
    pub conflicts: usize,
    /// The substrategy.
    pub graph: ProposalGraphDto,
    /// Situations the demonstration never showed in which a new rule would fire.
    pub unseen: Vec<UnseenDto>,
    /// Learned rules followed in the operation (they replace their originals on acceptance).
    pub followed: Vec<String>,
    /// Per new rule, the hand-written rules it overrides where both apply.
    pub overrides: Vec<(String, Vec<String>)>,
}

/// A situation the demonstration never showed in which a rule would fire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct UnseenDto {
    /// The rule.
    pub rule: String,
    /// The situation.
    pub situation: String,
}

impl ProposalDto {
    /// The wire form of a proposal.
    pub fn from_proposal(p: &Proposal, world: &World) -> ProposalDto {
        let classes = |object: &str| -> Vec<String> {
            world
                .object(object)
                .map(|o| {
                    world
                        .ancestors(&o.class)
                        .into_iter()
                        .map(str::to_owned)
                        .collect()
                })
                .unwrap_or_default()
        };
        let op = &p.demonstration.op;
        ProposalDto {
            demonstration: p.demonstration.id.clone(),
            operation: OperationDto::from_op(op),
            level: LevelDto {
                gripped: p.level.gripped.clone(),
                target: p.level.target.clone(),
            },
            class_options: ClassOptionsDto {
                gripped: classes(&op.gripped),
                target: classes(&op.target),
            },
            text: p.text(),
            rules: p
                .rules
                .iter()
                .map(|r| RuleTextDto {
                    name: r.name().to_owned(),
                    text: r.text(),
                })
                .collect(),
            findings: p.findings.iter().map(FindingDto::from_finding).collect(),
            conflicts: p.conflicts().len(),
            graph: ProposalGraphDto {
                nodes: p
                    .graph
                    .nodes
                    .iter()
                    .map(|n| GraphNodeDto {
                        id: n.id.clone(),
                        label: n.label.clone(),
                    })
                    .collect(),
                edges: p
                    .graph
                    .edges
                    .iter()
                    .map(|e| GraphEdgeDto {
                        from: e.from.clone(),
                        to: e.to.clone(),
                        label: e.label.clone(),
                    })
                    .collect(),
                dot: p.graph.dot(&p.demonstration.id),
            },
            unseen: p
                .unseen
                .iter()
                .map(|u| UnseenDto {
                    rule: u.rule.clone(),
                    situation: u.situation.clone(),
                })
                .collect(),
            followed: p.followed.clone(),
            overrides: p.overrides.clone(),
        }
    }
}
