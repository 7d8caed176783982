//! Acting and perceiving: an action executed on the action level and reported, the sensor
//! batch turned into sensor facts, and the poses of moved and located objects tracked.

use super::*;

impl<A: ActionLevel> Session<A> {
    /// Keeps the geometric model of moved objects: a grip fixes the object in the tool frame, a
    /// release leaves it where the tool put it.
    pub(super) fn track_poses(&mut self, b: &SensorBatch) {
        match (&self.held, &b.holding) {
            (None, Some(name)) => {
                let modelled = self.pose_of(name);
                self.held = Some((name.clone(), b.world_from_tool.inverse() * modelled));
            }
            (Some((name, tool_from_object)), None) => {
                let pose = b.world_from_tool * tool_from_object;
                // Objects stand upright: keep the yaw only.
                let yaw = pose.rotation.euler_angles().2;
                let upright = Iso3::from_parts(pose.translation, wismo_robot::math::rot_z(yaw));
                self.poses.insert(name.clone(), upright);
                self.held = None;
            }
            _ => {}
        }
    }

    /// The model's current pose of an object.
    pub(super) fn pose_of(&self, name: &str) -> Iso3 {
        self.poses
            .get(name)
            .copied()
            .or_else(|| self.world.object(name).map(|o| o.world_from_object))
            .unwrap_or_else(Iso3::identity)
    }

    /// Sends an action to the action level and reports it: the `ActionExecuted` event, an
    /// `ActionFailed` event when it failed, faults that took effect, and the run report.
    pub(super) fn execute_reported(&mut self, action: &Action, chosen_by: ChosenBy) -> SensorBatch {
        let batch = self.cell.execute(action);
        self.track_poses(&batch);
        for f in self.cell.faults() {
            if matches!(f.state, FaultState::Triggered { .. }) && !self.triggered.contains(&f.id) {
                self.triggered.push(f.id);
                self.events.push(Event::FaultTriggered(f));
            }
        }
        self.events.push(Event::ActionExecuted {
            batch: Box::new(batch.clone()),
        });
        if let Some(failure) = &batch.failure {
            self.events.push(Event::ActionFailed {
                action: action.clone(),
                failure: failure.clone(),
            });
        }
        self.report.push(ReportEntry {
            operation: self.index,
            action: action.clone(),
            chosen_by,
            state: batch.state.name(),
            failure: batch.failure.clone(),
        });
        batch
    }

    /// After a locate: the object whose position was searched about is where the sensor found
    /// it (the model's pose of it is replaced); returns its name, or `None` if nothing was
    /// found (or the action was not a locate).
    pub(super) fn track_located(
        &mut self,
        action: &Action,
        params: &[(String, Value)],
        batch: &SensorBatch,
    ) -> Option<String> {
        let Action::Locate { .. } = action else {
            return None;
        };
        let found = batch.located.as_ref()?;
        let Some((_, Value::Pos(p))) = params.iter().find(|(n, _)| n == "target") else {
            return None;
        };
        let object = self.engine.symbols().name(p.object).to_owned();
        self.poses.insert(object.clone(), found.world_from_object);
        // Found where it was classified missing: it is at its place again, displaced.
        let missing = self
            .engine
            .state(&object, "location")
            .is_some_and(|v| text(&self.engine, v) == "missing");
        if let Some(was) = missing.then(|| self.missing_from.remove(&object)).flatten() {
            let v = self.engine_value_of(&was);
            self.engine.set_state(&object, "location", v);
            self.events.push(Event::StateChanged {
                subject: object.clone(),
                attribute: "location".to_owned(),
                value: was.to_string(),
            });
        }
        Some(object)
    }

    /// Puts the sensor batch into working memory as `sensor` facts (`located` names the object
    /// a locate found, see [`Session::track_located`]).
    pub(super) fn sense(&mut self, b: &SensorBatch, located: Option<&str>) {
        let sym = |e: &mut Engine, s: &str| e.sym(s);
        let yes_no = |e: &mut Engine, b: bool| e.sym(if b { "yes" } else { "no" });
        let readings = vec![
            ("action_state", sym(&mut self.engine, b.state.name())),
            ("force_n", Value::Float(b.force_n.norm())),
            ("force_z_n", Value::Float(b.force_n.z)),
            ("torque_z_nm", Value::Float(b.torque_nm.z)),
            ("gripper_width_m", Value::Float(b.gripper_width_m)),
            ("grip_force_n", Value::Float(b.grip_force_n)),
            ("object_present", yes_no(&mut self.engine, b.object_present)),
            ("slip", yes_no(&mut self.engine, b.slip)),
            (
                "contact_with",
                match &b.state {
                    ActionState::StoppedOnContact { with: Some(w), .. } => sym(&mut self.engine, w),
                    _ => sym(&mut self.engine, "none"),
                },
            ),
            (
                "located_object",
                sym(&mut self.engine, located.unwrap_or("none")),
            ),
            (
                "located_distance_m",
                Value::Float(b.located.as_ref().map_or(0.0, |l| l.distance_m)),
            ),
        ];
        let readings: Vec<(&str, Value)> = readings.into_iter().collect();
        self.engine.set_sensors(&readings);
        let state = self.engine.sym(b.state.name());
        self.engine.set_state("action", "state", state);
    }

    /// Executes an action the operator chose (phases 3 and 4 of the cycle) in the current
    /// operation. On success the session is running again.
    pub(crate) fn execute_taught(
        &mut self,
        operator: &str,
        action_type: &str,
        params: &[(String, StateValue)],
    ) -> Result<(), String> {
        let params: Vec<(String, Value)> = params
            .iter()
            .map(|(n, v)| (n.clone(), self.engine_value_of(v)))
            .collect();
        self.status = Status::Running;
        self.act(
            action_type,
            &params,
            ChosenBy::Operator(operator.to_owned()),
        )
    }

    /// Executes an elementary action outside the rules (the reverse motion of an undo); the
    /// symbolic state is not touched.
    pub(crate) fn execute_raw(&mut self, operator: &str, action: &Action) -> SensorBatch {
        self.events.push(Event::ActionSelected {
            action: action.clone(),
            rule: "undo".to_owned(),
        });
        self.execute_reported(action, ChosenBy::Undo(operator.to_owned()))
    }
}
