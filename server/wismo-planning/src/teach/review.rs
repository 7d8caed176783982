//! Reviewing and accepting: a finished demonstration generalised into a proposal at a class
//! level, checked against the rule base (conflict, redundancy, subsumption, merges), then
//! accepted into the learned library (or rejected).

use super::*;
use crate::predict::nearest_common_ancestor;

/// The class two rules equal but for a class test (of `a` in one, `b` in the other) merge at:
/// the nearest common ancestor of the two, unless it is the root of the hierarchy.
pub(super) fn merge_class(world: &World, a: &str, b: &str) -> Option<String> {
    let c = nearest_common_ancestor(world, a, b)?;
    let root = *world.ancestors(a).last()?;
    (c != root).then(|| c.to_owned())
}

/// The rule with the class test of `?<role>` replaced.
pub(super) fn lift_class(decl: &RuleDecl, role: &str, class: &str) -> RuleDecl {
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

impl<A: ActionLevel> InstructionSession<A> {
    /// At the goal of an operation: a proposal if the operator taught something in it.
    pub(super) fn finish_operation(&mut self) -> Option<Proposal> {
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

    pub(super) fn propose(&self, demo: Demonstration, level: ClassLevel, at: &str) -> Proposal {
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
    pub(super) fn active_library(&self) -> Library {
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

    pub(super) fn check_new(&self, rules: &[LearnedRule], followed: &[String]) -> Vec<Finding> {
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
        let common = |a: &str, b: &str| merge_class(world, a, b);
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

    pub(super) fn level_for(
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
        self.state = TeachState::Cycle(Status::Paused);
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
        self.state = TeachState::Cycle(Status::Paused);
        Ok(())
    }
}
