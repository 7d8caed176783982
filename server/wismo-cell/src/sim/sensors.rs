//! The simulated cell's own sensors and devices beside the robot controller
//! ([`Peripherals`]): what it touches and holds (a simulator knows every body by name), where
//! a released body came to rest, the locate sensor, the radar surveying the table, the
//! screwdriver's motor, and the faults armed for the next matching action.

use wismo_action::{
    Action, ActionState, ArmedFault, FaultError, FaultRecord, FaultState, Located, RadarBox,
    RadarReport, Target,
};
use wismo_robot::Iso3;

use super::SimController;
use crate::level::{Perception, Peripherals};

impl Peripherals for SimController {
    fn perceive(&self) -> Option<Perception> {
        let touching = self.deepest_contact(&self.q, self.width_m).map(|t| t.0);
        let holding = self.holding().map(str::to_owned);
        Some(Perception {
            touching,
            object_present: holding.is_some() || self.body_between_jaws().is_some(),
            holding,
        })
    }

    fn body_pose(&self, name: &str) -> Option<Iso3> {
        self.bodies
            .iter()
            .chain(&self.user)
            .find(|b| b.name == name)
            .map(|b| self.body_pose_of(b))
    }

    fn locate(&self, around: &Target, radius_m: f64) -> Option<Option<Located>> {
        Some(self.locate_body(around, radius_m))
    }

    fn radar_scan(&mut self) -> Option<RadarReport> {
        if !self.radar.as_ref()?.due(self.time_s) {
            return None;
        }
        let seen: Vec<(String, RadarBox)> = self
            .bodies
            .iter()
            .chain(&self.user)
            .filter(|b| !b.modelled)
            .map(|b| {
                let (pose, shape) = b.parry();
                let aabb = shape.compute_aabb(&pose);
                (
                    b.name.clone(),
                    RadarBox {
                        min_m: aabb.mins,
                        max_m: aabb.maxs,
                    },
                )
            })
            .collect();
        let time_s = self.time_s;
        Some(self.radar.as_mut()?.scan(time_s, &seen))
    }

    fn screw(&mut self, turns: f64, max_torque_nm: f64) -> Option<(ActionState, f64)> {
        self.begin_command();
        Some(SimController::screw(self, turns, max_torque_nm))
    }

    fn action_starts(&mut self, action: &Action) {
        self.trigger_armed(action);
        self.apply_due();
    }

    fn action_ends(&mut self) {
        self.slip_now = false;
    }

    fn arm_fault(&mut self, fault: ArmedFault) -> Result<u64, FaultError> {
        self.check_fault(&fault)?;
        let id = self.armed.len() as u64 + 1;
        self.armed.push(FaultRecord {
            id,
            fault,
            state: FaultState::Armed,
        });
        Ok(id)
    }

    fn faults(&self) -> Vec<FaultRecord> {
        self.armed.clone()
    }
}

impl SimController {
    /// The movable, not held body whose axis is nearest the target's tool point horizontally,
    /// within `radius_m`.
    fn locate_body(&self, around: &Target, radius_m: f64) -> Option<Located> {
        let at = around.world_from_tool.translation.vector.xy();
        let held = self.held.as_ref().map(|h| h.body);
        self.bodies
            .iter()
            .enumerate()
            .filter(|(i, b)| b.movable && Some(*i) != held)
            .map(|(_, b)| (b, (b.world_from_object.translation.vector.xy() - at).norm()))
            .filter(|(_, d)| d.is_finite() && *d <= radius_m)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(b, d)| Located {
                object: Some(b.name.clone()),
                world_from_object: b.world_from_object,
                distance_m: d,
            })
    }
}
