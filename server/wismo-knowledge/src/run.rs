//! A simple runner: fires rules and performs working-memory effects until quiescence, `halt`
//! or the firing cap.

use std::collections::BTreeMap;

use crate::engine::{Effect, Engine, EngineError, Firing};

/// Why a run ended with an error.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RunError {
    /// The firing cap was reached: a runaway cycle. Names the rules that fired most in the
    /// last firings before the cap.
    #[error("firing cap of {cap} reached; rules involved: {}", format_rules(rules))]
    FiringCap {
        /// The cap.
        cap: usize,
        /// `(rule, firings among the last ones)`, most frequent first.
        rules: Vec<(String, usize)>,
    },
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
}

fn format_rules(rules: &[(String, usize)]) -> String {
    let v: Vec<String> = rules.iter().map(|(r, n)| format!("{r} ({n}×)")).collect();
    v.join(", ")
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunReport {
    /// Rules fired.
    pub fired: usize,
    /// True if a rule executed `halt`.
    pub halted: bool,
    /// The firings, if recording was asked for.
    pub firings: Vec<Firing>,
    /// Effects for the caller (`action`, `param`), in order.
    pub caller_effects: Vec<Effect>,
}

/// Options of [`run`].
#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    /// The most rules that may fire; one more is a runaway cycle.
    pub max_firings: usize,
    /// Keep every firing in the report (for explanations and tests).
    pub record: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            max_firings: 1_000_000,
            record: false,
        }
    }
}

/// Runs to quiescence: fires the top activation, performs its working-memory effects in order,
/// and repeats until the agenda is empty or a rule halts. `action` and `param` effects are
/// collected for the caller.
pub fn run(engine: &mut Engine, options: RunOptions) -> Result<RunReport, RunError> {
    let mut report = RunReport::default();
    let window = options.max_firings.clamp(1, 1000);
    let mut recent: std::collections::VecDeque<usize> =
        std::collections::VecDeque::with_capacity(window);
    loop {
        if report.fired >= options.max_firings {
            if engine.agenda_len() == 0 {
                break;
            }
            let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
            for r in &recent {
                *counts.entry(engine.rule_name(*r)).or_default() += 1;
            }
            let mut rules: Vec<(String, usize)> = counts
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect();
            rules.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
            return Err(RunError::FiringCap {
                cap: options.max_firings,
                rules,
            });
        }
        let Some(firing) = engine.fire_next()? else {
            break;
        };
        report.fired += 1;
        if recent.len() == window {
            recent.pop_front();
        }
        recent.push_back(firing.rule);
        let mut halt = false;
        for e in &firing.effects {
            match e {
                Effect::Halt => halt = true,
                Effect::Action { .. } | Effect::Param { .. } => {
                    report.caller_effects.push(e.clone())
                }
                _ => {
                    engine.apply(e)?;
                }
            }
        }
        if options.record {
            report.firings.push(firing);
        }
        if halt {
            report.halted = true;
            break;
        }
    }
    Ok(report)
}
