//! One step of the cycle, in its stages: the selection, parameter, classification and update
//! phases fired in turn, the action built from the rules' parameters (positions resolved
//! through the world model, tool corrections applied) and started, its outcome finished, and
//! the operation's goal checked. `debug` may pause a step between stages.

use super::*;

#[derive(Default)]
pub(super) struct PhaseResult {
    action: Option<(String, String)>,
    params: Vec<(String, Value)>,
}

impl<A: ActionLevel> Session<A> {
    pub(super) fn step_action(&mut self) {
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
    pub(super) fn begin_step(&mut self) -> Option<Stage> {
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
    pub(super) fn continue_step(&mut self, mut stage: Stage) {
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
    pub(super) fn act(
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
    pub(super) fn start_action(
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
    pub(super) fn finish_action(&mut self, p: Pending) {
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
    pub(super) fn changes_since(&self, first_event: usize) -> Vec<StateFact> {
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

    /// Fires the rules of a phase until none is left (or, with `first_action`, until the
    /// first `action` effect), performing state updates and collecting parameters in
    /// `progress`. `Ok(false)`: a rule breakpoint paused the session before a firing; the
    /// phase continues from `progress`.
    pub(super) fn fire_phase(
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
    pub(super) fn build_action(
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
    pub(super) fn apply_tool_correction(
        &self,
        mut t: Target,
        tool: &Value,
    ) -> Result<Target, String> {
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
    pub(super) fn resolve_target(&self, v: &Value) -> Result<Target, String> {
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
    pub(super) fn irrelevant_substrategy_rules(&self, op: &Operation) -> BTreeSet<usize> {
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
    pub(super) fn goal_holds(&self) -> bool {
        let op = &self.plan[self.index];
        self.operators[self.index]
            .goal
            .iter()
            .all(|g| self.goal_condition_holds(op, g))
    }

    pub(super) fn goal_condition_holds(&self, op: &Operation, g: &Goal) -> bool {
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
}
