//! A scripted operator: answers instruction questions the way a reference rule base would.
//!
//! Teaching benchmarks need an operator who answers every question the same way, with the
//! offers of the instruction dialog: parameters relative to the operation's objects. The
//! oracle runs the reference rules (for the shipped worlds, all of `rules/handling/`) on the
//! question's operation and state, takes the action the `action` rules select and the
//! parameters the `parameter` rules compute, and states each parameter as the dialog would:
//! a position relative to `?g` or `?t`, an attribute of `?g` when it gives the same number, or
//! the number itself.

use std::sync::Arc;

use wismo_knowledge::{Diagnostic, Effect, Frames, RuleBase, RuleKind, Value, load};
use wismo_robot::{Operation, World};

use crate::cycle::engine_at;
use crate::frames::frames_from_world;
use crate::state::StateFact;
use crate::taught::{Chosen, Involved, ParamValue};

/// Attributes of the gripped object an answer names instead of their value.
const NAMED_ATTRIBUTES: &[&str] = &["grip_force_n"];

/// Answers questions from a reference rule base.
pub struct RuleOracle {
    world: Arc<World>,
    rules: RuleBase,
    frames: Frames,
}

/// Why an oracle could not be built.
#[derive(Debug, thiserror::Error)]
pub enum OracleError {
    /// The reference rules have errors.
    #[error("the reference rules do not load: {}", .0.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("; "))]
    Rules(Vec<Diagnostic>),
    /// The world's frames could not be built.
    #[error(transparent)]
    Frames(#[from] wismo_knowledge::FrameError),
}

impl RuleOracle {
    /// An oracle over the rule files `sources` (`(name, text)`).
    pub fn new(world: Arc<World>, sources: &[(String, String)]) -> Result<Self, OracleError> {
        let texts: Vec<(&str, &str)> = sources
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        let loaded = load(&texts);
        if !loaded.diagnostics.is_empty() {
            return Err(OracleError::Rules(loaded.diagnostics));
        }
        let frames = frames_from_world(&world)?;
        Ok(RuleOracle {
            world,
            rules: loaded.rules,
            frames,
        })
    }

    /// The answer to a question about `op` in `state`, or `None` when the reference rules know
    /// no action there either.
    pub fn answer(&self, op: &Operation, state: &[StateFact]) -> Option<Chosen> {
        let mut e = engine_at(&self.rules, &self.frames, op, state);
        let mut action = None;
        while let Ok(Some(f)) = e.fire_next_of(&[RuleKind::Action]) {
            if let Some(Effect::Action { action: a }) = f.effects.first() {
                action = Some(e.symbols().name(*a).to_owned());
                break;
            }
        }
        let action = action?;
        let t = e.sym(&action);
        e.set_state("action", "type", t);
        let mut params: Vec<(String, ParamValue)> = Vec::new();
        while let Ok(Some(f)) = e.fire_next_of(&[RuleKind::Parameter]) {
            for eff in &f.effects {
                let Effect::Param { name, value } = eff else {
                    continue;
                };
                let name = e.symbols().name(*name).to_owned();
                // The first rule to set a parameter decides it, as in the cycle.
                if params.iter().any(|(m, _)| *m == name) {
                    continue;
                }
                let param = match value {
                    Value::Pos(p) => ParamValue::Position {
                        kind: e.symbols().name(p.kind).to_owned(),
                        of: if e.symbols().name(p.object) == op.gripped {
                            Involved::Gripped
                        } else {
                            Involved::Target
                        },
                        offset_m: p.offset_m,
                    },
                    v => {
                        let x = v.as_f64()?;
                        self.named_attribute(op, x).unwrap_or(ParamValue::Number(x))
                    }
                };
                params.push((name, param));
            }
        }
        Some(Chosen { action, params })
    }

    /// `?g.<attribute>` when the gripped object's attribute has the value `x`.
    fn named_attribute(&self, op: &Operation, x: f64) -> Option<ParamValue> {
        let attributes = self.world.attributes_of(&op.gripped);
        NAMED_ATTRIBUTES
            .iter()
            .find_map(|a| match attributes.get(*a) {
                Some(wismo_robot::Value::Number(n)) if *n == x => Some(ParamValue::Attribute {
                    of: Involved::Gripped,
                    attribute: (*a).to_owned(),
                    factor: 1.0,
                }),
                _ => None,
            })
    }
}
