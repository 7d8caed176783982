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
    Effect, Engine, Explanation, Goal, Operator, Position, Role, RuleBase, RuleKind, Tier, Value,
    Want, WhyNot,
};
use wismo_robot::{Iso3, Operation, Point3, Vec3, World};

use crate::containers::Fill;
use crate::frames::{engine_value, frames_from_world};
use crate::operators::{GRASP_PREFIX, Operators, check_operation, role_name, room_checks};
use crate::state::{StateFact, StateValue};

mod debug;
mod foresee;
mod perceive;
mod question;
mod step;

pub use debug::{AgendaEntry, AgendaView, BreakHit, Breakpoint, Phase};
use debug::{Debug, Pending, Progress, Stage};
use step::PhaseResult;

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
    Failed(FailedAt),
    /// Stopped for good by the operator.
    Aborted {
        /// Index of the operation it stopped in.
        operation: usize,
    },
}

/// Where and why a session failed: the cycle's [`Status::Failed`], which an instruction
/// session's [`crate::TeachState::Cycle`] holds too.
#[derive(Clone, Debug, PartialEq)]
pub struct FailedAt {
    /// Index of the operation.
    pub operation: usize,
    /// What went wrong.
    pub reason: String,
    /// The failed action's cause, when an action's failure ended the session.
    pub failure: Option<Failure>,
}

impl Status {
    /// The state's name on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Paused => "paused",
            Status::NeedsInstruction(_) => "needs_instruction",
            Status::Completed => "completed",
            Status::Failed(_) => "failed",
            Status::Aborted { .. } => "aborted",
        }
    }

    /// Whether the session can still make progress.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            Status::Completed | Status::Failed(_) | Status::Aborted { .. }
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

    pub(super) fn set_status(&mut self, status: Status) {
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

    pub(super) fn fail(&mut self, reason: String) {
        let failure = self.last_failure();
        self.set_status(Status::Failed(FailedAt {
            operation: self.index,
            reason,
            failure,
        }));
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

    pub(super) fn recompile(
        &mut self,
        rules: &RuleBase,
        facts: &[StateFact],
    ) -> Result<(), SessionError> {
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

/// A fresh engine over `rules` and `frames` in the symbolic state `state`, with no action yet
/// and the operation `op` set: where a question's action rules fire, for the reference rules'
/// answer (`oracle`) and a substrategy's prediction (`predict`).
pub(crate) fn engine_at(
    rules: &RuleBase,
    frames: &wismo_knowledge::Frames,
    op: &Operation,
    state: &[StateFact],
) -> Engine {
    let mut e = Engine::new(rules, frames);
    for f in state {
        let v = engine_value_in(&mut e, &f.value);
        e.set_state(&f.subject, &f.attribute, v);
    }
    let none = e.sym("none");
    e.set_state("action", "type", none);
    e.set_operation(&op.operator, &op.gripped, &op.target);
    e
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
