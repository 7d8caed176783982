//! Resuming a session from its instruction log: the records replayed on a fresh cell in their
//! order, faults re-armed where they were armed, up to where the log ends.

use super::*;

impl<A: ActionLevel> InstructionSession<A> {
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
                    if matches!(s.state, TeachState::Cycle(Status::Paused | Status::Running)) {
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
                    if !matches!(
                        s.state,
                        TeachState::Cycle(Status::NeedsInstruction(_)) | TeachState::Confirming(_)
                    ) {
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
                    while matches!(s.state, TeachState::Cycle(Status::Running | Status::Paused))
                        && s.session.actions_executed() < *at_action
                    {
                        let done = s.session.actions_executed();
                        s.drive(true).map_err(at)?;
                        if s.session.actions_executed() == done
                            && s.state == TeachState::Cycle(Status::Paused)
                        {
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
    pub(super) fn drive_to_question(&mut self, operator: &str) -> Result<(), TeachError> {
        if matches!(
            self.state,
            TeachState::Cycle(Status::Running | Status::Paused)
        ) {
            self.run(operator)?;
        }
        Ok(())
    }
}
