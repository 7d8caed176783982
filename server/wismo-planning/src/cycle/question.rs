//! When the rules do not know the next action: the question the session asks (the operation,
//! the state, why the rules failed), the last action's failure and the deviations the
//! classification found.

use super::*;

impl<A: ActionLevel> Session<A> {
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
    pub(super) fn question(&self) -> Question {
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
    pub(super) fn last_failure(&self) -> Option<Failure> {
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
