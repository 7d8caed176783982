//! Instruction on the wire: the question (offers, suggestion, prediction, deviations,
//! warnings), a choice with its parameters relative to the operation's objects, and its
//! outcome.

use serde::{Deserialize, Serialize};
use wismo_planning::{Chosen, Deviation, Involved, Offer, Outcome, ParamValue};

use super::*;

/// A parameter value relative to the operation's objects.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ParamValueDto {
    /// A typed position of one of the operation's objects, with an offset in its frame.
    Position {
        /// Position kind (`pre`, `grip`, `place`, …).
        kind: String,
        /// `gripped` or `target`.
        of: RoleDto,
        /// Offset in the object's frame, metres.
        #[serde(default)]
        offset_m: [f64; 3],
    },
    /// A plain number.
    Number(f64),
    /// An attribute of one of the operation's objects, times a factor.
    Attribute {
        /// `gripped` or `target`.
        of: RoleDto,
        /// The attribute.
        attribute: String,
        /// The factor.
        #[serde(default = "one")]
        factor: f64,
    },
}

pub(super) fn one() -> f64 {
    1.0
}

/// Which object of the operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RoleDto {
    /// The gripped object (`?g`).
    Gripped,
    /// The target object (`?t`).
    Target,
}

impl From<Involved> for RoleDto {
    fn from(i: Involved) -> RoleDto {
        match i {
            Involved::Gripped => RoleDto::Gripped,
            Involved::Target => RoleDto::Target,
        }
    }
}

impl ParamValueDto {
    /// The wire form of a parameter value.
    pub fn from_value(p: &ParamValue) -> ParamValueDto {
        match p {
            ParamValue::Position { kind, of, offset_m } => ParamValueDto::Position {
                kind: kind.clone(),
                of: (*of).into(),
                offset_m: *offset_m,
            },
            ParamValue::Number(x) => ParamValueDto::Number(*x),
            ParamValue::Attribute {
                of,
                attribute,
                factor,
            } => ParamValueDto::Attribute {
                of: (*of).into(),
                attribute: attribute.clone(),
                factor: *factor,
            },
        }
    }
}

/// One choice of a parameter.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ParamOptionDto {
    /// The value to send back with `choose`.
    pub value: ParamValueDto,
    /// As rules write it (`pre(?g)`).
    pub text: String,
    /// What it is in this operation (`pre(probe_1)`).
    pub resolved: String,
}

/// A parameter of an offered action.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ParamOfferDto {
    /// Name.
    pub name: String,
    /// Whether the action needs it.
    pub required: bool,
    /// Whether a position may be offset.
    pub offset_allowed: bool,
    /// Whether a plain number may be given.
    pub number_allowed: bool,
    /// The unit of a number (`N`, `N·m`, `turns`), if the parameter is one.
    pub unit: Option<&'static str>,
    /// The choices, the usual one first.
    pub options: Vec<ParamOptionDto>,
}

/// The unit of a parameter, from its name's suffix.
pub(super) fn unit_of(name: &str) -> Option<&'static str> {
    if name.ends_with("_nm") {
        Some("N·m")
    } else if name.ends_with("_n") {
        Some("N")
    } else if name.ends_with("_m") {
        Some("m")
    } else if name == "turns" {
        Some("turns")
    } else {
        None
    }
}

/// An action the operator may choose.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct OfferDto {
    /// Action type.
    pub action: String,
    /// What it does.
    pub summary: String,
    /// Its parameters.
    pub params: Vec<ParamOfferDto>,
    /// Not what the operation's goal and objects call for: offered under "more".
    pub more: bool,
}

impl OfferDto {
    /// The wire form of an offer.
    pub fn from_offer(o: &Offer) -> OfferDto {
        OfferDto {
            action: o.action.clone(),
            summary: o.summary.clone(),
            more: o.more,
            params: o
                .params
                .iter()
                .map(|p| ParamOfferDto {
                    name: p.name.clone(),
                    required: p.required,
                    offset_allowed: p.offset_allowed,
                    number_allowed: p.number_allowed,
                    unit: unit_of(&p.name),
                    options: p
                        .options
                        .iter()
                        .map(|x| ParamOptionDto {
                            value: ParamValueDto::from_value(&x.value),
                            text: x.text.clone(),
                            resolved: x.resolved.clone(),
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}

/// The question of a session that needs instruction.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct QuestionDto {
    /// Operation index.
    pub operation: usize,
    /// The operation.
    pub op: OperationDto,
    /// The symbolic state, `[key, value]`.
    pub state: Vec<(String, String)>,
    /// Why no action rule applied.
    pub why: Vec<String>,
    /// The failure of the last action, if it failed: what the operator must recover from.
    pub failure: Option<FailureDto>,
    /// What the classification found deviating from the intended course.
    pub deviations: Vec<DeviationDto>,
    /// The action the most similar learned substrategy would take, parameters filled in: the
    /// dialog leads with it, and `follow` takes it.
    pub prediction: Option<PredictionDto>,
    /// The plausible next step of a delivery (approach, open, descend, grip, lift, carry, set
    /// down, release, retreat), read off the symbolic state: the dialog's default when there
    /// is no `prediction`. Absent for other goals or when the state fits no step.
    pub suggestion: Option<SuggestionDto>,
    /// The actions the operator may choose (those that fit the operation first; `more` marks
    /// the rest).
    pub offers: Vec<OfferDto>,
}

/// The plausible next step: an offered action with its parameters, and why.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SuggestionDto {
    /// The action with its parameters relative to the operation's objects.
    pub chosen: ChosenDto,
    /// Why it is the next step, in words.
    pub reason: String,
}

/// What speaks against a choice before it runs (`POST /api/sessions/{id}/check`).
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct WarningDto {
    /// `nothing_to_grip`, `already_holding`, `already_open`, `already_there` or `collision`.
    pub kind: &'static str,
    /// In words, naming the objects, distances in mm.
    pub message: String,
}

impl WarningDto {
    /// The wire form of a warning.
    pub fn from_warning(w: &wismo_planning::Warning) -> WarningDto {
        WarningDto {
            kind: w.kind.name(),
            message: w.message.clone(),
        }
    }
}

/// The answer of `POST /api/sessions/{id}/check`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct WarningsDto {
    /// Empty: nothing speaks against the choice.
    pub warnings: Vec<WarningDto>,
}

/// A predicted action: what a learned substrategy would do here.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PredictionDto {
    /// The action with its parameters relative to the operation's objects.
    pub chosen: ChosenDto,
    /// The substrategy it comes from (`grasp_peg`).
    pub substrategy: String,
    /// The learned rule that would select it.
    pub rule: String,
    /// The substrategy's steps from this one on: what following it agrees to.
    pub sequence: Vec<ChosenDto>,
}

impl PredictionDto {
    /// The wire form of a prediction.
    pub fn from_prediction(p: &wismo_planning::Prediction) -> PredictionDto {
        PredictionDto {
            chosen: ChosenDto::from_chosen(&p.chosen),
            substrategy: p.substrategy.clone(),
            rule: p.rule.clone(),
            sequence: p.sequence.iter().map(ChosenDto::from_chosen).collect(),
        }
    }
}

/// A deviation the classification found: an object missing (with where it was expected), an
/// approach stopped on contact, two slips in a row.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct DeviationDto {
    /// The object.
    pub object: String,
    /// `missing`, `contact` or `slip`.
    pub kind: String,
    /// Where the model expected it (its location before).
    pub expected_location: Option<String>,
    /// Its expected base position, world frame, metres.
    pub expected_position_m: Option<[f64; 3]>,
    /// In words.
    pub text: String,
}

impl DeviationDto {
    /// The wire form of a deviation.
    pub fn from_deviation(d: &Deviation) -> DeviationDto {
        DeviationDto {
            object: d.object.clone(),
            kind: format!("{:?}", d.kind).to_lowercase(),
            expected_location: d.expected_location.clone(),
            expected_position_m: d.expected_position_m,
            text: d.text.clone(),
        }
    }
}

/// A choice on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ChosenDto {
    /// Action type.
    pub action: String,
    /// Parameters.
    pub params: Vec<NamedParamDto>,
}

/// A named parameter of a choice.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct NamedParamDto {
    /// Name.
    pub name: String,
    /// Value.
    pub value: ParamValueDto,
    /// As rules write it.
    pub text: String,
}

impl ChosenDto {
    /// The wire form of a choice.
    pub fn from_chosen(c: &Chosen) -> ChosenDto {
        ChosenDto {
            action: c.action.clone(),
            params: c
                .params
                .iter()
                .map(|(n, v)| NamedParamDto {
                    name: n.clone(),
                    value: ParamValueDto::from_value(v),
                    text: v.text(),
                })
                .collect(),
        }
    }
}

/// An executed choice waiting for its classification to be confirmed or corrected.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct OutcomeDto {
    /// Operation index.
    pub operation: usize,
    /// The choice.
    pub chosen: ChosenDto,
    /// The action sent to the action level.
    pub executed: ActionDto,
    /// The sensor batch.
    pub batch: BatchDto,
    /// The classification the rules made.
    pub classification: Vec<StateFactDto>,
    /// The symbolic state now.
    pub state: Vec<StateFactDto>,
    /// What the action was meant to achieve.
    pub meant: Vec<StateFactDto>,
    /// Whether the classification gives what it was meant to: confirmed by going on.
    pub as_meant: bool,
}

impl OutcomeDto {
    /// The wire form of an outcome.
    pub fn from_outcome(o: &Outcome) -> OutcomeDto {
        OutcomeDto {
            operation: o.operation,
            chosen: ChosenDto::from_chosen(&o.chosen),
            executed: ActionDto::from_action(&o.executed),
            batch: BatchDto::from_batch(&o.batch),
            classification: o
                .classification
                .iter()
                .map(StateFactDto::from_fact)
                .collect(),
            state: o.state.iter().map(StateFactDto::from_fact).collect(),
            meant: o.meant.iter().map(StateFactDto::from_fact).collect(),
            as_meant: o.as_meant,
        }
    }
}

impl From<RoleDto> for Involved {
    fn from(r: RoleDto) -> Involved {
        match r {
            RoleDto::Gripped => Involved::Gripped,
            RoleDto::Target => Involved::Target,
        }
    }
}

impl From<ParamValueDto> for ParamValue {
    fn from(p: ParamValueDto) -> ParamValue {
        match p {
            ParamValueDto::Position { kind, of, offset_m } => ParamValue::Position {
                kind,
                of: of.into(),
                offset_m,
            },
            ParamValueDto::Number(x) => ParamValue::Number(x),
            ParamValueDto::Attribute {
                of,
                attribute,
                factor,
            } => ParamValue::Attribute {
                of: of.into(),
                attribute,
                factor,
            },
        }
    }
}
