//! Asking and answering: the question put when the rules do not know the next action (with
//! the offers, the suggested step, the prediction and the warnings of a choice), the choice
//! executed, the outcome confirmed or corrected, a prediction followed, and undo.

use super::*;

/// A model value as a parameter relative to the operation's objects.
pub(super) fn generalise_param(v: &StateValue, op: &Operation) -> ParamValue {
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

/// What an action was meant to achieve, as state facts: a motion to a position puts the arm
/// there (a guarded one at the position it is offset from), a grip holds the gripped object,
/// opening and closing the jaws set their state; a screw changes the target's state (whatever
/// the classification made of it); a sensor function changes nothing.
pub(super) fn meant_by(chosen: &Chosen, op: &Operation, changes: &[StateFact]) -> Vec<StateFact> {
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

impl<A: ActionLevel> InstructionSession<A> {
    /// The elementary actions the operator may choose now, with parameters relative to the
    /// operation's objects (empty unless asking).
    pub fn offers(&self) -> Vec<Offer> {
        let TeachState::Cycle(Status::NeedsInstruction(q)) = &self.state else {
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
        let TeachState::Cycle(Status::NeedsInstruction(q)) = &self.state else {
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
        let TeachState::Cycle(Status::NeedsInstruction(q)) = &self.state else {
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
    pub(super) fn resolved_params(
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
            TeachState::Cycle(Status::NeedsInstruction(_)) => self.prediction.as_ref(),
            _ => None,
        }
    }

    // ----- control --------------------------------------------------------------------------

    /// Enters asking with the question and the prediction for it.
    pub(super) fn ask(&mut self, q: Question) {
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
        self.state = TeachState::Cycle(Status::NeedsInstruction(q));
    }

    /// Executes the operator's choice (asking → confirming).
    pub fn choose(&mut self, operator: &str, chosen: Chosen) -> Result<&Outcome, TeachError> {
        self.check(operator)?;
        let TeachState::Cycle(Status::NeedsInstruction(q)) = &self.state else {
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
        let TeachState::Cycle(Status::NeedsInstruction(q)) = &self.state else {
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
        self.state = TeachState::Cycle(Status::Paused);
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
        self.state = TeachState::Cycle(Status::Paused);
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
            TeachState::Cycle(Status::NeedsInstruction(_)) => {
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

    pub(super) fn reverse(&mut self, operator: &str, e: &ExecutedStep) {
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
}
