//! Before an answer runs: the action an operator chose, checked against the model (the
//! symbolic state, the S&P level's poses of the objects, and what the action level foresees
//! of the motion on its model). Nothing moves and nothing changes.

use wismo_action::{Action, ActionLevel};
use wismo_knowledge::Value;
use wismo_robot::Iso3;

use super::Session;
use crate::state::StateValue;
use crate::warning::{Warning, WarningKind};

/// A motion whose target lies this close to the tool (and turned less than
/// [`SAME_TURN_RAD`]) does not move the arm.
const SAME_PLACE_M: f64 = 0.001;
/// See [`SAME_PLACE_M`].
const SAME_TURN_RAD: f64 = 0.5_f64 * std::f64::consts::PI / 180.0;
/// A grip closes the jaws on an object whose grip position lies within this of the tool
/// point; farther, nothing is between the jaws.
const GRIP_REACH_M: f64 = 0.02;

impl<A: ActionLevel> Session<A> {
    /// What speaks against executing `action_type` with `params` now, checked on the model:
    /// a motion to where the tool stands, a grip with no object's grip position at the tool
    /// (or with an object held already), opening an open gripper that holds nothing, and an
    /// unguarded fine motion the action level foresees in contact ([`ActionLevel::foresee`]).
    /// An action that does not build is an error in words.
    pub(crate) fn foresee(
        &mut self,
        action_type: &str,
        params: &[(String, StateValue)],
    ) -> Result<Vec<Warning>, String> {
        let params: Vec<(String, Value)> = params
            .iter()
            .map(|(n, v)| (n.clone(), self.engine_value_of(v)))
            .collect();
        let action = self.build_action(action_type, &params)?;
        let tool = self.cell.sense().world_from_tool;
        let mut out = Vec::new();
        match &action {
            Action::GrossMotion { target } | Action::FineMotion { target, .. } => {
                let to = target.world_from_tool;
                let d = (to.translation.vector - tool.translation.vector).norm();
                if d <= SAME_PLACE_M && tool.rotation.angle_to(&to.rotation) <= SAME_TURN_RAD {
                    out.push(Warning::new(
                        WarningKind::AlreadyThere,
                        format!(
                            "the arm is already at {}: the {} would not move it",
                            target.name,
                            action_type.replace('_', " ")
                        ),
                    ));
                }
            }
            Action::Grip { .. } => match &self.held {
                Some((held, _)) => out.push(Warning::new(
                    WarningKind::AlreadyHolding,
                    format!("the gripper already holds {held}: open it before gripping again"),
                )),
                None => out.extend(self.nothing_to_grip(&tool)),
            },
            Action::OpenGripper => {
                let open = self.engine.state("gripper", "state").is_some_and(
                    |v| matches!(self.state_value(v), StateValue::Sym(s) if s == "open"),
                );
                if open && self.held.is_none() {
                    out.push(Warning::new(
                        WarningKind::AlreadyOpen,
                        "the gripper is already open and holds nothing: opening it changes nothing",
                    ));
                }
            }
            _ => {}
        }
        if let Some(f) = self.cell.foresee(&action) {
            out.push(Warning::new(WarningKind::Collision, f.reason));
        }
        Ok(out)
    }

    /// A warning unless some object the arm may take (not fixed, not held) has its grip
    /// position at the tool, in the model's poses: where nothing is, and the nearest grip
    /// position with its distance.
    fn nothing_to_grip(&self, tool: &Iso3) -> Option<Warning> {
        let mut nearest: Option<(String, f64)> = None;
        for o in self.world.objects() {
            if o.fixed || self.held.as_ref().is_some_and(|(h, _)| *h == o.name) {
                continue;
            }
            let Ok(grip) = self
                .world
                .resolve_with(&o.name, "grip", |n| self.poses.get(n).copied())
            else {
                continue;
            };
            let d = (grip.translation.vector - tool.translation.vector).norm();
            if nearest.as_ref().is_none_or(|(_, best)| d < *best) {
                nearest = Some((o.name.clone(), d));
            }
        }
        if nearest.as_ref().is_some_and(|(_, d)| *d <= GRIP_REACH_M) {
            return None;
        }
        let at = self
            .engine
            .state("robot", "at")
            .map(|v| self.state_value(v).to_string())
            .unwrap_or_else(|| "where it stands".to_owned());
        let message = match nearest {
            Some((name, d)) => format!(
                "nothing can be gripped at {at}: no object's grip position is at the tool (the \
                 nearest, grip({name}), is {:.0} mm away)",
                d * 1000.0
            ),
            None => format!("nothing can be gripped at {at}: no object here has a grip position"),
        };
        Some(Warning::new(WarningKind::NothingToGrip, message))
    }
}
