//! The sensor streams of [`DriverClient`]: `joint_state` (the arm's joints in our order, the
//! jaws), `wrench_stamped` and `wismo_detected_boxes` taken in as they come, keeping the
//! client's view of the arm and the table current.

use wismo_controller::{ControllerError, JointState};

use super::super::convert::{detected_boxes, joint_state, wrench};
use super::super::messages::DriverMessage;
use super::DriverClient;

impl DriverClient {
    /// Takes in a sensor message; anything else is answered as `Err` of the message back
    /// (`Ok(None)` when taken in).
    pub(super) fn absorb_sensor(
        &mut self,
        m: DriverMessage,
    ) -> Result<Option<DriverMessage>, ControllerError> {
        match &m {
            DriverMessage::JointState { .. } => {
                let Some(Ok(s)) = joint_state(&m) else {
                    return Err(self.fault("joint_state with a bad stamp".into()));
                };
                if s.names.len() != s.positions_rad.len()
                    || (!s.velocities_rad_s.is_empty() && s.velocities_rad_s.len() != s.names.len())
                {
                    return Err(self.fault(format!(
                        "joint_state with {} names, {} positions and {} velocities",
                        s.names.len(),
                        s.positions_rad.len(),
                        s.velocities_rad_s.len()
                    )));
                }
                if s.time_s < self.state.time_s {
                    return Err(self.fault(format!(
                        "out-of-order joint_state: stamped {:.6} s after one of {:.6} s",
                        s.time_s, self.state.time_s
                    )));
                }
                self.take_jaws(&s);
                self.state = self.in_our_order(&s)?;
                Ok(None)
            }
            DriverMessage::WrenchStamped { wrench: w, .. } => {
                self.wrench = wrench(w);
                Ok(None)
            }
            DriverMessage::WismoDetectedBoxes { .. } => {
                let scan = match detected_boxes(&m) {
                    Some(Ok(scan)) => scan,
                    Some(Err(e)) => return Err(self.fault(format!("wismo_detected_boxes: {e}"))),
                    None => return Ok(Some(m)),
                };
                if let Some(last) = &self.detection
                    && scan.time_s < last.time_s
                {
                    return Err(self.fault(format!(
                        "out-of-order wismo_detected_boxes: stamped {:.6} s after one of {:.6} s",
                        scan.time_s, last.time_s
                    )));
                }
                self.detection = Some(scan);
                self.detection_fresh = true;
                Ok(None)
            }
            DriverMessage::Error { message } => {
                let e = ControllerError::Fault(message.clone());
                Err(self.lose(e))
            }
            _ => Ok(Some(m)),
        }
    }

    /// The jaws' opening from a joint state that streams the jaw joints (a held object that
    /// slips out shows here, the jaws closing on nothing).
    pub(super) fn take_jaws(&mut self, s: &JointState) {
        if self.jaw_joints.is_empty() {
            return;
        }
        let mut width_m = 0.0;
        for jaw in &self.jaw_joints {
            match s.names.iter().position(|n| n == jaw) {
                Some(k) => width_m += s.positions_rad[k],
                None => return,
            }
        }
        if width_m.is_finite() {
            self.gripper.width_m = width_m.max(0.0);
        }
    }

    /// A joint state (of some of the joints, by name) merged into the current one, in the
    /// controller's order.
    pub(super) fn in_our_order(&mut self, s: &JointState) -> Result<JointState, ControllerError> {
        let n = self.joint_names.len();
        let mut out = JointState {
            time_s: s.time_s,
            names: self.joint_names.clone(),
            positions_rad: if self.state.positions_rad.len() == n {
                self.state.positions_rad.clone()
            } else {
                vec![0.0; n]
            },
            velocities_rad_s: vec![0.0; n],
        };
        for (k, name) in s.names.iter().enumerate() {
            // Joints the driver streams besides the arm's (jaws) are not ours to track.
            let Some(i) = self.joint_names.iter().position(|j| j == name) else {
                continue;
            };
            out.positions_rad[i] = s.positions_rad[k];
            out.velocities_rad_s[i] = s.velocities_rad_s.get(k).copied().unwrap_or(0.0);
        }
        if !out.positions_rad.iter().all(|x| x.is_finite()) {
            return Err(self.fault("joint_state with a value that is not finite".into()));
        }
        Ok(out)
    }
}
