//! The planning–acting–perception cycle: per operation, rules select the next action type, rules
//! compute its parameters, the action level executes it, rules classify the outcome from the
//! sensor batch and update the model; repeat until the operator's goal holds.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use wismo_action::{
    Action, ActionLevel, ActionState, ArmedFault, Failure, FailureCause, FaultError, FaultRecord,
    FaultState, ForceGuard, SensorBatch, SensorFunction, Target,
};
use wismo_knowledge::{
    Effect, Engine, Explanation, Position, RuleBase, RuleKind, Tier, Value, WhyNot,
};
use wismo_robot::{Iso3, Operation, Point3, Vec3, World};

mod debug;
mod foresee;

pub use debug::{AgendaEntry, AgendaView, BreakHit, Breakpoint, Phase};
use debug::{Debug, Pending, Progress, Stage};

use crate::containers::Fill;
use crate::frames::{engine_value, frames_from_world};
use crate::operators::{GRASP_PREFIX, Operators, check_operation, role_name, room_checks};
use crate::state::{StateFact, StateValue};
use wismo_knowledge::{Goal, Operator, Role, Want};

/// Limits that end a runaway cycle with an error instead of looping.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Caps {
    /// Rule firings allowed in one phase (classification, parameters) of one step.
    pub firings_per_phase: usize,
    /// Elementary actions allowed for one operation.
    pub actions_per_operation: usize,
}

impl Default for Caps {
    fn default() -> Self {
        Caps {
            firings_per_phase: 500,
            actions_per_operation: 60,
        }
    }
}

/// Where a session stands.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// Executing (or ready to execute) the current operation.
    Running,
    /// Stopped by the operator between actions; `step` or `run` continues.
    Paused,
    /// No action rule applies: the operator must teach the next action.
    NeedsInstruction(Question),
    /// Every operation's goal holds.
    Completed,
    /// Something no rule handles went wrong.
    Failed {
        /// Index of the operation.
        operation: usize,
        /// What went wrong.
        reason: String,
        /// The failed action's cause, when an action's failure ended the session.
        failure: Option<Failure>,
    },
    /// Stopped for good by the operator.
    Aborted {
        /// Index of the operation it stopped in.
        operation: usize,
    },
}

impl Status {
    /// The state's name on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Paused => "paused",
            Status::NeedsInstruction(_) => "needs_instruction",
            Status::Completed => "completed",
            Status::Failed { .. } => "failed",
            Status::Aborted { .. } => "aborted",
        }
    }

    /// Whether the session can still make progress.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            Status::Completed | Status::Failed { .. } | Status::Aborted { .. }
        )
    }
}

/// What the operator is asked when no action rule applies.
#[derive(Clone, Debug, PartialEq)]
pub struct Question {
    /// Index of the operation.
    pub operation: usize,
    /// The operation.
    pub op: Operation,
    /// The symbolic state, `subject.attribute = value`, sorted.
    pub state: Vec<(String, String)>,
    /// Why no action rule applied: the rules that got furthest, with the condition that failed.
    pub why: Vec<String>,
    /// Why the last action failed, if it did (planner, IK, limits, contact, …).
    pub failure: Option<Failure>,
    /// The deviations the classification found that no rule handles: which object, what, and
    /// where it was expected.
    pub deviations: Vec<Deviation>,
}

/// A deviation of the cell from the model, as the classification of the sensor batch found
/// it: what the operator is asked about when no rule handles it.
#[derive(Clone, Debug, PartialEq)]
pub struct Deviation {
    /// The object concerned.
    pub object: String,
    /// What kind of deviation.
    pub kind: DeviationKind,
    /// Where the model expected the object: its location before (`rack_1`), if known.
    pub expected_location: Option<String>,
    /// Where the model expected the object: its base position in the world, metres.
    pub expected_position_m: Option<[f64; 3]>,
    /// The deviation in words.
    pub text: String,
}

/// What kind of deviation a classification found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DeviationKind {
    /// The object is not where the model has it (`?g.location = missing`).
    Missing,
    /// An approach stopped on contact before reaching the object (`?g.deviation = contact`).
    Contact,
    /// The object slipped out of the grip twice in a row (`?g.slipped = twice`).
    Slip,
}

impl DeviationKind {
    /// Every kind, in order.
    pub const ALL: [DeviationKind; 3] = [
        DeviationKind::Missing,
        DeviationKind::Contact,
        DeviationKind::Slip,
    ];

    /// The kind of a wire name.
    pub fn parse(name: &str) -> Option<DeviationKind> {
        DeviationKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The kind's name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            DeviationKind::Missing => "missing",
            DeviationKind::Contact => "contact",
            DeviationKind::Slip => "slip",
        }
    }
}

/// Who chose an executed action.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ChosenBy {
    /// The action rule that selected it.
    Rule(String),
    /// The operator who taught it.
    Operator(String),
    /// The reverse motion of an operator's undo.
    Undo(String),
}

/// One executed action in the run report.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportEntry {
    /// Index of the operation.
    pub operation: usize,
    /// The elementary action.
    pub action: Action,
    /// Who chose it.
    pub chosen_by: ChosenBy,
    /// How it ended (`completed`, `stopped_on_contact`, `blocked`, `failed`).
    pub state: &'static str,
    /// Why it failed, if it did.
    pub failure: Option<Failure>,
}

/// Something that happened, for the log, the WebSocket and the recording.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// An operation began.
    OperationStarted {
        /// Its index.
        index: usize,
        /// The operation.
        op: Operation,
    },
    /// A rule fired.
    RuleFired(Explanation),
    /// The action that the rules selected, with its parameters, about to be executed.
    ActionSelected {
        /// The action.
        action: Action,
        /// The rule that selected it.
        rule: String,
    },
    /// The action level executed the action.
    ActionExecuted {
        /// The sensor batch.
        batch: Box<SensorBatch>,
    },
    /// The executed action failed, was blocked or stopped where it should not have (after its
    /// `ActionExecuted`).
    ActionFailed {
        /// The action.
        action: Action,
        /// Why.
        failure: Failure,
    },
    /// A fault was armed in the cell.
    FaultArmed(FaultRecord),
    /// An armed fault took effect.
    FaultTriggered(FaultRecord),
    /// A symbolic state change made by a rule.
    StateChanged {
        /// Subject.
        subject: String,
        /// Attribute.
        attribute: String,
        /// New value.
        value: String,
    },
    /// The operation's goal holds.
    GoalReached {
        /// Its index.
        index: usize,
    },
    /// A breakpoint paused the session (the `Status(Paused)` follows).
    BreakpointHit(BreakHit),
    /// The session's status changed.
    Status(Status),
}

/// Errors setting up a session.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The world's classes could not become frames.
    #[error("world model: {0}")]
    Frames(#[from] wismo_knowledge::FrameError),
    /// An operation does not fit the world (index, reason).
    #[error("operation {}: {reason}", index + 1)]
    Operation {
        /// Index of the operation.
        index: usize,
        /// Why.
        reason: String,
    },
}

/// One planning–acting–perception session over an operation plan.
pub struct Session<A: ActionLevel> {
    world: Arc<World>,
    engine: Engine,
    cell: A,
    plan: Vec<Operation>,
    /// The operator of each operation of the plan.
    operators: Vec<Operator>,
    /// Every declared operator (the offers and the review read the goal of an operation's).
    declared: Operators,
    index: usize,
    started: bool,
    actions_in_operation: usize,
    status: Status,
    events: Vec<Event>,
    caps: Caps,
    /// Objects that handling has moved: their current pose in the S&P model (dynamic facts).
    poses: BTreeMap<String, Iso3>,
    /// The held object and its pose in the tool frame, from the grip.
    held: Option<(String, Iso3)>,
    /// The rule base the engine was compiled from (kept to recompile after learning or undo).
    rules: RuleBase,
    /// Firings and successes per rule.
    stats: BTreeMap<String, RuleStats>,
    /// Action rules fired in the current operation since the operator last intervened.
    fired_in_operation: Vec<String>,
    /// The last executed step, for the recorder.
    last_step: Option<ExecutedStep>,
    /// Every executed action in order, with who chose it and how it ended.
    report: Vec<ReportEntry>,
    /// Where objects the classification found missing were before (their location value).
    missing_from: BTreeMap<String, StateValue>,
    /// Ids of the armed faults already reported as triggered.
    triggered: Vec<u64>,
    /// Breakpoints, and the step one of them paused.
    debug: Debug,
}

/// How often a rule fired and how often its firing led to the operation's goal without the
/// operator stepping in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RuleStats {
    /// Firings.
    pub fired: u64,
    /// Firings of an action rule after which the operation reached its goal with no question.
    pub succeeded: u64,
}

/// One executed elementary action as the recorder sees it: the symbolic state before, the
/// action type and parameters (as values of the model), who chose it, the sensor batch and the
/// state changes the classification made.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecutedStep {
    /// Index of the operation.
    pub operation: usize,
    /// The symbolic state before the action (without `action.*`), sorted.
    pub before: Vec<StateFact>,
    /// The action type.
    pub action: String,
    /// Its parameters, in the order given.
    pub params: Vec<(String, StateValue)>,
    /// The rule that selected it, or `None` for a taught action.
    pub rule: Option<String>,
    /// The elementary action sent to the action level.
    pub executed: Action,
    /// The tool pose before the action (for undo).
    pub world_from_tool_before: Iso3,
    /// The sensor batch.
    pub batch: SensorBatch,
    /// State changes made by the classification and update rules, in order.
    pub changes: Vec<StateFact>,
}

/// A copy of everything the S&P level knows, to roll back to.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    facts: Vec<StateFact>,
    poses: BTreeMap<String, Iso3>,
    held: Option<(String, Iso3)>,
    index: usize,
    started: bool,
    actions_in_operation: usize,
}

impl Snapshot {
    /// The symbolic state in the snapshot.
    pub fn facts(&self) -> &[StateFact] {
        &self.facts
    }
}

impl<A: ActionLevel> Session<A> {
    /// A session executing `plan` in `world` with `rules` on the action level `cell`. Every
    /// operation is checked against the world and the declared `operators` first; nothing
    /// runs if one does not fit.
    pub fn new(
        world: Arc<World>,
        rules: &RuleBase,
        operators: &Operators,
        cell: A,
        plan: Vec<Operation>,
        caps: Caps,
    ) -> Result<Self, SessionError> {
        let declared = operators;
        let mut operators = Vec::with_capacity(plan.len());
        for (index, op) in plan.iter().enumerate() {
            let operator = check_operation(&world, declared, &op.operator, &op.gripped, &op.target)
                .map_err(|e| SessionError::Operation {
                    index,
                    reason: e.to_string(),
                })?;
            operators.push(operator.clone());
        }
        let frames = frames_from_world(&world)?;
        let mut engine = Engine::new(rules, &frames);
        for (subject, attrs) in world.initial_state() {
            for (attribute, value) in attrs {
                let v = engine_value(&mut engine, value);
                engine.set_state(subject, attribute, v);
            }
        }
        Ok(Session {
            declared: declared.clone(),
            rules: rules.clone(),
            stats: BTreeMap::new(),
            fired_in_operation: Vec::new(),
            last_step: None,
            report: Vec::new(),
            missing_from: BTreeMap::new(),
            triggered: Vec::new(),
            debug: Debug::default(),
            world,
            engine,
            cell,
            plan,
            operators,
            index: 0,
            started: false,
            actions_in_operation: 0,
            status: Status::Running,
            events: Vec::new(),
            caps,
            poses: BTreeMap::new(),
            held: None,
        })
    }

    /// The status.
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// Every event so far, oldest first.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Index of the current operation (equal to the plan's length when done).
    pub fn operation_index(&self) -> usize {
        self.index
    }

    /// The plan.
    pub fn plan(&self) -> &[Operation] {
        &self.plan
    }

    /// The action level.
    pub fn cell(&self) -> &A {
        &self.cell
    }

    /// The action level, mutably (fault injection in tests and demos).
    pub fn cell_mut(&mut self) -> &mut A {
        &mut self.cell
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The engine (for explanations).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The symbolic state as sorted `subject.attribute = value` pairs.
    pub fn state(&self) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = self
            .engine
            .facts()
            .filter_map(|f| {
                let text = self.engine.fact_text(f);
                let inner = text.strip_prefix("state(")?.strip_suffix(')')?;
                let mut object = None;
                let mut attribute = None;
                let mut value = None;
                for part in split_top(inner) {
                    let (k, v) = part.split_once(':')?;
                    match k.trim() {
                        "object" => object = Some(v.trim().to_owned()),
                        "attribute" => attribute = Some(v.trim().to_owned()),
                        "value" => value = Some(v.trim().to_owned()),
                        _ => {}
                    }
                }
                Some((format!("{}.{}", object?, attribute?), value?))
            })
            .filter(|(k, _)| !k.starts_with("action."))
            .collect();
        out.sort();
        out
    }

    /// Pauses between actions.
    pub fn pause(&mut self) {
        if self.status == Status::Running {
            self.set_status(Status::Paused);
        }
    }

    /// Aborts; the session says where it stopped.
    pub fn abort(&mut self) {
        if !self.status.is_final() {
            self.set_status(Status::Aborted {
                operation: self.index,
            });
        }
    }

    /// Resumes a paused session.
    pub fn resume(&mut self) {
        if self.status == Status::Paused {
            self.set_status(Status::Running);
        }
    }

    fn set_status(&mut self, status: Status) {
        self.status = status.clone();
        self.events.push(Event::Status(status));
    }

    /// Runs until the plan completes, fails, needs instruction, is paused or aborted.
    pub fn run(&mut self) -> &Status {
        if self.status == Status::Paused {
            self.resume();
        }
        while self.status == Status::Running {
            self.step_action();
        }
        &self.status
    }

    /// Executes one elementary action (or finishes an operation whose goal holds).
    pub fn step(&mut self) -> &Status {
        if self.status == Status::Paused {
            self.status = Status::Running;
        }
        if self.status == Status::Running {
            self.step_action();
            if self.status == Status::Running {
                self.set_status(Status::Paused);
            }
        }
        &self.status
    }

    fn fail(&mut self, reason: String) {
        let failure = self.last_failure();
        self.set_status(Status::Failed {
            operation: self.index,
            reason,
            failure,
        });
    }

    fn step_action(&mut self) {
        let stage = match self.take_stage() {
            Some(stage) => stage,
            None => match self.begin_step() {
                Some(stage) => stage,
                None => return,
            },
        };
        self.continue_step(stage);
    }

    /// The start of a step: finishes an operation whose goal holds, checks the operation can
    /// go on, and sets the selection phase up; `None` when there is nothing to select.
    fn begin_step(&mut self) -> Option<Stage> {
        if self.index >= self.plan.len() {
            self.set_status(Status::Completed);
            return None;
        }
        let op = self.plan[self.index].clone();
        if !self.started {
            self.started = true;
            self.actions_in_operation = 0;
            self.fired_in_operation.clear();
            self.engine
                .set_operation(&op.operator, &op.gripped, &op.target);
            self.events.push(Event::OperationStarted {
                index: self.index,
                op: op.clone(),
            });
        }
        if self.goal_holds() {
            for rule in std::mem::take(&mut self.fired_in_operation) {
                self.stats.entry(rule).or_default().succeeded += 1;
            }
            self.events.push(Event::GoalReached { index: self.index });
            self.index += 1;
            self.started = false;
            if self.index >= self.plan.len() {
                self.set_status(Status::Completed);
            }
            return None;
        }
        if let Err(reason) = self.room_for_operation() {
            self.fail(reason);
            return None;
        }
        if self.actions_in_operation >= self.caps.actions_per_operation {
            let reason = format!(
                "operation {} ({}, {}, {}) took {} actions without reaching its goal: the rules loop",
                self.index + 1,
                op.operator,
                op.gripped,
                op.target,
                self.actions_in_operation
            );
            self.fail(reason);
            return None;
        }
        let none = self.engine.sym("none");
        self.engine.set_state("action", "type", none);
        Some(Stage::Select {
            held_back: self.irrelevant_substrategy_rules(&op),
            progress: Progress::default(),
        })
    }

    /// Runs a step from `stage` on: selection, parameters, the action, its classification.
    /// A breakpoint keeps the stage it stopped in (see [`Session::suspend`]).
    fn continue_step(&mut self, mut stage: Stage) {
        loop {
            stage = match stage {
                // 1. Select the action type.
                Stage::Select {
                    held_back,
                    mut progress,
                } => {
                    match self.fire_phase(Phase::Select, true, &held_back, &mut progress) {
                        Ok(true) => {}
                        Ok(false) => {
                            return self.suspend(Stage::Select {
                                held_back,
                                progress,
                            });
                        }
                        Err(reason) => return self.fail(reason),
                    }
                    let Some((action_type, rule)) = progress.out.action else {
                        let question = self.question();
                        self.fired_in_operation.clear();
                        self.set_status(Status::NeedsInstruction(question));
                        return;
                    };
                    self.fired_in_operation.push(rule.clone());
                    let t = self.engine.sym(&action_type);
                    self.engine.set_state("action", "type", t);
                    Stage::Params {
                        action_type,
                        rule,
                        held_back,
                        progress: Progress::default(),
                    }
                }
                // 2. Compute its parameters.
                Stage::Params {
                    action_type,
                    rule,
                    held_back,
                    mut progress,
                } => {
                    match self.fire_phase(Phase::Parameters, false, &held_back, &mut progress) {
                        Ok(true) => {}
                        Ok(false) => {
                            return self.suspend(Stage::Params {
                                action_type,
                                rule,
                                held_back,
                                progress,
                            });
                        }
                        Err(reason) => return self.fail(reason),
                    }
                    Stage::Act {
                        action_type,
                        rule,
                        params: progress.out.params,
                    }
                }
                // 3. Act.
                Stage::Act {
                    action_type,
                    rule,
                    params,
                } => match self.start_action(
                    &action_type,
                    &params,
                    ChosenBy::Rule(rule.clone()),
                    true,
                ) {
                    Err(reason) => {
                        return self
                            .fail(format!("rule `{rule}` selected `{action_type}`: {reason}"));
                    }
                    Ok(None) => {
                        return self.suspend(Stage::Act {
                            action_type,
                            rule,
                            params,
                        });
                    }
                    Ok(Some(pending)) => Stage::Classify {
                        pending: Box::new(pending),
                        progress: Progress::default(),
                    },
                },
                // 4. Classify and update.
                Stage::Classify {
                    pending,
                    mut progress,
                } => {
                    match self.fire_phase(Phase::Classify, false, &BTreeSet::new(), &mut progress) {
                        Ok(true) => {}
                        Ok(false) => return self.suspend(Stage::Classify { pending, progress }),
                        Err(reason) => {
                            let rule = pending.rule.clone().unwrap_or_default();
                            let action_type = pending.action_type.clone();
                            self.finish_action(*pending);
                            return self
                                .fail(format!("rule `{rule}` selected `{action_type}`: {reason}"));
                        }
                    }
                    let before = pending.deviations_before.clone();
                    self.finish_action(*pending);
                    self.break_on_deviation(&before);
                    return;
                }
            }
        }
    }

    /// Phases 3 and 4 for an action the operator chose, with its parameters: build the
    /// action, send it to the action level, sense, classify and update (no breakpoint stops
    /// it: the operator is demonstrating).
    fn act(
        &mut self,
        action_type: &str,
        params: &[(String, Value)],
        chosen_by: ChosenBy,
    ) -> Result<(), String> {
        let Some(pending) = self.start_action(action_type, params, chosen_by, false)? else {
            return Err("the action was not executed".to_owned());
        };
        let mut progress = Progress::default();
        let saved = std::mem::take(&mut self.debug.breakpoints);
        let result = self.fire_phase(Phase::Classify, false, &BTreeSet::new(), &mut progress);
        self.debug.breakpoints = saved;
        self.finish_action(pending);
        result.map(|_| ())
    }

    /// Phase 3: builds the action, sets `action.*`, and executes it unless an action
    /// breakpoint stops it first (`Ok(None)`, only if `breakable`); then senses.
    fn start_action(
        &mut self,
        action_type: &str,
        params: &[(String, Value)],
        chosen_by: ChosenBy,
        breakable: bool,
    ) -> Result<Option<Pending>, String> {
        let action = self.build_action(action_type, params)?;
        if breakable && self.break_before_action(action_type, &action) {
            return Ok(None);
        }
        let rule = match &chosen_by {
            ChosenBy::Rule(r) => Some(r.clone()),
            _ => None,
        };
        let before = self.state_facts();
        let world_from_tool_before = self.cell.sense().world_from_tool;
        let t = self.engine.sym(action_type);
        self.engine.set_state("action", "type", t);
        // The target of a motion (a locate's target is where it looks, not where the arm goes).
        let moves = matches!(
            action,
            Action::GrossMotion { .. } | Action::FineMotion { .. }
        );
        if let Some(target) = params
            .iter()
            .find(|(n, _)| n == "target" && moves)
            .map(|(_, v)| v.clone())
        {
            self.engine.set_state("action", "target", target);
        } else {
            let none = self.engine.sym("none");
            self.engine.set_state("action", "target", none);
        }
        self.events.push(Event::ActionSelected {
            action: action.clone(),
            rule: rule.clone().unwrap_or_else(|| "instruction".to_owned()),
        });
        let batch = self.execute_reported(&action, chosen_by);
        self.actions_in_operation += 1;
        let located = self.track_located(&action, params, &batch);
        self.sense(&batch, located.as_deref());
        Ok(Some(Pending {
            action_type: action_type.to_owned(),
            params: params.to_vec(),
            rule,
            before,
            world_from_tool_before,
            action,
            batch,
            first_event: self.events.len(),
            deviations_before: self.deviation_keys(),
        }))
    }

    /// After phase 4: the state changes the classification made, and the step for the
    /// recorder.
    fn finish_action(&mut self, p: Pending) {
        let changes = self.changes_since(p.first_event);
        for c in &changes {
            if c.attribute == "location"
                && c.value == StateValue::sym("missing")
                && let Some(f) = p
                    .before
                    .iter()
                    .find(|f| f.subject == c.subject && f.attribute == "location")
            {
                self.missing_from.insert(c.subject.clone(), f.value.clone());
            }
        }
        let params = p
            .params
            .iter()
            .map(|(n, v)| (n.clone(), self.state_value(v)))
            .collect();
        self.last_step = Some(ExecutedStep {
            operation: self.index,
            before: p.before,
            action: p.action_type,
            params,
            rule: p.rule,
            executed: p.action,
            world_from_tool_before: p.world_from_tool_before,
            batch: p.batch,
            changes,
        });
    }

    /// The state changes recorded as events since `first_event`.
    fn changes_since(&self, first_event: usize) -> Vec<StateFact> {
        self.events[first_event..]
            .iter()
            .filter_map(|e| match e {
                Event::StateChanged {
                    subject, attribute, ..
                } if subject != "action" => self
                    .engine
                    .state(subject, attribute)
                    .map(|v| StateFact::new(subject, attribute, self.state_value(v))),
                _ => None,
            })
            .collect()
    }

    /// Keeps the geometric model of moved objects: a grip fixes the object in the tool frame, a
    /// release leaves it where the tool put it.
    fn track_poses(&mut self, b: &SensorBatch) {
        match (&self.held, &b.holding) {
            (None, Some(name)) => {
                let modelled = self.pose_of(name);
                self.held = Some((name.clone(), b.world_from_tool.inverse() * modelled));
            }
            (Some((name, tool_from_object)), None) => {
                let pose = b.world_from_tool * tool_from_object;
                // Objects stand upright: keep the yaw only.
                let yaw = pose.rotation.euler_angles().2;
                let upright = Iso3::from_parts(pose.translation, wismo_robot::math::rot_z(yaw));
                self.poses.insert(name.clone(), upright);
                self.held = None;
            }
            _ => {}
        }
    }

    /// The model's current pose of an object.
    fn pose_of(&self, name: &str) -> Iso3 {
        self.poses
            .get(name)
            .copied()
            .or_else(|| self.world.object(name).map(|o| o.world_from_object))
            .unwrap_or_else(Iso3::identity)
    }

    /// Sends an action to the action level and reports it: the `ActionExecuted` event, an
    /// `ActionFailed` event when it failed, faults that took effect, and the run report.
    fn execute_reported(&mut self, action: &Action, chosen_by: ChosenBy) -> SensorBatch {
        let batch = self.cell.execute(action);
        self.track_poses(&batch);
        for f in self.cell.faults() {
            if matches!(f.state, FaultState::Triggered { .. }) && !self.triggered.contains(&f.id) {
                self.triggered.push(f.id);
                self.events.push(Event::FaultTriggered(f));
            }
        }
        self.events.push(Event::ActionExecuted {
            batch: Box::new(batch.clone()),
        });
        if let Some(failure) = &batch.failure {
            self.events.push(Event::ActionFailed {
                action: action.clone(),
                failure: failure.clone(),
            });
        }
        self.report.push(ReportEntry {
            operation: self.index,
            action: action.clone(),
            chosen_by,
            state: batch.state.name(),
            failure: batch.failure.clone(),
        });
        batch
    }

    /// After a locate: the object whose position was searched about is where the sensor found
    /// it (the model's pose of it is replaced); returns its name, or `None` if nothing was
    /// found (or the action was not a locate).
    fn track_located(
        &mut self,
        action: &Action,
        params: &[(String, Value)],
        batch: &SensorBatch,
    ) -> Option<String> {
        let Action::Locate { .. } = action else {
            return None;
        };
        let found = batch.located.as_ref()?;
        let Some((_, Value::Pos(p))) = params.iter().find(|(n, _)| n == "target") else {
            return None;
        };
        let object = self.engine.symbols().name(p.object).to_owned();
        self.poses.insert(object.clone(), found.world_from_object);
        // Found where it was classified missing: it is at its place again, displaced.
        let missing = self
            .engine
            .state(&object, "location")
            .is_some_and(|v| text(&self.engine, v) == "missing");
        if let Some(was) = missing.then(|| self.missing_from.remove(&object)).flatten() {
            let v = self.engine_value_of(&was);
            self.engine.set_state(&object, "location", v);
            self.events.push(Event::StateChanged {
                subject: object.clone(),
                attribute: "location".to_owned(),
                value: was.to_string(),
            });
        }
        Some(object)
    }

    /// Puts the sensor batch into working memory as `sensor` facts (`located` names the object
    /// a locate found, see [`Session::track_located`]).
    fn sense(&mut self, b: &SensorBatch, located: Option<&str>) {
        let sym = |e: &mut Engine, s: &str| e.sym(s);
        let yes_no = |e: &mut Engine, b: bool| e.sym(if b { "yes" } else { "no" });
        let readings = vec![
            ("action_state", sym(&mut self.engine, b.state.name())),
            ("force_n", Value::Float(b.force_n.norm())),
            ("force_z_n", Value::Float(b.force_n.z)),
            ("torque_z_nm", Value::Float(b.torque_nm.z)),
            ("gripper_width_m", Value::Float(b.gripper_width_m)),
            ("grip_force_n", Value::Float(b.grip_force_n)),
            ("object_present", yes_no(&mut self.engine, b.object_present)),
            ("slip", yes_no(&mut self.engine, b.slip)),
            (
                "contact_with",
                match &b.state {
                    ActionState::StoppedOnContact { with: Some(w), .. } => sym(&mut self.engine, w),
                    _ => sym(&mut self.engine, "none"),
                },
            ),
            (
                "located_object",
                sym(&mut self.engine, located.unwrap_or("none")),
            ),
            (
                "located_distance_m",
                Value::Float(b.located.as_ref().map_or(0.0, |l| l.distance_m)),
            ),
        ];
        let readings: Vec<(&str, Value)> = readings.into_iter().collect();
        self.engine.set_sensors(&readings);
        let state = self.engine.sym(b.state.name());
        self.engine.set_state("action", "state", state);
    }

    /// Fires the rules of a phase until none is left (or, with `first_action`, until the
    /// first `action` effect), performing state updates and collecting parameters in
    /// `progress`. `Ok(false)`: a rule breakpoint paused the session before a firing; the
    /// phase continues from `progress`.
    fn fire_phase(
        &mut self,
        phase: Phase,
        first_action: bool,
        held_back: &BTreeSet<usize>,
        progress: &mut Progress,
    ) -> Result<bool, String> {
        let kinds = phase.kinds();
        let Progress {
            out,
            fired: fired_rules,
            // Which tier set each attribute in this phase: a rule of a lower tier does not
            // undo what a higher tier (a learned rule, fired first) set, so that the learned
            // one wins in classification as it does in selection.
            set_by,
        } = progress;
        loop {
            if fired_rules.len() >= self.caps.firings_per_phase {
                let mut names = fired_rules.clone();
                names.sort();
                names.dedup();
                return Err(format!(
                    "rule firing cap of {} reached in one phase; rules involved: {}",
                    self.caps.firings_per_phase,
                    names.join(", ")
                ));
            }
            if self.break_before_rule(phase, held_back) {
                return Ok(false);
            }
            let firing = match self
                .engine
                .fire_next_of_except(kinds, &|r| held_back.contains(&r))
            {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => return Err(e.to_string()),
            };
            let explanation = self.engine.explain(&firing);
            let rule = explanation.rule.clone();
            let tier = self.engine.rule_tier(firing.rule).unwrap_or_default();
            self.stats.entry(rule.clone()).or_default().fired += 1;
            fired_rules.push(rule.clone());
            self.events.push(Event::RuleFired(explanation));
            let mut selected = false;
            for effect in &firing.effects {
                match effect {
                    Effect::Action { action } => {
                        if out.action.is_none() {
                            out.action = Some((
                                self.engine.symbols().name(*action).to_owned(),
                                rule.clone(),
                            ));
                            selected = true;
                        }
                    }
                    Effect::Param { name, value } => {
                        let name = self.engine.symbols().name(*name).to_owned();
                        // Higher-priority rules fire first; their parameters win.
                        if !out.params.iter().any(|(n, _)| *n == name) {
                            out.params.push((name, value.clone()));
                        }
                    }
                    Effect::Set {
                        object,
                        attribute,
                        value,
                    } => {
                        let subject = text(&self.engine, object);
                        let attribute_name = self.engine.symbols().name(*attribute).to_owned();
                        let value_text = text(&self.engine, value);
                        let key = (subject.clone(), attribute_name.clone());
                        if set_by.get(&key).is_some_and(|t| *t > tier) {
                            continue;
                        }
                        set_by.insert(key, tier);
                        self.engine.apply(effect).map_err(|e| e.to_string())?;
                        self.events.push(Event::StateChanged {
                            subject,
                            attribute: attribute_name,
                            value: value_text,
                        });
                    }
                    Effect::Halt => {}
                    _ => {
                        self.engine.apply(effect).map_err(|e| e.to_string())?;
                    }
                }
            }
            if first_action && selected {
                break;
            }
        }
        Ok(true)
    }

    /// Turns the selected action type and its parameters into an elementary action.
    fn build_action(
        &self,
        action_type: &str,
        params: &[(String, Value)],
    ) -> Result<Action, String> {
        let get = |n: &str| params.iter().find(|(k, _)| k == n).map(|(_, v)| v);
        let number = |n: &str| -> Result<Option<f64>, String> {
            match get(n) {
                None => Ok(None),
                Some(v) => v
                    .as_f64()
                    .map(Some)
                    .ok_or_else(|| format!("parameter `{n}` must be a number")),
            }
        };
        let target = || -> Result<Target, String> {
            let v = get("target").ok_or("no `target` parameter")?;
            let mut t = self.resolve_target(v)?;
            if let Some(tool) = get("tool") {
                t = self.apply_tool_correction(t, tool)?;
            }
            Ok(t)
        };
        Ok(match action_type {
            "gross_motion" => Action::GrossMotion { target: target()? },
            "fine_motion" => Action::FineMotion {
                target: target()?,
                guard: number("force_limit_n")?.map(|max_force_n| ForceGuard { max_force_n }),
            },
            "open_gripper" => Action::OpenGripper,
            "close_gripper" => Action::CloseGripper,
            "grip" => Action::Grip {
                force_n: number("force_n")?.ok_or("no `force_n` parameter")?,
            },
            "screw" => Action::Screw {
                turns: number("turns")?.ok_or("no `turns` parameter")?,
                max_torque_nm: number("max_torque_nm")?.ok_or("no `max_torque_nm` parameter")?,
            },
            "locate" => Action::Locate {
                around: target()?,
                radius_m: number("radius_m")?.unwrap_or(DEFAULT_LOCATE_RADIUS_M),
            },
            "sense_force" => Action::Sense(SensorFunction::ForceTorque),
            "sense_presence" => Action::Sense(SensorFunction::Presence),
            other => return Err(format!("unknown action type `{other}`")),
        })
    }

    /// Shifts a target for the tool point so that a held tool's working point (its tool
    /// correction, e.g. `tip(?g)`) reaches it instead.
    fn apply_tool_correction(&self, mut t: Target, tool: &Value) -> Result<Target, String> {
        let Value::Pos(p) = tool else {
            return Err(format!(
                "`tool` must be a tool correction such as tip(?g), found {}",
                text(&self.engine, tool)
            ));
        };
        let object = self.engine.symbols().name(p.object).to_owned();
        let kind = self.engine.symbols().name(p.kind).to_owned();
        let spec = self
            .world
            .positions_of(&object)
            .get(&kind)
            .cloned()
            .ok_or_else(|| format!("`{object}` has no `{kind}`"))?;
        if spec.kind != wismo_robot::PositionKind::ToolCorrection {
            return Err(format!("`{object}.{kind}` is not a tool correction"));
        }
        let object_in_world = self.pose_of(&object).rotation;
        let shift = object_in_world * spec.offset_m;
        t.world_from_tool.translation.vector -= shift;
        t.name = format!("{} with {}", t.name, text(&self.engine, tool));
        Ok(t)
    }

    /// A symbolic position `kind(object) + offset` resolved through the world model; the offset
    /// is in the object's frame.
    fn resolve_target(&self, v: &Value) -> Result<Target, String> {
        let Value::Pos(p) = v else {
            return Err(format!(
                "`target` must be a position such as pre(?g), found {}",
                text(&self.engine, v)
            ));
        };
        let object = self.engine.symbols().name(p.object).to_owned();
        let kind = self.engine.symbols().name(p.kind).to_owned();
        let gripped = self
            .plan
            .get(self.index)
            .map_or("", |op| op.gripped.as_str());
        let pose = match self.fill().resolve(&object, &kind, gripped) {
            // A container's place follows what it holds.
            Some(pose) => pose?,
            None => self
                .world
                .resolve_with(&object, &kind, |name| self.poses.get(name).copied())
                .map_err(|e| e.to_string())?,
        };
        let object_yaw = self.pose_of(&object).rotation.euler_angles().2;
        let offset = wismo_robot::math::rot_z(object_yaw) * Vec3::from(p.offset_m);
        let point = Point3::from(pose.translation.vector + offset);
        Ok(Target {
            name: text(&self.engine, v),
            world_from_tool: Iso3::from_parts(point.coords.into(), pose.rotation),
        })
    }

    /// The learned rules that may not select or parameterise the next action of `op`: those of
    /// the shared `grasp_<class>` substrategy once the gripped object is where the operation's
    /// goal wants it. A grasp takes the object in hand to carry it; after it is delivered (a
    /// tool released in its holder) taking it again only undoes the operation, and the
    /// operator is asked what comes next instead.
    fn irrelevant_substrategy_rules(&self, op: &Operation) -> BTreeSet<usize> {
        let delivered = self.operators[self.index].goal.iter().any(|g| {
            g.subject == Role::Gripped
                && g.attribute == "location"
                && self.goal_condition_holds(op, g)
        });
        if !delivered {
            return BTreeSet::new();
        }
        (0..self.engine.rule_count())
            .filter(|&r| {
                self.engine.rule_tier(r) == Some(Tier::LEARNED)
                    && self.engine.rule_name(r).starts_with(GRASP_PREFIX)
            })
            .collect()
    }

    /// Whether the current operation's goal holds in the symbolic state.
    fn goal_holds(&self) -> bool {
        let op = &self.plan[self.index];
        self.operators[self.index]
            .goal
            .iter()
            .all(|g| self.goal_condition_holds(op, g))
    }

    fn goal_condition_holds(&self, op: &Operation, g: &Goal) -> bool {
        let name_of = |r| role_name(op, r);
        let Some(value) = self.engine.state(name_of(&g.subject), &g.attribute) else {
            return false;
        };
        let symbols = self.engine.symbols();
        match (&g.value, value) {
            (Want::Symbol(s), Value::Sym(v)) => symbols.name(*v) == s,
            (Want::Object(r), Value::Sym(v)) => symbols.name(*v) == name_of(r),
            (Want::Position(kind, r), Value::Pos(p)) => {
                symbols.name(p.kind) == kind
                    && symbols.name(p.object) == name_of(r)
                    && p.offset_m == [0.0; 3]
            }
            _ => false,
        }
    }

    /// The symbolic state as plain facts (without the cycle's own `action.*`), sorted by
    /// subject and attribute.
    pub fn state_facts(&self) -> Vec<StateFact> {
        let mut out: Vec<StateFact> = self
            .state()
            .into_iter()
            .filter_map(|(key, _)| {
                let (subject, attribute) = key.split_once('.')?;
                let v = self.engine.state(subject, attribute)?;
                Some(StateFact::new(subject, attribute, self.state_value(v)))
            })
            .collect();
        out.sort_by_key(|a| a.key());
        out
    }

    /// An engine value as a plain state value.
    pub(crate) fn state_value(&self, v: &Value) -> StateValue {
        let symbols = self.engine.symbols();
        match v {
            Value::Nil => StateValue::sym("nil"),
            Value::Int(i) => StateValue::Int(*i),
            Value::Float(f) => StateValue::Float(*f),
            Value::Sym(s) => StateValue::Sym(symbols.name(*s).to_owned()),
            Value::Pos(p) => StateValue::Pos {
                kind: symbols.name(p.kind).to_owned(),
                object: symbols.name(p.object).to_owned(),
                offset_m: p.offset_m,
            },
        }
    }

    /// A plain state value as an engine value.
    pub(crate) fn engine_value_of(&mut self, v: &StateValue) -> Value {
        engine_value_in(&mut self.engine, v)
    }

    /// Firings and successes per rule, sorted by rule name.
    pub fn rule_stats(&self) -> &BTreeMap<String, RuleStats> {
        &self.stats
    }

    /// The rule base the engine runs.
    pub fn rules(&self) -> &RuleBase {
        &self.rules
    }

    /// The last executed step, taken (the recorder consumes it).
    pub(crate) fn take_last_step(&mut self) -> Option<ExecutedStep> {
        self.last_step.take()
    }

    /// Whether the operation at `index` has started (its goal is being worked on).
    #[allow(dead_code)]
    pub(crate) fn operation_started(&self) -> bool {
        self.started
    }

    /// Executes one step of the cycle (one action, or finishing an operation), whatever the
    /// status, unless it is final or a question.
    pub(crate) fn advance(&mut self) {
        if self.status == Status::Paused {
            self.status = Status::Running;
        }
        if self.status == Status::Running {
            self.step_action();
        }
    }

    /// Executes an action the operator chose (phases 3 and 4 of the cycle) in the current
    /// operation. On success the session is running again.
    pub(crate) fn execute_taught(
        &mut self,
        operator: &str,
        action_type: &str,
        params: &[(String, StateValue)],
    ) -> Result<(), String> {
        let params: Vec<(String, Value)> = params
            .iter()
            .map(|(n, v)| (n.clone(), self.engine_value_of(v)))
            .collect();
        self.status = Status::Running;
        self.act(
            action_type,
            &params,
            ChosenBy::Operator(operator.to_owned()),
        )
    }

    /// Executes an elementary action outside the rules (the reverse motion of an undo); the
    /// symbolic state is not touched.
    pub(crate) fn execute_raw(&mut self, operator: &str, action: &Action) -> SensorBatch {
        self.events.push(Event::ActionSelected {
            action: action.clone(),
            rule: "undo".to_owned(),
        });
        self.execute_reported(action, ChosenBy::Undo(operator.to_owned()))
    }

    /// Arms a fault in the action level for its next matching action.
    pub fn arm_fault(&mut self, fault: ArmedFault) -> Result<FaultRecord, FaultError> {
        let id = self.cell.arm_fault(fault)?;
        let record = self
            .cell
            .faults()
            .into_iter()
            .find(|f| f.id == id)
            .ok_or(FaultError::Unsupported)?;
        self.events.push(Event::FaultArmed(record.clone()));
        Ok(record)
    }

    /// The faults armed in the action level, with their state.
    pub fn faults(&self) -> Vec<FaultRecord> {
        self.cell.faults()
    }

    /// Every executed action in order with who chose it, how it ended and why it failed.
    pub fn report(&self) -> &[ReportEntry] {
        &self.report
    }

    /// Number of elementary actions executed so far (the reverse motions of undos included).
    pub fn actions_executed(&self) -> usize {
        self.report.len()
    }

    /// Sets state facts given by the operator (a corrected classification).
    pub(crate) fn set_facts(&mut self, facts: &[StateFact]) {
        for f in facts {
            let v = self.engine_value_of(&f.value);
            self.engine.set_state(&f.subject, &f.attribute, v);
            self.events.push(Event::StateChanged {
                subject: f.subject.clone(),
                attribute: f.attribute.clone(),
                value: f.value.to_string(),
            });
        }
    }

    /// Everything the S&P level knows, to roll back to.
    pub(crate) fn snapshot(&self) -> Snapshot {
        Snapshot {
            facts: self.state_facts(),
            poses: self.poses.clone(),
            held: self.held.clone(),
            index: self.index,
            started: self.started,
            actions_in_operation: self.actions_in_operation,
        }
    }

    /// Rolls the model back to a snapshot (the action level is not moved: see the undo of
    /// the instruction session). The engine is compiled anew, so no activation survives.
    pub(crate) fn restore(&mut self, snapshot: &Snapshot) -> Result<(), SessionError> {
        self.drop_stage();
        self.poses = snapshot.poses.clone();
        self.held = snapshot.held.clone();
        self.index = snapshot.index;
        self.started = snapshot.started;
        self.actions_in_operation = snapshot.actions_in_operation;
        let rules = self.rules.clone();
        self.recompile(&rules, &snapshot.facts)
    }

    /// Replaces the rule base (after learning), keeping the symbolic state.
    pub(crate) fn install_rules(&mut self, rules: RuleBase) -> Result<(), SessionError> {
        // A step paused part-way cannot continue on another network: it starts afresh.
        self.drop_stage();
        let facts = self.state_facts();
        self.recompile(&rules, &facts)?;
        self.rules = rules;
        Ok(())
    }

    fn recompile(&mut self, rules: &RuleBase, facts: &[StateFact]) -> Result<(), SessionError> {
        let frames = frames_from_world(&self.world)?;
        let mut engine = Engine::new(rules, &frames);
        for f in facts {
            let v = engine_value_in(&mut engine, &f.value);
            engine.set_state(&f.subject, &f.attribute, v);
        }
        if self.started && self.index < self.plan.len() {
            let op = &self.plan[self.index];
            engine.set_operation(&op.operator, &op.gripped, &op.target);
        }
        self.engine = engine;
        Ok(())
    }

    /// Sets the status (the instruction session drives it).
    pub(crate) fn force_status(&mut self, status: Status) {
        self.set_status(status);
    }

    /// The current question, asked again (after an undo).
    pub(crate) fn ask(&mut self) {
        let question = self.question();
        self.set_status(Status::NeedsInstruction(question));
    }

    /// Withdraws the question: the next step tries the (changed) rules again.
    pub(crate) fn withdraw_question(&mut self) {
        if matches!(self.status, Status::NeedsInstruction(_)) {
            self.set_status(Status::Running);
        }
    }

    /// The question for the operator: the operation, the state, and why no action rule applied.
    fn question(&self) -> Question {
        let mut why: Vec<(usize, String)> = Vec::new();
        for name in self.engine.rule_names_of(RuleKind::Action) {
            match self.engine.why_not(&name) {
                Ok(WhyNot::Failed {
                    condition,
                    condition_text,
                    ..
                }) => {
                    why.push((
                        condition,
                        format!(
                            "`{name}`: {condition} condition{} held, condition {} failed: {condition_text}",
                            if condition == 1 { "" } else { "s" },
                            condition + 1
                        ),
                    ));
                }
                Ok(WhyNot::AlreadyFired { .. }) => {
                    why.push((
                        usize::MAX,
                        format!("`{name}`: already fired on the same facts (refraction)"),
                    ));
                }
                Ok(WhyNot::OnAgenda { .. }) | Err(_) => {}
            }
        }
        // The rules that got furthest first; ties by name for determinism.
        why.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        // Every rule that failed, not a few: the operator may look for the one they expected.
        let mut why: Vec<String> = why.into_iter().map(|(_, w)| w).collect();
        if why.is_empty() {
            why.push("the rule base has no action rules".into());
        }
        Question {
            operation: self.index,
            op: self.plan[self.index].clone(),
            state: self.state(),
            why,
            failure: self.last_failure(),
            deviations: self.deviations(),
        }
    }

    /// Why the last action of this operation went wrong: its failure as the action level
    /// reported it, or, for a guarded motion that stopped on contact the classification
    /// calls a deviation, the contact.
    fn last_failure(&self) -> Option<Failure> {
        let last = self.report.last().filter(|e| e.operation == self.index)?;
        if let Some(f) = &last.failure {
            return Some(f.clone());
        }
        if last.state != "stopped_on_contact" {
            return None;
        }
        let contact = self
            .state_facts()
            .into_iter()
            .any(|f| f.attribute == "deviation" && f.value == StateValue::sym("contact"));
        let batch = self.events.iter().rev().find_map(|e| match e {
            Event::ActionExecuted { batch } => Some(batch),
            _ => None,
        })?;
        let ActionState::StoppedOnContact { force_n, with } = &batch.state else {
            return None;
        };
        let target = match &last.action {
            Action::FineMotion { target, .. } | Action::GrossMotion { target } => {
                format!(" to {}", target.name)
            }
            _ => String::new(),
        };
        contact.then(|| Failure {
            cause: FailureCause::Contact,
            reason: format!(
                "the {}{target} stopped on contact with {} at {force_n:.1} N before reaching \
                 its target",
                last.action.kind().replace('_', " "),
                with.as_deref().unwrap_or("something"),
            ),
        })
    }

    /// The deviations the symbolic state holds: objects classified missing, approaches stopped
    /// by contact, grips that slipped twice.
    pub fn deviations(&self) -> Vec<Deviation> {
        let mut out = Vec::new();
        for f in self.state_facts() {
            let kind = match (f.attribute.as_str(), &f.value) {
                ("location", StateValue::Sym(v)) if v == "missing" => DeviationKind::Missing,
                ("deviation", StateValue::Sym(v)) if v == "contact" => DeviationKind::Contact,
                ("slipped", StateValue::Sym(v)) if v == "twice" => DeviationKind::Slip,
                _ => continue,
            };
            let object = f.subject.clone();
            if self.world.object(&object).is_none() {
                continue;
            }
            let p = self.pose_of(&object).translation.vector;
            let at = [p.x, p.y, p.z];
            let expected_location = match kind {
                DeviationKind::Missing => self.missing_from.get(&object).map(|v| v.to_string()),
                _ => self
                    .state_facts()
                    .into_iter()
                    .find(|g| g.subject == object && g.attribute == "location")
                    .map(|g| g.value.to_string()),
            };
            let place = format!(
                "{}at ({:.3}, {:.3}, {:.3}) m",
                expected_location
                    .as_deref()
                    .map_or_else(String::new, |l| format!("on {l} ")),
                at[0],
                at[1],
                at[2]
            );
            let text = match kind {
                DeviationKind::Missing => format!(
                    "{object} is missing: the model has it {place}, but the gripper closed on \
                     nothing there"
                ),
                DeviationKind::Contact => format!(
                    "the approach to {object} stopped on contact: it is not where the model has \
                     it ({place}), or something is in the way"
                ),
                DeviationKind::Slip => format!(
                    "{object} slipped out of the grip twice in a row (the regrip with twice the \
                     force slipped too); the model has it {place}"
                ),
            };
            out.push(Deviation {
                object,
                kind,
                expected_location,
                expected_position_m: Some(at),
                text,
            });
        }
        out
    }
}

/// Containers that fill up: the model's view of what they hold, and the refusal of an
/// operation that would put an object into a full one.
impl<A: ActionLevel> Session<A> {
    /// What containers hold, by the symbolic state and the tracked poses.
    fn fill(&self) -> Fill<'_> {
        let symbol = |subject: &str, attribute: &str| match self.engine.state(subject, attribute) {
            Some(Value::Sym(s)) => Some(self.engine.symbols().name(*s).to_owned()),
            _ => None,
        };
        let held = symbol("gripper", "holding");
        Fill::new(
            &self.world,
            |o| symbol(o, "location"),
            |o| match self.engine.state(o, "contents") {
                Some(Value::Int(n)) => usize::try_from(*n).ok(),
                _ => None,
            },
            held.as_deref(),
            &self.poses,
        )
    }

    /// Refuses the current operation, before it moves anything, when it would put its object
    /// into a full container.
    fn room_for_operation(&self) -> Result<(), String> {
        let (Some(op), Some(operator)) =
            (self.plan.get(self.index), self.operators.get(self.index))
        else {
            return Ok(());
        };
        let fill = self.fill();
        let full = room_checks(operator, op).find_map(|(c, o)| fill.room(c, o).err());
        full.map_or(Ok(()), |full| {
            Err(format!(
                "operation {} ({}, {}, {}) refused before anything moved: {full}",
                self.index + 1,
                op.operator,
                op.gripped,
                op.target
            ))
        })
    }

    /// The declared operators this session was checked against.
    pub fn operators(&self) -> &Operators {
        &self.declared
    }
}

/// Search radius of a taught `locate` without a `radius_m` parameter, metres.
pub(crate) const DEFAULT_LOCATE_RADIUS_M: f64 = 0.1;

/// The elementary action types the cycle can build from an action rule's or operator's
/// choice.
pub const ACTION_TYPES: [&str; 9] = [
    "gross_motion",
    "fine_motion",
    "open_gripper",
    "close_gripper",
    "grip",
    "screw",
    "locate",
    "sense_force",
    "sense_presence",
];

#[derive(Default)]
struct PhaseResult {
    action: Option<(String, String)>,
    params: Vec<(String, Value)>,
}

/// A plain state value as a value of `engine`.
pub(crate) fn engine_value_in(engine: &mut Engine, v: &StateValue) -> Value {
    match v {
        StateValue::Sym(s) => engine.sym(s),
        StateValue::Int(i) => Value::Int(*i),
        StateValue::Float(f) => Value::Float(*f),
        StateValue::Pos {
            kind,
            object,
            offset_m,
        } => {
            let (Value::Sym(kind), Value::Sym(object)) = (engine.sym(kind), engine.sym(object))
            else {
                unreachable!("Engine::sym returns symbols")
            };
            Value::Pos(Arc::new(Position {
                kind,
                object,
                offset_m: *offset_m,
            }))
        }
    }
}

/// A value as rules print it.
fn text(engine: &Engine, v: &Value) -> String {
    v.display(engine.symbols()).to_string()
}

/// Splits `a: x, b: f(y, z)` at top-level commas.
fn split_top(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let mut start = 0;
    for (i, c) in s.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}
