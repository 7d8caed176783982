//! Instruction sessions: the S&P cycle with an operator in the loop, as an explicit state
//! machine independent of any user interface.
//!
//! ```text
//!            run/step                      choose                 confirm(corrections)
//!  Paused ────────────▶ Asking(question) ─────────▶ Confirming ─────────────────────────▶ Paused
//!                         │  follow (the prediction: its substrategy's rules run on)      ▲
//!                         └───────────────────────────────────────────────────────────────┘
//!     │  ▲                 ▲   │ undo                  │ undo
//!     │  │ accept/reject   │   └───────────────────────┘ (reverse motion, symbolic rollback)
//!     │  └────────────── Reviewing(proposal) ◀── a taught operation reached its goal
//!     └──▶ Completed | Failed | Aborted (abort from any state that is not final)
//! ```
//!
//! `Running` is the state inside `run` and `step` only; every call returns with the session
//! waiting for someone: paused (for `run`/`step`), asking, confirming, reviewing, or final.
//! Going on after an answer is the caller's decision (the server goes on running when the
//! operator last pressed Run).
//!
//! One operator controls the arm at a time ([`InstructionSession::take_control`]); every call
//! that teaches (choose, confirm, undo, accept, reject) names the operator and is refused for
//! anyone else. Driving (run, step, pause, abort) and arming faults are open to the controller,
//! or to anyone while nobody controls the session: a session nobody controls runs unattended on
//! its rule set until it asks, and waits asking until someone takes control. Reading (state,
//! offers, proposal, log) is open to watchers.
//!
//! A question leads with a [`Prediction`]: the action the most similar learned substrategy
//! would take, parameters filled in. Following it is one answer; choosing another action is
//! one answer too, and an outcome that gives what the action was meant to achieve
//! ([`Outcome::as_meant`]) is confirmed by going on, without an answer ([`Answers`] counts
//! choices, predictions followed, confirmations, corrections, reviews and undos apart).
//!
//! Every acknowledged step appends [`Record`]s to the session's instruction log; the caller
//! makes them durable ([`InstructionSession::take_unsynced`], fsync) before acknowledging.
//! [`InstructionSession::resume`] rebuilds a session from its log.

use std::sync::Arc;

use wismo_action::{Action, ActionLevel, ArmedFault, Failure, FaultRecord, SensorBatch, Target};
use wismo_knowledge::{Item, RuleDecl, Tier, load_tiered, parse};
use wismo_robot::{Operation, World};

use crate::advise::Suggestion;
use crate::cycle::{Breakpoint, Caps, ExecutedStep, Question, Session, Snapshot, Status};
use crate::hygiene::{Existing, Finding, FindingKind, Graph, check_rules};
use crate::learned::{LearnedRule, Library};
use crate::log::Record;
use crate::operators::Operators;
use crate::predict::{Prediction, Predictor, admits, lifted_substrategy};
use crate::recorder::{
    ClassLevel, ContextRule, DemoStep, Demonstration, RecorderKind, Unseen, generalise_in,
    rule_lits, unseen_situations,
};
use crate::state::{StateFact, StateValue};
use crate::taught::{Chosen, Involved, Offer, ParamValue, TeachError};
use crate::validate::{ParamBounds, check_choice, check_corrections, rule_attributes};
use crate::warning::Warning;

/// Where an instruction session stands.
#[derive(Clone, Debug, PartialEq)]
pub enum TeachState {
    /// The cycle executes actions (inside `run` and `step` only: between calls a session is
    /// never running).
    Running,
    /// Between actions, waiting for `run` or `step`: a new session, after `step`, and after
    /// an answer (confirm, accept, reject).
    Paused,
    /// No action rule applies: the operator picks one of the [`InstructionSession::offers`].
    Asking(Question),
    /// The chosen action was executed: the operator confirms or corrects its classification.
    Confirming(Box<Outcome>),
    /// An operation with taught steps reached its goal: the generated rules await acceptance.
    Reviewing(Box<Proposal>),
    /// Every operation's goal holds.
    Completed,
    /// Something went wrong that no rule and no operator answer handles.
    Failed {
        /// Operation index.
        operation: usize,
        /// Why.
        reason: String,
        /// The failed action's cause, when an action's failure ended the session.
        failure: Option<Failure>,
    },
    /// Stopped for good.
    Aborted {
        /// Operation index.
        operation: usize,
    },
}

impl TeachState {
    /// Name on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            TeachState::Running => "running",
            TeachState::Paused => "paused",
            TeachState::Asking(_) => "asking",
            TeachState::Confirming(_) => "confirming",
            TeachState::Reviewing(_) => "reviewing",
            TeachState::Completed => "completed",
            TeachState::Failed { .. } => "failed",
            TeachState::Aborted { .. } => "aborted",
        }
    }

    /// Whether nothing more can happen.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            TeachState::Completed | TeachState::Failed { .. } | TeachState::Aborted { .. }
        )
    }
}

/// A corrected classification: the state fact the operator sets.
pub type Correction = StateFact;

/// What the executed action did, shown for confirmation.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Operation index.
    pub operation: usize,
    /// The choice.
    pub chosen: Chosen,
    /// The elementary action sent to the action level.
    pub executed: Action,
    /// The sensor batch.
    pub batch: SensorBatch,
    /// The classification the rules made: the state facts they changed.
    pub classification: Vec<StateFact>,
    /// The symbolic state now.
    pub state: Vec<StateFact>,
    /// What the action was meant to achieve (`robot.at = pre(probe_1)` for a motion to
    /// `pre(?g)`, `gripper.holding = probe_1` for a grip).
    pub meant: Vec<StateFact>,
    /// Whether the classification gives what was meant: then going on confirms it and the
    /// operator need not answer.
    pub as_meant: bool,
}

/// The rules generated from a demonstration, with what the checks found.
#[derive(Clone, Debug, PartialEq)]
pub struct Proposal {
    /// The demonstration.
    pub demonstration: Demonstration,
    /// The class level the rules are generalised to.
    pub level: ClassLevel,
    /// The generated rules.
    pub rules: Vec<LearnedRule>,
    /// Conflicts, redundancies, subsumptions, merge candidates.
    pub findings: Vec<Finding>,
    /// The substrategy as a graph.
    pub graph: Graph,
    /// Per generated rule (in order), the hand-written rules it overrides where both apply
    /// (learned rules are in the higher tier); rules that override none are left out.
    pub overrides: Vec<(String, Vec<String>)>,
    /// Situations the demonstration never showed in which a new action rule would fire.
    pub unseen: Vec<Unseen>,
    /// The learned rules followed in this operation, lifted to its objects' classes and
    /// operator: they replace the rules of the same names on acceptance.
    pub followed: Vec<String>,
}

impl Proposal {
    /// The generated rules as one rule text.
    pub fn text(&self) -> String {
        self.rules
            .iter()
            .map(LearnedRule::text)
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The conflicts found (certain and possible).
    pub fn conflicts(&self) -> Vec<&Finding> {
        self.findings
            .iter()
            .filter(|f| {
                matches!(
                    f.kind,
                    FindingKind::Conflict | FindingKind::PossibleConflict
                )
            })
            .collect()
    }
}

/// What to do with conflicting learned rules on acceptance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ConflictPolicy {
    /// Refuse to accept while there is a conflict with a learned rule (the default). A
    /// conflict with a hand-written rule never refuses: the learned tier overrides it.
    #[default]
    Refuse,
    /// Replace the conflicting learned rules by the new ones (hand-written rules are never
    /// replaced: a conflict with one is always refused).
    ReplaceLearned,
}

/// The operator's acceptance of a proposal.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Acceptance {
    /// Lift `?g` to this superclass of the instance's class.
    pub gripped_class: Option<String>,
    /// Lift `?t` to this superclass.
    pub target_class: Option<String>,
    /// Conflicts.
    pub on_conflict: ConflictPolicy,
    /// Merge rules equal but for one object's class into one at their common superclass.
    pub merge: bool,
    /// Time stamp for the provenance (the caller's clock; tests give a fixed one).
    pub at: String,
}

/// What acceptance did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AcceptReport {
    /// Rules added to the library.
    pub installed: Vec<String>,
    /// New rules not added because an equivalent or more general rule exists (new, existing).
    pub redundant: Vec<(String, String)>,
    /// Learned rules removed because a new rule subsumes or replaces them (existing, new).
    pub replaced: Vec<(String, String)>,
    /// Learned rules lifted to a common superclass by a merge (existing, new, class).
    pub merged: Vec<(String, String, String)>,
}

/// Operator answers given in this session.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Answers {
    /// Actions chosen (the predicted one followed, or another).
    pub choices: usize,
    /// Of the choices, how many followed the workbench's prediction.
    pub predicted: usize,
    /// Classifications confirmed as proposed although they differed from what the action was
    /// meant to achieve.
    pub confirmations: usize,
    /// Outcomes that gave what was meant, confirmed by going on (no answer: not in the total).
    pub continued: usize,
    /// Classifications corrected.
    pub corrections: usize,
    /// Proposals accepted or rejected.
    pub reviews: usize,
    /// Steps undone.
    pub undos: usize,
}

impl Answers {
    /// Every answer.
    pub fn total(&self) -> usize {
        self.choices + self.confirmations + self.corrections + self.reviews + self.undos
    }
}

/// The steps of the current operation so far.
struct Trace {
    operation: usize,
    initial: Vec<StateFact>,
    steps: Vec<DemoStep>,
    executed: Vec<ExecutedStep>,
    snapshots: Vec<Snapshot>,
    /// Where the operator followed a prediction: the step index it began at, the snapshot
    /// then, and the followed rules before it (for undo).
    follows: Vec<(usize, Snapshot, Vec<LearnedRule>)>,
}

/// Who makes a driving call ([`InstructionSession::run`], `step`, `pause`, `abort`,
/// `arm_fault`): an operator's name (`"ada"`, `&String`), `Some(name)`, or nobody (`None`).
pub trait Caller<'a> {
    /// The operator, if one is named.
    fn operator(self) -> Option<&'a str>;
}

impl<'a> Caller<'a> for &'a str {
    fn operator(self) -> Option<&'a str> {
        Some(self)
    }
}

impl<'a> Caller<'a> for &'a String {
    fn operator(self) -> Option<&'a str> {
        Some(self.as_str())
    }
}

impl<'a> Caller<'a> for Option<&'a str> {
    fn operator(self) -> Option<&'a str> {
        self
    }
}

/// An instruction session: a [`Session`] with the operator in the loop and the recorder.
pub struct InstructionSession<A: ActionLevel> {
    session: Session<A>,
    world: Arc<World>,
    base: Vec<(String, String)>,
    base_rules: Vec<RuleDecl>,
    library: Library,
    recorder: RecorderKind,
    id: String,
    state: TeachState,
    controller: Option<String>,
    log: Vec<Record>,
    synced: usize,
    trace: Option<Trace>,
    pending: Option<(DemoStep, ExecutedStep, Snapshot)>,
    demonstrations: Vec<Demonstration>,
    answers: Answers,
    bounds: ParamBounds,
    /// The prediction for the current question.
    prediction: Option<Prediction>,
    /// Learned rules followed in the current operation, lifted (they shadow the library's
    /// rules of the same names until the review).
    adopted: Vec<LearnedRule>,
    /// Bumped whenever the engine's rules change (accept, follow, undo, a new library).
    rules_version: u64,
    /// The predictor for `rules_version`.
    predictor: Option<(u64, Predictor)>,
    /// The model before a step a breakpoint paused part-way (for the recorder and undo).
    step_snapshot: Option<Snapshot>,
}

fn rule_base(
    base: &[(String, String)],
    library: &Library,
) -> Result<wismo_knowledge::RuleBase, TeachError> {
    let lib = library.to_text();
    let mut sources: Vec<(&str, &str, Tier)> = base
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str(), Tier::WRITTEN))
        .collect();
    // Learned rules win where they and hand-written ones both apply.
    sources.push(("rules/learned", &lib, Tier::LEARNED));
    let loaded = load_tiered(&sources);
    if loaded.diagnostics.is_empty() {
        Ok(loaded.rules)
    } else {
        Err(TeachError::Rules(loaded.diagnostics))
    }
}

impl<A: ActionLevel> InstructionSession<A> {
    /// A session over `plan` with the hand-written rule files `base` (`(name, text)`) and the
    /// learned `library`, both active, its operations checked against the declared
    /// `operators`; `id` names the session in the log and in provenance.
    // The server builds sessions with every argument; a builder would change its API.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        world: Arc<World>,
        base: Vec<(String, String)>,
        library: Library,
        operators: &Operators,
        cell: A,
        plan: Vec<Operation>,
        caps: Caps,
        recorder: RecorderKind,
        id: &str,
    ) -> Result<Self, TeachError> {
        let rules = rule_base(&base, &library)?;
        let session = Session::new(world.clone(), &rules, operators, cell, plan.clone(), caps)?;
        let base_rules = base
            .iter()
            .flat_map(|(n, t)| parse(n, t).0.items)
            .filter_map(|i| match i {
                Item::Rule(r) => Some(r),
                _ => None,
            })
            .collect();
        let initial = session.state_facts();
        let mut s = InstructionSession {
            session,
            world: world.clone(),
            base,
            base_rules,
            library,
            recorder,
            id: id.to_owned(),
            state: TeachState::Paused,
            controller: None,
            log: Vec::new(),
            synced: 0,
            trace: None,
            pending: None,
            demonstrations: Vec::new(),
            answers: Answers::default(),
            bounds: ParamBounds::for_world(&world),
            prediction: None,
            adopted: Vec::new(),
            rules_version: 0,
            predictor: None,
            step_snapshot: None,
        };
        s.log.push(Record::Started {
            session: id.to_owned(),
            world: world.name().to_owned(),
            plan,
            recorder,
            initial,
        });
        Ok(s)
    }

    // ----- reading (anyone) -------------------------------------------------------------

    /// The state.
    pub fn state(&self) -> &TeachState {
        &self.state
    }

    /// The underlying S&P session (events, symbolic state, cell, rule statistics).
    pub fn session(&self) -> &Session<A> {
        &self.session
    }

    /// Who controls the arm.
    pub fn controller(&self) -> Option<&str> {
        self.controller.as_deref()
    }

    /// The learned library (what the server writes to `rules/learned/`).
    pub fn library(&self) -> &Library {
        &self.library
    }

    /// The whole instruction log.
    pub fn records(&self) -> &[Record] {
        &self.log
    }

    /// Records appended since the last call: write and fsync them, then acknowledge.
    pub fn take_unsynced(&mut self) -> Vec<Record> {
        let out = self.log[self.synced..].to_vec();
        self.synced = self.log.len();
        out
    }

    /// The demonstrations finished so far.
    pub fn demonstrations(&self) -> &[Demonstration] {
        &self.demonstrations
    }

    /// The operator answers so far.
    pub fn answers(&self) -> Answers {
        self.answers
    }

    /// The session id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The elementary actions the operator may choose now, with parameters relative to the
    /// operation's objects (empty unless asking).
    pub fn offers(&self) -> Vec<Offer> {
        let TeachState::Asking(q) = &self.state else {
            return Vec::new();
        };
        crate::offers::offers_for(
            &self.world,
            self.session.operators().get(&q.op.operator),
            &q.op,
        )
    }

    /// The plausible next step when the operation delivers its gripped object (asking only):
    /// the default the dialog leads with when there is no prediction. See `advise`.
    pub fn suggestion(&self) -> Option<Suggestion> {
        let TeachState::Asking(q) = &self.state else {
            return None;
        };
        crate::advise::plausible_next(
            &self.world,
            self.session.operators().get(&q.op.operator),
            &q.op,
            &self.session.state_facts(),
            &self.offers(),
        )
    }

    /// What the model says against executing `chosen` now (asking only), without executing
    /// it: gripping where nothing can be gripped, opening an open gripper, a motion to where
    /// the arm is, an unguarded fine motion that would hit something (the action level's
    /// exact check). A choice [`InstructionSession::choose`] would refuse is refused here the
    /// same way; an empty list means nothing speaks against it. Reading: open to watchers.
    pub fn warnings(&mut self, chosen: &Chosen) -> Result<Vec<Warning>, TeachError> {
        let TeachState::Asking(q) = &self.state else {
            return Err(self.wrong("check an action"));
        };
        let op = q.op.clone();
        let declared = self.session.operators().get(&op.operator);
        check_choice(&self.world, declared, &op, chosen, &self.bounds)?;
        let params = self.resolved_params(&op, chosen)?;
        self.session
            .foresee(&chosen.action, &params)
            .map_err(TeachError::Execution)
    }

    /// A choice's parameters resolved for `op`.
    fn resolved_params(
        &self,
        op: &Operation,
        chosen: &Chosen,
    ) -> Result<Vec<(String, StateValue)>, TeachError> {
        chosen
            .params
            .iter()
            .map(|(n, p)| {
                p.resolve(op, &self.world)
                    .map(|v| (n.clone(), v))
                    .ok_or_else(|| {
                        TeachError::BadChoice(format!(
                            "parameter `{n}`: {} does not resolve",
                            p.text()
                        ))
                    })
            })
            .collect()
    }

    /// The action the most similar learned substrategy would take now, with its parameters
    /// (asking only): [`InstructionSession::follow`] takes it.
    pub fn prediction(&self) -> Option<&Prediction> {
        match self.state {
            TeachState::Asking(_) => self.prediction.as_ref(),
            _ => None,
        }
    }

    // ----- control --------------------------------------------------------------------------

    /// Takes control of the arm; refused while someone else has it.
    pub fn take_control(&mut self, operator: &str) -> Result<(), TeachError> {
        match &self.controller {
            Some(c) if c != operator => Err(TeachError::NotController {
                controller: Some(c.clone()),
            }),
            Some(_) => Ok(()),
            None => {
                self.controller = Some(operator.to_owned());
                self.log.push(Record::Control {
                    operator: operator.to_owned(),
                    taken: true,
                });
                Ok(())
            }
        }
    }

    /// Gives control back.
    pub fn release_control(&mut self, operator: &str) -> Result<(), TeachError> {
        self.check(operator)?;
        self.controller = None;
        self.log.push(Record::Control {
            operator: operator.to_owned(),
            taken: false,
        });
        Ok(())
    }

    /// The bounds taught parameters are checked against.
    pub fn bounds(&self) -> ParamBounds {
        self.bounds
    }

    /// Replaces the bounds taught parameters are checked against.
    pub fn set_bounds(&mut self, bounds: ParamBounds) {
        self.bounds = bounds;
    }

    /// Whether `operator` (or an anonymous caller, `None`) may drive: the controller, or anyone
    /// while nobody controls the session.
    fn check_driver(&self, operator: Option<&str>) -> Result<(), TeachError> {
        match (&self.controller, operator) {
            (None, _) => Ok(()),
            (Some(c), Some(o)) if c == o => Ok(()),
            (Some(c), _) => Err(TeachError::NotController {
                controller: Some(c.clone()),
            }),
        }
    }

    fn check(&self, operator: &str) -> Result<(), TeachError> {
        if self.controller.as_deref() == Some(operator) {
            Ok(())
        } else {
            Err(TeachError::NotController {
                controller: self.controller.clone(),
            })
        }
    }

    /// Records the rule set the session runs on (by the library's names), so that resuming and
    /// replaying its log load the same rules.
    pub fn note_rule_set(&mut self, rules: &[String]) {
        self.log.push(Record::RuleSet {
            rules: rules.to_vec(),
        });
    }

    fn wrong(&self, call: &'static str) -> TeachError {
        TeachError::WrongState {
            call,
            state: self.state.name(),
        }
    }

    // ----- running --------------------------------------------------------------------------

    /// Runs until a question, a review, the end, or a failure. Allowed for the controller, or
    /// for anyone (`None` included) while nobody controls the session.
    pub fn run<'o>(&mut self, operator: impl Caller<'o>) -> Result<&TeachState, TeachError> {
        self.check_driver(operator.operator())?;
        self.drive(false)
    }

    /// Executes one action (or finishes an operation) and pauses. Allowed as [`Self::run`].
    pub fn step<'o>(&mut self, operator: impl Caller<'o>) -> Result<&TeachState, TeachError> {
        self.check_driver(operator.operator())?;
        self.drive(true)
    }

    /// Checks that `operator` may pause (as [`Self::run`]). Every call returns between actions,
    /// so the session is paused already when it is not waiting for an answer; a caller that
    /// runs on action by action (the server after Run) stops doing so.
    pub fn pause<'o>(&mut self, operator: impl Caller<'o>) -> Result<(), TeachError> {
        self.check_driver(operator.operator())?;
        if self.state == TeachState::Running {
            self.state = TeachState::Paused;
        }
        Ok(())
    }

    /// Arms a fault in the cell for its next matching action (see [`wismo_action::FaultKind`]);
    /// allowed as [`Self::run`]. Logged with the number of actions executed so far, so that a
    /// resumed session arms it at the same point.
    pub fn arm_fault<'o>(
        &mut self,
        operator: impl Caller<'o>,
        fault: ArmedFault,
    ) -> Result<FaultRecord, TeachError> {
        self.check_driver(operator.operator())?;
        if self.state.is_final() {
            return Err(self.wrong("arm a fault"));
        }
        let at_action = self.session.actions_executed();
        let record = self.session.arm_fault(fault.clone())?;
        self.log.push(Record::FaultArmed { at_action, fault });
        Ok(record)
    }

    /// Withdraws the open question so that the cycle tries its rules again: after the rule base
    /// changed (rules accepted in another session), a question may have an answer now. Allowed
    /// as [`Self::run`]; the session is paused, and the next `run` or `step` asks again only if
    /// still no rule applies. Nothing is logged: a replay on the same rules does the same.
    pub fn reconsider<'o>(&mut self, operator: impl Caller<'o>) -> Result<(), TeachError> {
        self.check_driver(operator.operator())?;
        if !matches!(self.state, TeachState::Asking(_)) {
            return Err(self.wrong("reconsider"));
        }
        self.session.withdraw_question();
        self.state = TeachState::Paused;
        Ok(())
    }

    /// The faults armed in the cell, with their state.
    pub fn faults(&self) -> Vec<FaultRecord> {
        self.session.faults()
    }

    /// Aborts the session (allowed as [`Self::run`]).
    pub fn abort<'o>(&mut self, operator: impl Caller<'o>) -> Result<(), TeachError> {
        self.check_driver(operator.operator())?;
        if !self.state.is_final() {
            self.session.abort();
            self.state = TeachState::Aborted {
                operation: self.session.operation_index(),
            };
            self.log.push(Record::Finished {
                status: "aborted".into(),
            });
        }
        Ok(())
    }

    fn drive(&mut self, single: bool) -> Result<&TeachState, TeachError> {
        self.drive_with(single, false)
    }

    /// Like [`Self::step`], but also pauses when an operation's goal is reached before the next
    /// operation's first action, so that a caller running on (the server after Run) can report
    /// the new operation before its first motion starts.
    pub fn step_to_boundary<'o>(
        &mut self,
        operator: impl Caller<'o>,
    ) -> Result<&TeachState, TeachError> {
        self.check_driver(operator.operator())?;
        self.drive_with(true, true)
    }

    fn drive_with(&mut self, single: bool, boundary: bool) -> Result<&TeachState, TeachError> {
        match self.state {
            TeachState::Running | TeachState::Paused => {}
            _ => return Err(self.wrong("run")),
        }
        self.state = TeachState::Running;
        loop {
            match self.session.status().clone() {
                Status::NeedsInstruction(q) => {
                    self.ensure_trace();
                    self.ask(q);
                    break;
                }
                Status::Completed => {
                    self.state = TeachState::Completed;
                    self.log.push(Record::Finished {
                        status: "completed".into(),
                    });
                    break;
                }
                Status::Failed {
                    operation,
                    reason,
                    failure,
                } => {
                    self.state = TeachState::Failed {
                        operation,
                        reason,
                        failure,
                    };
                    self.log.push(Record::Finished {
                        status: "failed".into(),
                    });
                    break;
                }
                Status::Aborted { operation } => {
                    self.state = TeachState::Aborted { operation };
                    break;
                }
                Status::Running | Status::Paused => {}
            }
            self.ensure_trace();
            let before = self.session.operation_index();
            let snapshot = self
                .step_snapshot
                .take()
                .unwrap_or_else(|| self.session.snapshot());
            self.session.advance();
            if self.session.is_suspended() {
                // A breakpoint paused the step part-way: it continues on the next drive.
                self.step_snapshot = Some(snapshot);
                self.state = TeachState::Paused;
                break;
            }
            let acted = if let Some(step) = self.session.take_last_step() {
                self.record_auto(step, snapshot);
                true
            } else {
                false
            };
            if self.session.operation_index() > before
                && let Some(p) = self.finish_operation()
            {
                self.state = TeachState::Reviewing(Box::new(p));
                break;
            }
            if self.session.breakpoint_hit().is_some() {
                self.state = TeachState::Paused;
                break;
            }
            if single
                && (acted || (boundary && self.session.operation_index() > before))
                && self.session.status() == &Status::Running
            {
                self.state = TeachState::Paused;
                break;
            }
        }
        Ok(&self.state)
    }

    fn ensure_trace(&mut self) {
        let index = self.session.operation_index();
        if self.trace.as_ref().is_none_or(|t| t.operation != index) {
            self.trace = Some(Trace {
                operation: index,
                initial: self.session.state_facts(),
                steps: Vec::new(),
                executed: Vec::new(),
                snapshots: Vec::new(),
                follows: Vec::new(),
            });
        }
    }

    fn record_auto(&mut self, step: ExecutedStep, snapshot: Snapshot) {
        let rule = step.rule.clone().unwrap_or_default();
        let op = self.session.plan()[step.operation].clone();
        self.log.push(Record::Auto {
            operation: step.operation,
            rule: rule.clone(),
            action: step.action.clone(),
            params: step.params.clone(),
            outcome: step.batch.state.name().to_owned(),
            changes: step.changes.clone(),
            failure: step.batch.failure.clone(),
        });
        let demo_step = DemoStep {
            before: step.before.clone(),
            action: step.action.clone(),
            params: step
                .params
                .iter()
                .map(|(n, v)| (n.clone(), generalise_param(v, &op)))
                .collect(),
            rule: Some(rule),
            outcome: step.batch.state.name().to_owned(),
            proposed: step.changes.clone(),
            corrections: Vec::new(),
        };
        if let Some(t) = self
            .trace
            .as_mut()
            .filter(|t| t.operation == step.operation)
        {
            t.steps.push(demo_step);
            t.executed.push(step);
            t.snapshots.push(snapshot);
        }
    }

    /// At the goal of an operation: a proposal if the operator taught something in it.
    fn finish_operation(&mut self) -> Option<Proposal> {
        let t = self.trace.take()?;
        if !t.steps.iter().any(DemoStep::taught) && self.adopted.is_empty() {
            return None;
        }
        let op = self.session.plan()[t.operation].clone();
        let demo = Demonstration {
            id: format!("{}/op{}", self.id, t.operation + 1),
            operation_index: t.operation,
            op: op.clone(),
            initial: t.initial,
            steps: t.steps,
            final_state: self.session.state_facts(),
            operator: self.controller.clone().unwrap_or_default(),
        };
        let level = ClassLevel::of_instances(&self.world, &op)?;
        Some(self.propose(demo, level, ""))
    }

    fn propose(&self, demo: Demonstration, level: ClassLevel, at: &str) -> Proposal {
        let active = self.active_library();
        let op = &demo.op;
        // The learned action rules that may fire in this operation, as the recorder must keep
        // its new rules apart from them.
        let context: Vec<ContextRule> = active
            .rules()
            .iter()
            .filter(|r| r.decl.kind == wismo_knowledge::RuleKind::Action)
            .filter(|r| admits(&self.world, &r.decl, op))
            .map(|r| {
                let action = r
                    .decl
                    .actions
                    .iter()
                    .find_map(|a| match a {
                        wismo_knowledge::Action::Action(n) => Some(n.text.clone()),
                        _ => None,
                    })
                    .unwrap_or_default();
                let params: Vec<(String, ParamValue)> = active
                    .get(&format!("{}_params", r.name()))
                    .map(|p| {
                        p.decl
                            .actions
                            .iter()
                            .filter_map(|a| match a {
                                wismo_knowledge::Action::Param(n, e) => {
                                    Some((n.text.clone(), crate::predict::param_of(e)?))
                                }
                                _ => None,
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                ContextRule {
                    lits: rule_lits(&r.decl, op),
                    decision: crate::recorder::decision_text(&action, &params),
                }
            })
            .collect();
        let generalised = generalise_in(&demo, &self.world, &level, self.recorder, at, &context);
        let mut new_rules = generalised.rules;
        // Keep names unique against the library.
        for r in &mut new_rules {
            let base = r.decl.name.text.clone();
            let mut n = base.clone();
            let mut k = 1;
            while self.library.get(&n).is_some() || self.adopted.iter().any(|a| a.name() == n) {
                k += 1;
                n = format!("{base}_v{k}");
            }
            r.decl.name.text = n;
        }
        let provenance = crate::learned::Provenance {
            demonstration: demo.id.clone(),
            operation: format!("{}, {}, {}", op.operator, op.gripped, op.target),
            step: 0,
            operator: demo.operator.clone(),
            at: at.to_owned(),
        };
        let mut rules: Vec<LearnedRule> = self
            .adopted
            .iter()
            .map(|r| {
                let mut r = r.clone();
                if !r.provenance.iter().any(|p| p.demonstration == demo.id) {
                    r.provenance.push(provenance.clone());
                }
                r
            })
            .collect();
        let followed: Vec<String> = rules.iter().map(|r| r.name().to_owned()).collect();
        rules.extend(new_rules);
        let findings = self.check_new(&rules, &followed);
        let graph = demo.graph(&self.world);
        let world = &self.world;
        let is_subclass = |c: &str, a: &str| world.ancestors(c).contains(&a);
        let overrides = rules
            .iter()
            .map(|r| {
                (
                    r.name().to_owned(),
                    crate::overrides::overridden_rules(
                        r,
                        &self.base_rules,
                        self.session.operators(),
                        &is_subclass,
                    ),
                )
            })
            .filter(|(_, o)| !o.is_empty())
            .collect();
        let operator = self.session.operators().get(&op.operator);
        let goal = |s: &[StateFact]| crate::predict::goal_holds_in(operator, op, s);
        let renamed: Vec<(String, Vec<crate::recorder::Lit>)> = generalised
            .lits
            .iter()
            .zip(
                rules
                    .iter()
                    .skip(followed.len())
                    .filter(|r| r.decl.kind == wismo_knowledge::RuleKind::Action),
            )
            .map(|((_, l), r)| (r.name().to_owned(), l.clone()))
            .collect();
        let unseen = if self.recorder == RecorderKind::Relevant {
            unseen_situations(&demo, &self.world, &renamed, &goal, 2)
        } else {
            Vec::new()
        };
        Proposal {
            demonstration: demo,
            level,
            rules,
            findings,
            graph,
            overrides,
            unseen,
            followed,
        }
    }

    /// The library with the rules followed in this operation in place of the originals: what
    /// the engine runs.
    fn active_library(&self) -> Library {
        if self.adopted.is_empty() {
            return self.library.clone();
        }
        let mut lib = self
            .library
            .filtered(|r| !self.adopted.iter().any(|a| a.name() == r.name()));
        for a in &self.adopted {
            lib.push(a.clone());
        }
        lib
    }

    /// Enters asking with the question and the prediction for it.
    fn ask(&mut self, q: Question) {
        // The relaxed substrategies are compiled once per rule base, not per question.
        let stale = self
            .predictor
            .as_ref()
            .is_none_or(|(n, _)| *n != self.rules_version);
        if stale {
            let p = Predictor::new(&self.world, &self.active_library());
            self.predictor = p.map(|p| (self.rules_version, p));
        }
        let state = self.session.state_facts();
        self.prediction = self
            .predictor
            .as_ref()
            .and_then(|(_, p)| p.predict(&self.world, &q.op, &state));
        self.state = TeachState::Asking(q);
    }

    fn check_new(&self, rules: &[LearnedRule], followed: &[String]) -> Vec<Finding> {
        let new: Vec<&RuleDecl> = rules.iter().map(|r| &r.decl).collect();
        let mut existing: Vec<Existing<'_>> = self
            .base_rules
            .iter()
            .map(|d| Existing {
                decl: d,
                learned: false,
            })
            .collect();
        // A followed rule replaces the rule of its name: that one is not compared.
        existing.extend(
            self.library
                .enabled_rules()
                .filter(|r| !followed.iter().any(|f| f == r.name()))
                .map(|r| Existing {
                    decl: &r.decl,
                    learned: true,
                }),
        );
        let world = &self.world;
        let is_subclass = |c: &str, a: &str| world.ancestors(c).contains(&a);
        let common = |a: &str, b: &str| common_class(world, a, b);
        check_rules(&new, &existing, &is_subclass, &common)
    }

    /// The proposal under review regenerated at another class level (a preview; nothing is
    /// accepted).
    pub fn preview(
        &self,
        gripped_class: Option<&str>,
        target_class: Option<&str>,
    ) -> Result<Proposal, TeachError> {
        let TeachState::Reviewing(p) = &self.state else {
            return Err(self.wrong("preview"));
        };
        let level = self.level_for(&p.demonstration.op, gripped_class, target_class)?;
        Ok(self.propose(p.demonstration.clone(), level, ""))
    }

    fn level_for(
        &self,
        op: &Operation,
        gripped: Option<&str>,
        target: Option<&str>,
    ) -> Result<ClassLevel, TeachError> {
        let mut level = ClassLevel::of_instances(&self.world, op)
            .ok_or_else(|| TeachError::BadChoice("unknown objects".into()))?;
        for (object, class, slot) in [
            (&op.gripped, gripped, &mut level.gripped),
            (&op.target, target, &mut level.target),
        ] {
            if let Some(c) = class {
                if !self.world.is_a(object, c) {
                    return Err(TeachError::BadClass {
                        object: object.clone(),
                        class: c.to_owned(),
                    });
                }
                *slot = c.to_owned();
            }
        }
        Ok(level)
    }

    // ----- teaching -------------------------------------------------------------------------

    /// Executes the operator's choice (asking → confirming).
    pub fn choose(&mut self, operator: &str, chosen: Chosen) -> Result<&Outcome, TeachError> {
        self.check(operator)?;
        let TeachState::Asking(q) = &self.state else {
            return Err(self.wrong("choose an action"));
        };
        let op = q.op.clone();
        let declared = self.session.operators().get(&op.operator);
        check_choice(&self.world, declared, &op, &chosen, &self.bounds)?;
        let params = self.resolved_params(&op, &chosen)?;
        let snapshot = self.session.snapshot();
        if let Err(e) = self
            .session
            .execute_taught(operator, &chosen.action, &params)
        {
            // Nothing moved (the action did not build): back to the question.
            self.session.restore(&snapshot)?;
            self.session.ask();
            return Err(TeachError::Execution(e));
        }
        let Some(executed) = self.session.take_last_step() else {
            return Err(TeachError::Execution("no step recorded".into()));
        };
        self.answers.choices += 1;
        let step = DemoStep {
            before: executed.before.clone(),
            action: chosen.action.clone(),
            params: chosen.params.clone(),
            rule: None,
            outcome: executed.batch.state.name().to_owned(),
            proposed: executed.changes.clone(),
            corrections: Vec::new(),
        };
        let state = self.session.state_facts();
        let meant = meant_by(&chosen, &op, &executed.changes);
        let as_meant = meant.iter().all(|m| state.contains(m));
        let outcome = Outcome {
            operation: executed.operation,
            chosen,
            executed: executed.executed.clone(),
            batch: executed.batch.clone(),
            classification: executed.changes.clone(),
            state,
            meant,
            as_meant,
        };
        self.pending = Some((step, executed, snapshot));
        self.state = TeachState::Confirming(Box::new(outcome));
        match &self.state {
            TeachState::Confirming(o) => Ok(o),
            _ => Err(self.wrong("choose an action")),
        }
    }

    /// Follows the prediction (asking → paused): the predicted substrategy's rules, lifted to
    /// this operation's operator and objects' classes where they were not, run from here on
    /// (each step shown as the rules' own, to be paused, undone or corrected); the lifted rules
    /// are part of the operation's review and replace the originals when it is accepted. One
    /// answer. Logged: sync the log before acknowledging.
    pub fn follow(&mut self, operator: &str) -> Result<&TeachState, TeachError> {
        self.check(operator)?;
        let TeachState::Asking(q) = &self.state else {
            return Err(self.wrong("follow the prediction"));
        };
        let Some(p) = self.prediction.clone() else {
            return Err(TeachError::BadChoice(
                "there is no prediction to follow: choose an action".into(),
            ));
        };
        let operation = q.operation;
        let active = self.active_library();
        let lifted = lifted_substrategy(&active, &p.substrategy, &p.lift);
        let mut adopted = self.adopted.clone();
        for r in lifted {
            match adopted.iter_mut().find(|a| a.name() == r.name()) {
                Some(a) => *a = r,
                None => adopted.push(r),
            }
        }
        let previous = std::mem::replace(&mut self.adopted, adopted);
        let rules = match rule_base(&self.base, &self.active_library()) {
            Ok(r) => r,
            Err(e) => {
                self.adopted = previous;
                return Err(e);
            }
        };
        self.session.install_rules(rules)?;
        self.rules_version += 1;
        self.ensure_trace();
        let snapshot = self.session.snapshot();
        if let Some(t) = self.trace.as_mut() {
            t.follows.push((t.steps.len(), snapshot, previous));
        }
        self.answers.choices += 1;
        self.answers.predicted += 1;
        self.log.push(Record::Followed {
            operation,
            operator: operator.to_owned(),
            substrategy: p.substrategy.clone(),
            rule: p.rule.clone(),
        });
        self.prediction = None;
        self.session.force_status(Status::Running);
        self.state = TeachState::Paused;
        Ok(&self.state)
    }

    /// Confirms the classification, with the operator's corrections (empty: as proposed);
    /// confirming → paused. The step is logged: sync the log before acknowledging.
    pub fn confirm(
        &mut self,
        operator: &str,
        corrections: Vec<Correction>,
    ) -> Result<(), TeachError> {
        self.check(operator)?;
        if !matches!(self.state, TeachState::Confirming(_)) {
            return Err(self.wrong("confirm"));
        }
        let mut vocabulary = rule_attributes(
            &self
                .base_rules
                .iter()
                .chain(self.library.rules().iter().map(|r| &r.decl))
                .cloned()
                .collect::<Vec<_>>(),
        );
        // An attribute a declared operator's goal names is the model's too: a new verb is
        // taught by recording it (`?g.presented_to = ?t`) before any rule sets it.
        for o in self.session.operators().iter() {
            vocabulary.extend(o.goal.iter().map(|g| g.attribute.clone()));
        }
        vocabulary.sort();
        vocabulary.dedup();
        check_corrections(
            &self.world,
            &self.session.state_facts(),
            &vocabulary,
            &corrections,
        )?;
        let Some((mut step, executed, snapshot)) = self.pending.take() else {
            return Err(self.wrong("confirm"));
        };
        let corrections: Vec<StateFact> = corrections
            .into_iter()
            .filter(|c| {
                // A correction equal to the state already is a confirmation.
                !self.session.state_facts().iter().any(|f| f == c)
            })
            .collect();
        let as_meant = matches!(&self.state, TeachState::Confirming(o) if o.as_meant);
        self.session.set_facts(&corrections);
        if !corrections.is_empty() {
            self.answers.corrections += 1;
        } else if as_meant {
            // What was meant happened: going on is the confirmation.
            self.answers.continued += 1;
        } else {
            self.answers.confirmations += 1;
        }
        step.corrections = corrections.clone();
        let b = &executed.batch;
        let sensor = vec![
            ("action_state".to_owned(), StateValue::sym(b.state.name())),
            ("force_n".to_owned(), StateValue::Float(b.force_n.norm())),
            ("torque_z_nm".to_owned(), StateValue::Float(b.torque_nm.z)),
            (
                "gripper_width_m".to_owned(),
                StateValue::Float(b.gripper_width_m),
            ),
            ("grip_force_n".to_owned(), StateValue::Float(b.grip_force_n)),
            (
                "object_present".to_owned(),
                StateValue::sym(if b.object_present { "yes" } else { "no" }),
            ),
            (
                "slip".to_owned(),
                StateValue::sym(if b.slip { "yes" } else { "no" }),
            ),
        ];
        self.log.push(Record::Taught {
            operation: executed.operation,
            operator: operator.to_owned(),
            action: step.action.clone(),
            params: step.params.clone(),
            outcome: step.outcome.clone(),
            sensor,
            proposed: step.proposed.clone(),
            corrections,
            state_after: self.session.state_facts(),
        });
        self.ensure_trace();
        if let Some(t) = self.trace.as_mut() {
            t.steps.push(step);
            t.executed.push(executed);
            t.snapshots.push(snapshot);
        }
        self.session.force_status(Status::Running);
        self.state = TeachState::Paused;
        Ok(())
    }

    /// Undoes the last taught step: while confirming, the step just executed; while asking,
    /// the last taught step of this operation, or the last prediction followed, and every step
    /// the rules took after it (a followed substrategy's rules are withdrawn again). The arm
    /// moves back (a motion of the same class to the previous tool pose; gripper actions are
    /// reversed) and the symbolic state rolls back. Ends asking.
    pub fn undo(&mut self, operator: &str) -> Result<&TeachState, TeachError> {
        self.check(operator)?;
        let operation = self.session.operation_index();
        match &self.state {
            TeachState::Confirming(_) => {
                let Some((_, executed, snapshot)) = self.pending.take() else {
                    return Err(self.wrong("undo"));
                };
                self.reverse(operator, &executed);
                self.session.restore(&snapshot)?;
            }
            TeachState::Asking(_) => {
                let Some(t) = self.trace.as_mut() else {
                    return Err(TeachError::NothingToUndo);
                };
                let taught = t.steps.iter().rposition(DemoStep::taught);
                let followed = t.follows.last().map(|f| f.0);
                // The later of the last taught step and the last prediction followed (with
                // every step its rules took) is undone.
                let (last, follow) = match (taught, followed) {
                    (Some(a), Some(b)) if b > a => (b, t.follows.pop()),
                    (None, Some(b)) => (b, t.follows.pop()),
                    (Some(a), _) => (a, None),
                    (None, None) => return Err(TeachError::NothingToUndo),
                };
                let executed: Vec<ExecutedStep> = t.executed.drain(last..).collect();
                let mut snapshot = t.snapshots.drain(last..).next();
                t.steps.truncate(last);
                for e in executed.iter().rev() {
                    self.reverse(operator, e);
                }
                if let Some((_, at, adopted)) = follow {
                    snapshot = snapshot.or(Some(at));
                    self.adopted = adopted;
                    let rules = rule_base(&self.base, &self.active_library())?;
                    self.session.install_rules(rules)?;
                    self.rules_version += 1;
                }
                if let Some(s) = snapshot {
                    self.session.restore(&s)?;
                }
            }
            _ => return Err(self.wrong("undo")),
        }
        self.answers.undos += 1;
        self.log.push(Record::Undone {
            operation,
            operator: operator.to_owned(),
        });
        self.session.ask();
        if let Status::NeedsInstruction(q) = self.session.status().clone() {
            self.ask(q);
        }
        Ok(&self.state)
    }

    fn reverse(&mut self, operator: &str, e: &ExecutedStep) {
        let back = Target {
            name: "undo: back to the previous tool pose".to_owned(),
            world_from_tool: e.world_from_tool_before,
        };
        let held_before = e
            .before
            .iter()
            .find(|f| f.subject == "gripper" && f.attribute == "holding")
            .and_then(|f| f.value.object_ref().map(str::to_owned))
            .filter(|h| h != "none");
        let reverse = match &e.executed {
            Action::GrossMotion { .. } => Some(Action::GrossMotion { target: back }),
            Action::Jog(_) => Some(Action::Jog(wismo_action::Jog::Tool { target: back })),
            Action::FineMotion { .. } => Some(Action::FineMotion {
                target: back,
                guard: None,
            }),
            Action::Grip { .. } | Action::CloseGripper => Some(Action::OpenGripper),
            Action::OpenGripper => match held_before {
                Some(h) => {
                    let force_n = match self.world.attributes_of(&h).get("grip_force_n") {
                        Some(wismo_robot::Value::Number(n)) => *n,
                        _ => 20.0,
                    };
                    Some(Action::Grip { force_n })
                }
                None => {
                    let closed = e.before.iter().any(|f| {
                        f.subject == "gripper"
                            && f.attribute == "state"
                            && f.value == StateValue::sym("closed")
                    });
                    closed.then_some(Action::CloseGripper)
                }
            },
            Action::Screw {
                turns,
                max_torque_nm,
            } => Some(Action::Screw {
                turns: -turns,
                max_torque_nm: *max_torque_nm,
            }),
            Action::Sense(_) | Action::Locate { .. } => None,
        };
        if let Some(a) = reverse {
            self.session.execute_raw(operator, &a);
        }
    }

    // ----- reviewing ------------------------------------------------------------------------

    /// The proposal under review.
    pub fn proposal(&self) -> Option<&Proposal> {
        match &self.state {
            TeachState::Reviewing(p) => Some(p),
            _ => None,
        }
    }

    /// Accepts the generated rules at the class level given (reviewing → paused): checks
    /// them, merges, installs them in the library and the running engine. Refused with the
    /// conflicting rules shown when there is a conflict the policy does not resolve.
    pub fn accept(
        &mut self,
        operator: &str,
        acceptance: Acceptance,
    ) -> Result<AcceptReport, TeachError> {
        self.check(operator)?;
        let TeachState::Reviewing(p) = &self.state else {
            return Err(self.wrong("accept"));
        };
        let demo = p.demonstration.clone();
        let level = self.level_for(
            &demo.op,
            acceptance.gripped_class.as_deref(),
            acceptance.target_class.as_deref(),
        )?;
        let proposal = self.propose(demo.clone(), level.clone(), &acceptance.at);
        let blocking: Vec<Finding> = proposal
            .findings
            .iter()
            .filter(|f| match f.kind {
                // A conflict with a hand-written rule is no refusal: learned rules are in the
                // higher tier, so the new rule overrides it where both apply (the review shows
                // it). Conflicts among the new rules, and with learned ones unless the policy
                // replaces them, are.
                FindingKind::Conflict | FindingKind::PossibleConflict => {
                    proposal.rules.iter().any(|r| r.name() == f.existing_rule)
                        || (f.existing_learned && acceptance.on_conflict == ConflictPolicy::Refuse)
                }
                _ => false,
            })
            .cloned()
            .collect();
        if !blocking.is_empty() {
            return Err(TeachError::Conflicts(blocking));
        }
        let mut library = self.library.clone();
        let mut report = AcceptReport::default();
        for rule in proposal
            .rules
            .iter()
            .filter(|r| proposal.followed.iter().any(|f| f == r.name()))
        {
            // A followed rule, lifted: it takes the place of the rule of its name.
            if let Some(old) = library.remove(rule.name()) {
                report
                    .replaced
                    .push((old.name().to_owned(), rule.name().to_owned()));
            }
            report.installed.push(rule.name().to_owned());
            library.push(rule.clone());
        }
        for rule in proposal
            .rules
            .into_iter()
            .filter(|r| !proposal.followed.iter().any(|f| f == r.name()))
        {
            let mine: Vec<&Finding> = proposal
                .findings
                .iter()
                .filter(|f| f.new_rule == rule.name())
                .collect();
            if let Some(f) = mine
                .iter()
                .find(|f| matches!(f.kind, FindingKind::Redundant | FindingKind::Subsumed))
            {
                if let Some(existing) = library.get_mut(&f.existing_rule) {
                    for p in &rule.provenance {
                        if !existing.provenance.contains(p)
                            && !existing
                                .provenance
                                .iter()
                                .any(|q| q.demonstration == p.demonstration && q.step == p.step)
                        {
                            existing.provenance.push(p.clone());
                        }
                    }
                }
                report
                    .redundant
                    .push((rule.name().to_owned(), f.existing_rule.clone()));
                continue;
            }
            let mut rule = rule;
            for f in &mine {
                let replace = match f.kind {
                    FindingKind::Subsumes => f.existing_learned,
                    FindingKind::Conflict | FindingKind::PossibleConflict => {
                        f.existing_learned
                            && acceptance.on_conflict == ConflictPolicy::ReplaceLearned
                    }
                    _ => false,
                };
                if replace && let Some(old) = library.remove(&f.existing_rule) {
                    if f.kind == FindingKind::Subsumes {
                        let mut p = old.provenance;
                        p.extend(rule.provenance);
                        rule.provenance = p;
                    }
                    report
                        .replaced
                        .push((f.existing_rule.clone(), rule.name().to_owned()));
                }
                if f.kind == FindingKind::Mergeable
                    && acceptance.merge
                    && let (Some((role, class)), Some(old)) =
                        (&f.merged_class, library.remove(&f.existing_rule))
                {
                    let merged = crate::recorder::canonical(lift_class(&old.decl, role, class));
                    let mut p = old.provenance;
                    p.extend(rule.provenance.clone());
                    report.merged.push((
                        f.existing_rule.clone(),
                        rule.name().to_owned(),
                        class.clone(),
                    ));
                    rule = LearnedRule {
                        decl: merged,
                        provenance: p,
                        enabled: true,
                    };
                }
            }
            if library.get(rule.name()).is_none() {
                report.installed.push(rule.name().to_owned());
                library.push(rule);
            }
        }
        library.record_accept(
            &self.library,
            &demo.id,
            operator,
            &acceptance.at,
            &report.installed,
        );
        let rules = rule_base(&self.base, &library)?;
        self.session.install_rules(rules)?;
        self.rules_version += 1;
        self.library = library;
        self.adopted.clear();
        self.answers.reviews += 1;
        self.log.push(Record::Accepted {
            operation: demo.operation_index,
            operator: operator.to_owned(),
            gripped_class: level.gripped,
            target_class: level.target,
            merge: acceptance.merge,
            replace: acceptance.on_conflict == ConflictPolicy::ReplaceLearned,
            at: acceptance.at,
            rules: report.installed.clone(),
        });
        self.demonstrations.push(demo);
        self.state = TeachState::Paused;
        Ok(report)
    }

    /// Rejects the generated rules (reviewing → paused); the demonstration stays in the log.
    pub fn reject(&mut self, operator: &str) -> Result<(), TeachError> {
        self.check(operator)?;
        let TeachState::Reviewing(p) = &self.state else {
            return Err(self.wrong("reject"));
        };
        let demo = p.demonstration.clone();
        if !self.adopted.is_empty() {
            self.adopted.clear();
            let rules = rule_base(&self.base, &self.library)?;
            self.session.install_rules(rules)?;
            self.rules_version += 1;
        }
        self.answers.reviews += 1;
        self.log.push(Record::Rejected {
            operation: demo.operation_index,
            operator: operator.to_owned(),
        });
        self.demonstrations.push(demo);
        self.state = TeachState::Paused;
        Ok(())
    }

    /// Replaces the session's breakpoints (see [`Breakpoint`]).
    pub fn set_breakpoints(&mut self, breakpoints: std::collections::BTreeSet<Breakpoint>) {
        self.session.set_breakpoints(breakpoints);
    }

    /// Before continuing from the breakpoint the session is paused at: with `clear`, that
    /// breakpoint is removed; without, it stays set for its next occasion.
    pub fn clear_breakpoint_hit(&mut self, clear: bool) {
        self.session.clear_hit(clear);
    }

    /// Replaces the library (another session accepted rules); the running engine gets them
    /// too. Only between actions.
    pub fn set_library(&mut self, library: Library) -> Result<(), TeachError> {
        if matches!(self.state, TeachState::Confirming(_)) {
            return Err(self.wrong("change the rule base"));
        }
        let previous = std::mem::replace(&mut self.library, library);
        let rules = match rule_base(&self.base, &self.active_library()) {
            Ok(r) => r,
            Err(e) => {
                self.library = previous;
                return Err(e);
            }
        };
        self.session.install_rules(rules)?;
        self.rules_version += 1;
        if let TeachState::Reviewing(p) = &self.state {
            let p = self.propose(p.demonstration.clone(), p.level.clone(), "");
            self.state = TeachState::Reviewing(Box::new(p));
        }
        Ok(())
    }

    // ----- resume ---------------------------------------------------------------------------

    /// Rebuilds an interrupted session from its log: a fresh session is driven through the
    /// same operator inputs (the cycle and the simulated cell are deterministic, so every
    /// step repeats) and each taught step's resulting state is checked against the log. The
    /// library given should be the one on disk. The rules this session itself learned (every
    /// demonstration of their provenance is one of its own) are set aside: the replay runs on
    /// the library as it was before, or they would answer the very questions they were learned
    /// from, and its accepts install them again.
    pub fn resume(
        world: Arc<World>,
        base: Vec<(String, String)>,
        library: Library,
        operators: &Operators,
        cell: A,
        caps: Caps,
        records: &[Record],
    ) -> Result<Self, TeachError> {
        let Some(Record::Started {
            session,
            plan,
            recorder,
            ..
        }) = records.first()
        else {
            return Err(TeachError::Resume(
                "the log does not start with `started`".into(),
            ));
        };
        let own = |p: &crate::learned::Provenance| {
            p.demonstration.split('/').next() == Some(session.as_str())
        };
        let library =
            library.filtered(|r| r.provenance.is_empty() || !r.provenance.iter().all(own));
        let mut s = InstructionSession::new(
            world,
            base,
            library,
            operators,
            cell,
            plan.clone(),
            caps,
            *recorder,
            session,
        )?;
        let mut controller: Option<String> = None;
        for (i, r) in records.iter().enumerate().skip(1) {
            let at = |e: TeachError| TeachError::Resume(format!("record {}: {e}", i + 1));
            let who = controller.clone().unwrap_or_default();
            match r {
                Record::Control { operator, taken } => {
                    if *taken {
                        s.take_control(operator).map_err(at)?;
                        controller = Some(operator.clone());
                    } else {
                        s.release_control(operator).map_err(at)?;
                        controller = None;
                    }
                }
                Record::Finished { .. } | Record::RuleSet { .. } => {}
                // An action the rules chose: the cycle and the cell are deterministic, so one
                // step repeats it. Taught records later drive to their question from here.
                Record::Auto { rule, .. } => {
                    if matches!(s.state, TeachState::Paused | TeachState::Running) {
                        let driver = controller.clone().unwrap_or_else(|| "api".to_owned());
                        s.step(&driver).map_err(at)?;
                        let replayed = s.session.events().iter().rev().find_map(|e| match e {
                            crate::cycle::Event::ActionSelected { rule, .. } => Some(rule.clone()),
                            _ => None,
                        });
                        if replayed.as_deref() != Some(rule.as_str()) {
                            return Err(TeachError::Resume(format!(
                                "record {}: the replay chose {} where the log has `{rule}`",
                                i + 1,
                                replayed.map_or("nothing".to_owned(), |r| format!("`{r}`"))
                            )));
                        }
                    }
                }
                Record::Taught {
                    action,
                    params,
                    corrections,
                    state_after,
                    operator,
                    ..
                } => {
                    s.drive_to_question(operator).map_err(at)?;
                    s.choose(
                        operator,
                        Chosen {
                            action: action.clone(),
                            params: params.clone(),
                        },
                    )
                    .map_err(at)?;
                    s.confirm(operator, corrections.clone()).map_err(at)?;
                    if s.session.state_facts() != *state_after {
                        return Err(TeachError::Resume(format!(
                            "record {}: the replayed state differs from the logged one",
                            i + 1
                        )));
                    }
                }
                Record::Undone { operator, .. } => {
                    if !matches!(s.state, TeachState::Asking(_) | TeachState::Confirming(_)) {
                        s.drive_to_question(operator).map_err(at)?;
                    }
                    s.undo(operator).map_err(at)?;
                }
                Record::Accepted {
                    operator,
                    gripped_class,
                    target_class,
                    merge,
                    replace,
                    at: stamp,
                    ..
                } => {
                    s.drive_to_question(operator).map_err(at)?;
                    s.accept(
                        operator,
                        Acceptance {
                            gripped_class: Some(gripped_class.clone()),
                            target_class: Some(target_class.clone()),
                            on_conflict: if *replace {
                                ConflictPolicy::ReplaceLearned
                            } else {
                                ConflictPolicy::Refuse
                            },
                            merge: *merge,
                            at: stamp.clone(),
                        },
                    )
                    .map_err(at)?;
                }
                Record::Rejected { operator, .. } => {
                    s.drive_to_question(operator).map_err(at)?;
                    s.reject(operator).map_err(at)?;
                }
                Record::FaultArmed { at_action, fault } => {
                    // Driven to the same point (or the question before it), then armed.
                    while matches!(s.state, TeachState::Running | TeachState::Paused)
                        && s.session.actions_executed() < *at_action
                    {
                        let done = s.session.actions_executed();
                        s.drive(true).map_err(at)?;
                        if s.session.actions_executed() == done && s.state == TeachState::Paused {
                            break;
                        }
                    }
                    if s.session.actions_executed() != *at_action {
                        return Err(TeachError::Resume(format!(
                            "record {}: the fault was armed after {at_action} actions, the replay \
                             reached {}",
                            i + 1,
                            s.session.actions_executed()
                        )));
                    }
                    s.session
                        .arm_fault(fault.clone())
                        .map_err(|e| at(e.into()))?;
                }
                Record::Followed { operator, .. } => {
                    s.drive_to_question(operator).map_err(at)?;
                    s.follow(operator).map_err(at)?;
                }
                Record::Started { .. } => {
                    return Err(TeachError::Resume(format!(
                        "record {}: a second `started`",
                        i + 1
                    )));
                }
            }
            let _ = who;
        }
        // The log is what it was: nothing replayed is new.
        s.log = records.to_vec();
        s.synced = s.log.len();
        Ok(s)
    }

    /// Runs until the session waits for the operator (asking, reviewing) or ends.
    fn drive_to_question(&mut self, operator: &str) -> Result<(), TeachError> {
        if matches!(self.state, TeachState::Running | TeachState::Paused) {
            self.run(operator)?;
        }
        Ok(())
    }
}

/// A model value as a parameter relative to the operation's objects.
fn generalise_param(v: &StateValue, op: &Operation) -> ParamValue {
    match v {
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } if object == &op.gripped || object == &op.target => ParamValue::Position {
            kind: kind.clone(),
            of: if object == &op.gripped {
                Involved::Gripped
            } else {
                Involved::Target
            },
            offset_m: *offset_m,
        },
        other => ParamValue::Number(other.as_f64().unwrap_or(f64::NAN)),
    }
}

/// The most specific common superclass of two classes, unless it is the root.
fn common_class(world: &World, a: &str, b: &str) -> Option<String> {
    let aa = world.ancestors(a);
    let bb = world.ancestors(b);
    let c = aa.iter().find(|c| bb.contains(c))?;
    let root = aa.last()?;
    (c != root).then(|| (*c).to_owned())
}

/// The rule with the class test of `?<role>` replaced.
fn lift_class(decl: &RuleDecl, role: &str, class: &str) -> RuleDecl {
    let mut d = decl.clone();
    for c in &mut d.conditions {
        if let wismo_knowledge::Condition::Isa { var, class: cl } = c
            && var.text == role
        {
            cl.text = class.to_owned();
        }
    }
    d
}

/// What an action was meant to achieve, as state facts: a motion to a position puts the arm
/// there (a guarded one at the position it is offset from), a grip holds the gripped object,
/// opening and closing the jaws set their state; a screw changes the target's state (whatever
/// the classification made of it); a sensor function changes nothing.
fn meant_by(chosen: &Chosen, op: &Operation, changes: &[StateFact]) -> Vec<StateFact> {
    match chosen.action.as_str() {
        "gross_motion" | "fine_motion" => chosen
            .params
            .iter()
            .find(|(n, _)| n == "target")
            .and_then(|(_, v)| match v {
                ParamValue::Position { kind, of, .. } => Some(vec![StateFact::new(
                    "robot",
                    "at",
                    StateValue::Pos {
                        kind: kind.clone(),
                        object: of.of(op).to_owned(),
                        offset_m: [0.0; 3],
                    },
                )]),
                _ => None,
            })
            .unwrap_or_default(),
        "grip" => vec![StateFact::new(
            "gripper",
            "holding",
            StateValue::sym(&op.gripped),
        )],
        "open_gripper" => vec![StateFact::new("gripper", "state", StateValue::sym("open"))],
        "close_gripper" => vec![StateFact::new(
            "gripper",
            "state",
            StateValue::sym("closed"),
        )],
        "screw" => {
            let target_change: Vec<StateFact> = changes
                .iter()
                .filter(|f| f.subject == op.target)
                .cloned()
                .collect();
            if target_change.is_empty() {
                // Nothing happened to the target: not what a screw is for.
                vec![StateFact::new(
                    &op.target,
                    "state",
                    StateValue::sym("changed"),
                )]
            } else {
                target_change
            }
        }
        _ => Vec::new(),
    }
}
