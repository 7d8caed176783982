//! Faults: deviations of the actual cell from the model — missing, displaced or slippery
//! objects, unmodelled obstacles — injected at once ([`Fault`]) or armed for the next action
//! they match ([`ArmedFault`]), checked when armed and reported when triggered.

use wismo_action::{Action, ArmedFault, FaultError, FaultKind, FaultState};
use wismo_robot::{Iso3, Vec3};

use super::{Body, SimController};
use crate::config::CellError;

/// A deviation injected into the simulated cell, for tests and demonstrations.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// The object is not there at all.
    MissingObject {
        /// The object.
        object: String,
    },
    /// The object slips out of any grip (its surface is slippery).
    Slip {
        /// The object.
        object: String,
    },
    /// An unmodelled box stands in the cell (the planner does not know it).
    UnexpectedObstacle {
        /// A name for it.
        name: String,
        /// Pose of the box centre.
        world_from_box: Iso3,
        /// Half extents, metres.
        half_extents_m: Vec3,
    },
    /// The object stands elsewhere than modelled.
    Displaced {
        /// The object.
        object: String,
        /// Offset from the modelled position, world frame, metres.
        offset_m: Vec3,
    },
}

impl SimController {
    /// Injects a fault into the actual cell (the planner's model is not told).
    pub fn inject(&mut self, fault: Fault) -> Result<(), CellError> {
        let find = |bodies: &[Body], name: &str| {
            bodies
                .iter()
                .position(|b| b.name == name)
                .ok_or_else(|| CellError::UnknownObject(name.into()))
        };
        match fault {
            Fault::MissingObject { object } => {
                let i = find(&self.bodies, &object)?;
                self.bodies.remove(i);
            }
            Fault::Slip { object } => {
                let i = find(&self.bodies, &object)?;
                self.bodies[i].slippery = true;
            }
            Fault::Displaced { object, offset_m } => {
                let i = find(&self.bodies, &object)?;
                let b = &mut self.bodies[i];
                b.world_from_object = Iso3::from_parts(
                    (b.world_from_object.translation.vector + offset_m).into(),
                    b.world_from_object.rotation,
                );
            }
            Fault::UnexpectedObstacle {
                name,
                world_from_box,
                half_extents_m,
            } => {
                let size_m = half_extents_m * 2.0;
                let world_from_object =
                    world_from_box * Iso3::translation(0.0, 0.0, -half_extents_m.z);
                self.bodies
                    .push(Body::unmodelled_box(name, world_from_object, size_m));
            }
        }
        Ok(())
    }

    /// Whether `action` approaches or grips body `i` (see [`FaultKind`]): a motion whose
    /// target lies above or at the body, or a grip with the body between the jaws.
    fn approaches(&self, action: &Action, i: usize) -> bool {
        let b = &self.bodies[i];
        if self.held.as_ref().is_some_and(|h| h.body == i) {
            return false;
        }
        match action {
            Action::GrossMotion { target } | Action::FineMotion { target, .. } => {
                let p = target.world_from_tool.translation.vector;
                let axis = b.world_from_object.translation.vector;
                (p.xy() - axis.xy()).norm() <= b.radius_m() + 0.05 && p.z >= axis.z
            }
            Action::Grip { .. } | Action::CloseGripper => self.body_between_jaws() == Some(i),
            _ => false,
        }
    }

    /// Lets the armed faults that `action` matches take effect, in arming order.
    pub(super) fn trigger_armed(&mut self, action: &Action) {
        for k in 0..self.armed.len() {
            if self.armed[k].state != FaultState::Armed {
                continue;
            }
            let fault = self.armed[k].fault.clone();
            let body = self.bodies.iter().position(|b| b.name == fault.object);
            let matches = match (&fault.kind, body) {
                (FaultKind::Obstacle { .. }, _) => matches!(action, Action::GrossMotion { .. }),
                // A slip shows at a grip; one slip per grip.
                (FaultKind::Slip, Some(i)) => {
                    !self.slip_now
                        && matches!(action, Action::Grip { .. } | Action::CloseGripper)
                        && self.approaches(action, i)
                }
                (_, Some(i)) => self.approaches(action, i),
                (_, None) => false,
            };
            if !matches {
                continue;
            }
            let injected = match fault.kind {
                FaultKind::Missing => self.inject(Fault::MissingObject {
                    object: fault.object,
                }),
                FaultKind::Slip => {
                    self.slip_now = true;
                    Ok(())
                }
                FaultKind::Displaced { offset_m } => self.inject(Fault::Displaced {
                    object: fault.object,
                    offset_m,
                }),
                FaultKind::Obstacle { centre_m, size_m } => {
                    self.inject(Fault::UnexpectedObstacle {
                        name: fault.object,
                        world_from_box: Iso3::translation(centre_m.x, centre_m.y, centre_m.z),
                        half_extents_m: size_m * 0.5,
                    })
                }
            };
            // The object was checked when the fault was armed and only a fault removes
            // bodies, so injecting cannot fail; if it did, the fault stays armed.
            if injected.is_ok() {
                self.armed[k].state = FaultState::Triggered {
                    time_s: self.time_s,
                    action: action.kind(),
                };
            }
        }
    }

    /// Checks an armed fault against the cell as it is now.
    pub(super) fn check_fault(&self, fault: &ArmedFault) -> Result<(), FaultError> {
        let invalid = |field: &'static str, reason: &str| FaultError::Invalid {
            field,
            reason: reason.to_owned(),
        };
        let exists = self
            .bodies
            .iter()
            .chain(&self.user)
            .any(|b| b.name == fault.object);
        match &fault.kind {
            FaultKind::Obstacle { centre_m, size_m } => {
                if fault.object.is_empty() {
                    return Err(invalid("object", "the obstacle needs a name"));
                }
                let pending = self.armed.iter().any(|r| {
                    r.state == FaultState::Armed
                        && matches!(r.fault.kind, FaultKind::Obstacle { .. })
                        && r.fault.object == fault.object
                });
                if exists || pending {
                    return Err(invalid(
                        "object",
                        &format!("there is already a body named `{}`", fault.object),
                    ));
                }
                if !size_m
                    .iter()
                    .all(|x| x.is_finite() && *x > 0.0 && *x <= 2.0)
                {
                    return Err(invalid(
                        "size_m",
                        &format!(
                            "the box's edges must be more than 0 mm and at most 2000 mm; you \
                             entered {}",
                            mm_text(size_m.as_slice())
                        ),
                    ));
                }
                if !centre_m.iter().all(|x| x.is_finite() && x.abs() <= 10.0) {
                    return Err(invalid(
                        "position_m",
                        &format!(
                            "the box's centre must lie within 10 000 mm of the robot's base \
                             along each axis; you entered {}",
                            mm_text(centre_m.coords.as_slice())
                        ),
                    ));
                }
                Ok(())
            }
            kind => {
                let Some(i) = self.bodies.iter().position(|b| b.name == fault.object) else {
                    return Err(FaultError::UnknownObject(fault.object.clone()));
                };
                if self.held.as_ref().is_some_and(|h| h.body == i) {
                    return Err(invalid("object", "the object is in the gripper"));
                }
                if let FaultKind::Displaced { offset_m } = kind {
                    if !offset_m.iter().all(|x| x.is_finite()) || offset_m.norm() > 0.5 {
                        return Err(invalid(
                            "offset_m",
                            &format!(
                                "the displacement must be at most 500 mm long; you entered \
                                 {}, {:.0} mm long",
                                mm_text(offset_m.as_slice()),
                                offset_m.norm() * 1000.0
                            ),
                        ));
                    }
                    if offset_m.norm() == 0.0 {
                        return Err(invalid("offset_m", "a zero offset displaces nothing"));
                    }
                }
                Ok(())
            }
        }
    }
}

/// Lengths in metres as a person reads them: `(0, 0, 5000) mm`.
fn mm_text(xs: &[f64]) -> String {
    let parts: Vec<String> = xs
        .iter()
        .map(|x| {
            if x.is_finite() {
                format!("{:.0}", x * 1000.0)
            } else {
                "not a number".to_owned()
            }
        })
        .collect();
    format!("({}) mm", parts.join(", "))
}
