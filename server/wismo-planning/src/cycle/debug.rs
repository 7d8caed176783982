//! Debugging a running session as CLIPS and Groot2 users do: the agenda as the cycle will fire
//! it ([`AgendaView`]), breakpoints on a rule, an action type or a deviation kind
//! ([`Breakpoint`]) that pause the session before the firing, before the action, or before
//! the next action after the classification found the deviation ([`BreakHit`]), and the
//! suspended step they leave behind ([`Stage`]), which the next step or run continues.

use std::collections::{BTreeMap, BTreeSet};

use wismo_action::{Action, ActionLevel, SensorBatch};
use wismo_knowledge::{Activation, RuleKind, Tier, Value};
use wismo_robot::Iso3;

use super::{DeviationKind, Event, PhaseResult, Session, Status};
use crate::state::StateFact;

/// Where a breakpoint stops a session.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Breakpoint {
    /// Before the rule of this name fires (in any phase of the cycle).
    Rule(String),
    /// Before an elementary action of this type (`gross_motion`, `grip`, …) is executed,
    /// whoever chose it: after the rules computed its parameters.
    Action(String),
    /// Before the next action, once a classification found a new deviation of this kind.
    Deviation(DeviationKind),
}

impl Breakpoint {
    /// The breakpoint's kind on the wire: `rule`, `action` or `deviation`.
    pub fn kind(&self) -> &'static str {
        match self {
            Breakpoint::Rule(_) => "rule",
            Breakpoint::Action(_) => "action",
            Breakpoint::Deviation(_) => "deviation",
        }
    }

    /// What it names: the rule, the action type or the deviation kind.
    pub fn name(&self) -> &str {
        match self {
            Breakpoint::Rule(n) | Breakpoint::Action(n) => n,
            Breakpoint::Deviation(k) => k.name(),
        }
    }

    /// The breakpoint of a kind and a name as the wire gives them; `None` for an unknown kind
    /// or deviation.
    pub fn parse(kind: &str, name: &str) -> Option<Breakpoint> {
        match kind {
            "rule" => Some(Breakpoint::Rule(name.to_owned())),
            "action" => Some(Breakpoint::Action(name.to_owned())),
            "deviation" => DeviationKind::parse(name).map(Breakpoint::Deviation),
            _ => None,
        }
    }
}

/// A breakpoint that paused the session, and where.
#[derive(Clone, Debug, PartialEq)]
pub struct BreakHit {
    /// The breakpoint.
    pub breakpoint: Breakpoint,
    /// Index of the operation.
    pub operation: usize,
    /// The phase the step stands in.
    pub phase: Phase,
    /// What is about to happen, in words ("rule `pick_grip` is about to fire", …).
    pub text: String,
}

/// The phases of one step of the cycle, in their order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Phase {
    /// Action rules select the next action type.
    Select,
    /// Parameter rules compute its parameters.
    Parameters,
    /// The action is about to be executed.
    Act,
    /// Classification and update rules read the sensor batch.
    Classify,
    /// After this step: activations that wait for a later step (or operation).
    Later,
}

impl Phase {
    /// The phase's name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Select => "select",
            Phase::Parameters => "parameters",
            Phase::Act => "act",
            Phase::Classify => "classify",
            Phase::Later => "later",
        }
    }

    /// The rule kinds that fire in this phase.
    pub(super) fn kinds(self) -> &'static [RuleKind] {
        match self {
            Phase::Select => &[RuleKind::Action],
            Phase::Parameters => &[RuleKind::Parameter],
            Phase::Classify => &[RuleKind::Classify, RuleKind::Update],
            Phase::Act | Phase::Later => &[],
        }
    }
}

/// One waiting activation as the session will fire it.
#[derive(Clone, Debug, PartialEq)]
pub struct AgendaEntry {
    /// The engine's activation: rule, tier, salience, specificity, recency, facts.
    pub activation: Activation,
    /// The phase it is expected to fire in, if nothing changes meanwhile.
    pub phase: Phase,
    /// Held back in this operation: a substrategy rule that does not serve the operation's
    /// remaining goal (it fires in no phase of this operation).
    pub held_back: bool,
    /// The facts it matched, as text.
    pub facts: Vec<String>,
}

/// The agenda of a session in the order the cycle will fire it from where it stands: the
/// current phase's activations in the engine's order (the selection phase fires one), then
/// the later phases of this step, then what waits for later steps, then the held-back rules.
#[derive(Clone, Debug, PartialEq)]
pub struct AgendaView {
    /// The operation the session stands in.
    pub operation: usize,
    /// The phase the session stands in (`select` between actions).
    pub phase: Phase,
    /// The activations, in expected firing order.
    pub entries: Vec<AgendaEntry>,
}

/// How far one phase's firings got (kept over a pause at a breakpoint).
#[derive(Default)]
pub(super) struct Progress {
    pub out: PhaseResult,
    pub fired: Vec<String>,
    /// Which tier set each attribute in this phase (see `Session::fire_phase`).
    pub set_by: BTreeMap<(String, String), Tier>,
}

/// An executed action whose classification is under way.
pub(super) struct Pending {
    pub action_type: String,
    pub params: Vec<(String, Value)>,
    pub rule: Option<String>,
    pub before: Vec<StateFact>,
    pub world_from_tool_before: Iso3,
    pub action: Action,
    pub batch: SensorBatch,
    pub first_event: usize,
    /// The deviations the model showed before this classification.
    pub deviations_before: BTreeSet<(String, DeviationKind)>,
}

/// A step of the cycle that a breakpoint paused, to be continued where it stopped.
pub(super) enum Stage {
    Select {
        held_back: BTreeSet<usize>,
        progress: Progress,
    },
    Params {
        action_type: String,
        rule: String,
        held_back: BTreeSet<usize>,
        progress: Progress,
    },
    Act {
        action_type: String,
        rule: String,
        params: Vec<(String, Value)>,
    },
    Classify {
        pending: Box<Pending>,
        progress: Progress,
    },
}

impl Stage {
    fn phase(&self) -> Phase {
        match self {
            Stage::Select { .. } => Phase::Select,
            Stage::Params { .. } => Phase::Parameters,
            Stage::Act { .. } => Phase::Act,
            Stage::Classify { .. } => Phase::Classify,
        }
    }
}

impl<A: ActionLevel> Session<A> {
    /// The breakpoints set, sorted.
    pub fn breakpoints(&self) -> &BTreeSet<Breakpoint> {
        &self.debug.breakpoints
    }

    /// Replaces the breakpoints. A session paused at one stays paused.
    pub fn set_breakpoints(&mut self, breakpoints: BTreeSet<Breakpoint>) {
        self.debug.breakpoints = breakpoints;
    }

    /// The breakpoint the session is paused at, if a breakpoint paused it.
    pub fn breakpoint_hit(&self) -> Option<&BreakHit> {
        self.debug.hit.as_ref()
    }

    /// Whether a step is paused part-way (at a rule or action breakpoint): the next step or
    /// run continues it.
    pub fn is_suspended(&self) -> bool {
        self.debug.stage.is_some()
    }

    /// Forgets the breakpoint the session is paused at (it stays set); with `clear`, also
    /// removes it from the breakpoints. The next step or run continues past it.
    pub fn clear_hit(&mut self, clear: bool) {
        if clear && let Some(hit) = &self.debug.hit {
            self.debug.breakpoints.remove(&hit.breakpoint);
        }
    }

    /// The agenda as the cycle will fire it from where the session stands.
    pub fn agenda_view(&self) -> AgendaView {
        let phase = self
            .debug
            .stage
            .as_ref()
            .map_or(Phase::Select, Stage::phase);
        let held_back: BTreeSet<usize> = match &self.debug.stage {
            Some(Stage::Select { held_back, .. } | Stage::Params { held_back, .. }) => {
                held_back.clone()
            }
            Some(_) => BTreeSet::new(),
            None if self.started && self.index < self.plan.len() => {
                self.irrelevant_substrategy_rules(&self.plan[self.index])
            }
            None => BTreeSet::new(),
        };
        let order = [
            Phase::Select,
            Phase::Parameters,
            Phase::Act,
            Phase::Classify,
        ];
        let mut entries: Vec<AgendaEntry> = Vec::new();
        let mut later: Vec<AgendaEntry> = Vec::new();
        let mut held: Vec<AgendaEntry> = Vec::new();
        let activations = self.engine.activations();
        let mut placed = vec![false; activations.len()];
        for p in order.into_iter().filter(|p| *p >= phase) {
            let mut selected = false;
            for (i, a) in activations.iter().enumerate() {
                if placed[i] || !p.kinds().contains(&a.kind) {
                    continue;
                }
                let held_here =
                    matches!(p, Phase::Select | Phase::Parameters) && held_back.contains(&a.rule);
                if held_here || (p == Phase::Select && selected) {
                    continue;
                }
                placed[i] = true;
                selected |= p == Phase::Select;
                entries.push(self.entry(a, p, false));
            }
        }
        for (i, a) in activations.iter().enumerate() {
            if placed[i] {
                continue;
            }
            if held_back.contains(&a.rule)
                && matches!(a.kind, RuleKind::Action | RuleKind::Parameter)
            {
                held.push(self.entry(a, Phase::Later, true));
            } else {
                later.push(self.entry(a, Phase::Later, false));
            }
        }
        entries.extend(later);
        entries.extend(held);
        AgendaView {
            operation: self.index,
            phase,
            entries,
        }
    }

    fn entry(&self, a: &Activation, phase: Phase, held_back: bool) -> AgendaEntry {
        AgendaEntry {
            facts: a
                .facts
                .iter()
                .flatten()
                .map(|f| self.engine.fact_text(*f))
                .collect(),
            activation: a.clone(),
            phase,
            held_back,
        }
    }

    /// Before a firing in `phase`: whether a rule breakpoint stops it (and then pauses the
    /// session). The first check after resuming from a breakpoint lets the firing pass.
    pub(super) fn break_before_rule(&mut self, phase: Phase, held_back: &BTreeSet<usize>) -> bool {
        // The first check after resuming is the one that stopped: it passes.
        if std::mem::take(&mut self.debug.passing) || self.debug.breakpoints.is_empty() {
            return false;
        }
        let Some(rule) = self
            .engine
            .next_rule_of_except(phase.kinds(), &|r| held_back.contains(&r))
        else {
            return false;
        };
        let name = self.engine.rule_name(rule).to_owned();
        let bp = Breakpoint::Rule(name.clone());
        if !self.debug.breakpoints.contains(&bp) {
            return false;
        }
        self.hit(bp, phase, format!("rule `{name}` is about to fire"));
        true
    }

    /// Before executing `action` of `action_type`: whether an action breakpoint stops it.
    pub(super) fn break_before_action(&mut self, action_type: &str, action: &Action) -> bool {
        let bp = Breakpoint::Action(action_type.to_owned());
        if std::mem::take(&mut self.debug.passing) || !self.debug.breakpoints.contains(&bp) {
            return false;
        }
        self.hit(
            bp,
            Phase::Act,
            format!("`{action_type}` is about to be executed: {action:?}"),
        );
        true
    }

    /// After a classification: whether it found a new deviation a breakpoint names.
    pub(super) fn break_on_deviation(&mut self, before: &BTreeSet<(String, DeviationKind)>) {
        if self.debug.breakpoints.is_empty() {
            return;
        }
        let found = self.deviations().into_iter().find(|d| {
            !before.contains(&(d.object.clone(), d.kind))
                && self
                    .debug
                    .breakpoints
                    .contains(&Breakpoint::Deviation(d.kind))
        });
        if let Some(d) = found {
            self.hit(
                Breakpoint::Deviation(d.kind),
                Phase::Select,
                format!("the classification found a deviation: {}", d.text),
            );
        }
    }

    /// The deviations the model shows now, as `(object, kind)`.
    pub(super) fn deviation_keys(&self) -> BTreeSet<(String, DeviationKind)> {
        if self.debug.breakpoints.is_empty() {
            return BTreeSet::new();
        }
        self.deviations()
            .into_iter()
            .map(|d| (d.object, d.kind))
            .collect()
    }

    fn hit(&mut self, breakpoint: Breakpoint, phase: Phase, text: String) {
        let hit = BreakHit {
            breakpoint,
            operation: self.index,
            phase,
            text,
        };
        self.debug.hit = Some(hit.clone());
        self.events.push(Event::BreakpointHit(hit));
        self.set_status(Status::Paused);
    }

    /// At the start of a step: the suspended stage to continue, if any; resuming from a rule
    /// or action breakpoint lets that one pass once.
    pub(super) fn take_stage(&mut self) -> Option<Stage> {
        if let Some(hit) = self.debug.hit.take() {
            self.debug.passing = !matches!(hit.breakpoint, Breakpoint::Deviation(_));
        }
        self.debug.stage.take()
    }

    /// Keeps a paused step to continue.
    pub(super) fn suspend(&mut self, stage: Stage) {
        self.debug.stage = Some(stage);
    }

    /// Drops a paused step and the breakpoint it stopped at (the model was rolled back or
    /// recompiled: the next step starts afresh).
    pub(super) fn drop_stage(&mut self) {
        self.debug.stage = None;
        self.debug.hit = None;
        self.debug.passing = false;
    }
}

/// The debugging state of a session.
#[derive(Default)]
pub(super) struct Debug {
    pub breakpoints: BTreeSet<Breakpoint>,
    pub hit: Option<BreakHit>,
    pub stage: Option<Stage>,
    /// Resuming from a rule or action breakpoint: the next check lets it pass.
    pub passing: bool,
}
