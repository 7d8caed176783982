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
//! The states are named as on the wire. Paused, Running, Asking (the cycle's `NeedsInstruction`)
//! and the three ends are the cycle's own [`Status`], held in [`TeachState::Cycle`]; Confirming
//! and Reviewing are the instruction session's own.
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

use wismo_action::{Action, ActionLevel, ArmedFault, FaultRecord, SensorBatch, Target};
use wismo_knowledge::{RuleDecl, Tier, load_tiered, parse_rules};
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

mod answer;
mod resume;
mod review;

use answer::*;

/// Where an instruction session stands: where its cycle stands, or one of the two states only
/// an instruction session has (an executed choice to confirm, taught rules to review).
#[derive(Clone, Debug, PartialEq)]
pub enum TeachState {
    /// The cycle's own state. `Running` only inside `run` and `step` (between calls a session
    /// is never running); `Paused` between actions, waiting for `run` or `step` (a new session,
    /// after `step`, and after an answer); `NeedsInstruction` while the operator picks one of
    /// the [`InstructionSession::offers`] (named `asking` on the wire); and the three ends.
    Cycle(Status),
    /// The chosen action was executed: the operator confirms or corrects its classification.
    Confirming(Box<Outcome>),
    /// An operation with taught steps reached its goal: the generated rules await acceptance.
    Reviewing(Box<Proposal>),
}

impl TeachState {
    /// Name on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            TeachState::Cycle(Status::NeedsInstruction(_)) => "asking",
            TeachState::Cycle(status) => status.name(),
            TeachState::Confirming(_) => "confirming",
            TeachState::Reviewing(_) => "reviewing",
        }
    }

    /// Whether nothing more can happen.
    pub fn is_final(&self) -> bool {
        matches!(self, TeachState::Cycle(status) if status.is_final())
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
        let base_rules = parse_rules(base.iter().map(|(n, t)| (n.as_str(), t.as_str())));
        let initial = session.state_facts();
        let mut s = InstructionSession {
            session,
            world: world.clone(),
            base,
            base_rules,
            library,
            recorder,
            id: id.to_owned(),
            state: TeachState::Cycle(Status::Paused),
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
    pub(super) fn check_driver(&self, operator: Option<&str>) -> Result<(), TeachError> {
        match (&self.controller, operator) {
            (None, _) => Ok(()),
            (Some(c), Some(o)) if c == o => Ok(()),
            (Some(c), _) => Err(TeachError::NotController {
                controller: Some(c.clone()),
            }),
        }
    }

    pub(super) fn check(&self, operator: &str) -> Result<(), TeachError> {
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

    pub(super) fn wrong(&self, call: &'static str) -> TeachError {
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
        if self.state == TeachState::Cycle(Status::Running) {
            self.state = TeachState::Cycle(Status::Paused);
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
        if !matches!(self.state, TeachState::Cycle(Status::NeedsInstruction(_))) {
            return Err(self.wrong("reconsider"));
        }
        self.session.withdraw_question();
        self.state = TeachState::Cycle(Status::Paused);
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
            self.state = TeachState::Cycle(Status::Aborted {
                operation: self.session.operation_index(),
            });
            self.log.push(Record::Finished {
                status: "aborted".into(),
            });
        }
        Ok(())
    }

    pub(super) fn drive(&mut self, single: bool) -> Result<&TeachState, TeachError> {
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

    pub(super) fn drive_with(
        &mut self,
        single: bool,
        boundary: bool,
    ) -> Result<&TeachState, TeachError> {
        match self.state {
            TeachState::Cycle(Status::Running | Status::Paused) => {}
            _ => return Err(self.wrong("run")),
        }
        self.state = TeachState::Cycle(Status::Running);
        loop {
            match self.session.status().clone() {
                Status::NeedsInstruction(q) => {
                    self.ensure_trace();
                    self.ask(q);
                    break;
                }
                ended @ (Status::Completed | Status::Failed(_)) => {
                    self.log.push(Record::Finished {
                        status: ended.name().into(),
                    });
                    self.state = TeachState::Cycle(ended);
                    break;
                }
                aborted @ Status::Aborted { .. } => {
                    self.state = TeachState::Cycle(aborted);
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
                self.state = TeachState::Cycle(Status::Paused);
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
                self.state = TeachState::Cycle(Status::Paused);
                break;
            }
            if single
                && (acted || (boundary && self.session.operation_index() > before))
                && self.session.status() == &Status::Running
            {
                self.state = TeachState::Cycle(Status::Paused);
                break;
            }
        }
        Ok(&self.state)
    }

    pub(super) fn ensure_trace(&mut self) {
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

    pub(super) fn record_auto(&mut self, step: ExecutedStep, snapshot: Snapshot) {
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
}
