//! Planning in a scene: tool, wrist and gross-motion queries on a kinematic branch (the
//! coarse grid first, the finer one where it fails), the switch between branches, the turn
//! of J4/J6 to the start, and the exact check of a planned trajectory.

use super::*;

impl Scene {
    /// Plans a gross motion between two tool poses (hand pointing down, any yaw) on the
    /// primary branch, with the scene's own planner scratch.
    pub fn plan_tool(
        &mut self,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<MotionPlan, SceneError> {
        self.with_own_planner(|scene, planner| scene.plan_tool_with(planner, from, to, kind))
    }

    /// Plans a gross motion between two tool poses on one branch, with the scene's own planner
    /// scratch.
    pub fn plan_tool_on(
        &mut self,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
        branch: KinematicState,
    ) -> Result<MotionPlan, SceneError> {
        self.with_own_planner(|scene, planner| {
            scene.plan_tool_on_with(planner, from, to, kind, branch)
        })
    }

    /// Plans a gross motion between two wrist-centre positions (world frame) on `opts.branch`,
    /// with the scene's own planner scratch.
    pub fn plan_wrist(
        &mut self,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        self.with_own_planner(|scene, planner| scene.plan_wrist_with(planner, from, to, kind, opts))
    }

    /// Plans a gross motion from `q_from` to the tool pose `to`, changing branch where needed
    /// ([`Scene::plan_gross_with`]), with the scene's own planner scratch.
    pub fn plan_gross(
        &mut self,
        q_from: &Joints,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<GrossPlan, SceneError> {
        self.with_own_planner(|scene, planner| scene.plan_gross_with(planner, q_from, to, kind))
    }

    /// Runs `f` with the scene's own planner scratch lent out (so `f` reads the scene only).
    pub(super) fn with_own_planner<T>(&mut self, f: impl FnOnce(&Self, &mut Planner) -> T) -> T {
        let mut planner = std::mem::take(&mut self.planner);
        let out = f(self, &mut planner);
        self.planner = planner;
        out
    }

    /// [`Scene::plan_tool`] reading the scene only, with the caller's planner scratch (one per
    /// thread or request), so one shared scene serves concurrent planners.
    pub fn plan_tool_with(
        &self,
        planner: &mut Planner,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<MotionPlan, SceneError> {
        let branch = self.spaces[0].arm.branch;
        self.plan_tool_on_with(planner, from, to, kind, branch)
    }

    /// [`Scene::plan_tool_on`] reading the scene only, with the caller's planner scratch.
    pub fn plan_tool_on_with(
        &self,
        planner: &mut Planner,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
        branch: KinematicState,
    ) -> Result<MotionPlan, SceneError> {
        let wa = self.robot.wrist_for_tool(from);
        let wb = self.robot.wrist_for_tool(to);
        let opts = MotionOptions {
            yaw_offset_rad: (yaw_offset(from, &wa), yaw_offset(to, &wb)),
            branch,
            ..MotionOptions::default()
        };
        self.plan_wrist_with(planner, &wa, &wb, kind, &opts)
    }

    /// [`Scene::plan_wrist`] reading the scene only, with the caller's planner scratch.
    ///
    /// Refuses only what is infeasible: an end whose cell is forbidden but which is exactly free
    /// is left (or entered) by an exactly checked motion of at most [`crate::MAX_END_MOTION_M`]
    /// ([`MotionPlan::escape`],
    /// [`MotionPlan::approach`]); when the requested planner finds nothing, the optimal planner
    /// tries the same grid, then a grid of half the cell size ([`MotionPlan::attempts`] says
    /// why each failed); the error says what closed the way ([`SceneError::Refused`]) or which
    /// end is exactly in collision or out of reach.
    pub fn plan_wrist_with(
        &self,
        planner: &mut Planner,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        self.plan_wrist_complete(planner, from, to, kind, opts, true)
    }

    /// The index of `branch`'s space, or the error that the scene does not serve it.
    pub(crate) fn branch_index(&self, branch: KinematicState) -> Result<usize, SceneError> {
        self.spaces
            .iter()
            .position(|s| s.arm.branch == branch)
            .ok_or(SceneError::BranchNotServed { branch })
    }

    /// The arm model and map of the branch at `index`.
    pub(crate) fn space_at(&self, index: usize) -> (&ArmModel, &CSpaceMap) {
        let s = &self.spaces[index];
        (&s.arm, &s.map)
    }

    /// The finer grid of `branch`, on which the planner falls back when the branch's own grid
    /// is closed, if the branch is served.
    pub fn fine_grid_of(&self, branch: KinematicState) -> Option<GridSpec> {
        self.map_of(branch).map(|m| m.table().finer_spec())
    }

    /// The map of `branch`'s finer grid with the scene's obstacles (what a fallback plans on),
    /// for checking a plan whose [`MotionPlan::grid`] is the finer one; `None` if the branch
    /// is not served.
    pub fn finer_map_of(&self, branch: KinematicState) -> Option<Result<CSpaceMap, SceneError>> {
        let index = self.spaces.iter().position(|s| s.arm.branch == branch)?;
        Some(self.finer_map_at(index).map(|m| (*m).clone()))
    }

    /// Loads (or builds and caches) the finer grids' tables of every branch now, rather than
    /// at the first fallback; returns whether all were loaded from the cache and the seconds
    /// it took.
    pub fn prepare_fine_grids(&self, progress: bool) -> Result<(bool, f64), SceneError> {
        let t = Instant::now();
        let mut loaded = true;
        for s in &self.spaces {
            let (_, how) = self.fine.table(&s.arm, s.map.table(), progress)?;
            loaded &= how.is_none_or(|(l, _)| l);
        }
        Ok((loaded, t.elapsed().as_secs_f64()))
    }

    /// Plans a gross motion from the arm's configuration `q_from` to the tool pose `to`,
    /// changing branch where the start's branch cannot get there.
    ///
    /// The start's branch is tried first. Otherwise each other served branch (in order of
    /// preference) that reaches the goal is tried, changing branch at the start, else at a
    /// wrist position free on both branches (nearest the start first): a joint-space motion
    /// checked against the exact geometry ([`check_free_motion`]), with c-space paths before
    /// and after it. The error is the start branch's own if nothing works. Reads the scene
    /// only, with the caller's planner scratch.
    pub fn plan_gross_with(
        &self,
        planner: &mut Planner,
        q_from: &Joints,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<GrossPlan, SceneError> {
        let from = self.robot.tool_pose(q_from);
        let start_branch = kinematic_state(&self.robot, q_from);
        // The start's branch first; its plan is returned as planned (the exact report rides
        // along for the caller), and only a failure to plan tries another branch.
        let first_error = if self.space(start_branch).is_some() {
            match self.plan_from_configuration(planner, q_from, &from, to, kind, start_branch) {
                Ok(p) => {
                    return Ok(GrossPlan {
                        segments: vec![GrossSegment::Path(p)],
                    });
                }
                Err(e) => e,
            }
        } else {
            SceneError::BranchNotServed {
                branch: start_branch,
            }
        };
        // An arm in collision where it stands cannot move at all.
        if matches!(
            first_error,
            SceneError::InCollision {
                end: End::Start,
                ..
            }
        ) {
            return Err(first_error);
        }
        let start_stuck = matches!(
            first_error,
            SceneError::NoEscape {
                end: End::Start,
                ..
            }
        );
        let wb = self.robot.wrist_for_tool(to);
        let yaw_to = yaw_offset(to, &wb);
        for target in self.branches() {
            if target == start_branch || self.why_forbidden_on(&wb, target).is_some() {
                continue;
            }
            for (i, w_switch) in self
                .switch_candidates(&from, start_branch, target)
                .into_iter()
                .enumerate()
            {
                // A start that cannot be left on its own branch can still change branch where
                // it is (the first candidate), but not move elsewhere first.
                if i > 0 && start_stuck {
                    break;
                }
                if let Some(plan) = self.try_switch(
                    planner,
                    q_from,
                    &from,
                    start_branch,
                    target,
                    &w_switch,
                    to,
                    yaw_to,
                    kind,
                ) {
                    return Ok(plan);
                }
            }
        }
        Err(first_error)
    }

    /// Plans from the arm's configuration `q_from` (tool pose `from`) on its own branch so that
    /// the trajectory starts exactly there: the hand's yaw offset is taken modulo a half turn
    /// (the jaws are symmetric, and J6 stays away from its limits), unless that puts J6 half a
    /// turn from where it is; then the actual offset is used.
    pub(super) fn plan_from_configuration(
        &self,
        planner: &mut Planner,
        q_from: &Joints,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
        branch: KinematicState,
    ) -> Result<MotionPlan, SceneError> {
        let wa = self.robot.wrist_for_tool(from);
        let wb = self.robot.wrist_for_tool(to);
        let reduced = yaw_offset(from, &wa);
        let actual =
            wismo_robot::math::wrap_angle(wismo_robot::math::hand_yaw(from) - wa.y.atan2(wa.x));
        let starts_at_q = |p: &MotionPlan| {
            p.trajectory
                .q_rad
                .first()
                .is_some_and(|q| (0..6).all(|j| (q[j] - q_from[j]).abs() < 1e-6))
        };
        let mut first: Option<Result<MotionPlan, SceneError>> = None;
        let offsets = if (reduced - actual).abs() < 1e-9 {
            vec![reduced]
        } else {
            vec![reduced, actual]
        };
        for start_yaw in offsets {
            let opts = MotionOptions {
                yaw_offset_rad: (start_yaw, yaw_offset(to, &wb)),
                branch,
                ..MotionOptions::default()
            };
            match self.plan_wrist_with(planner, &wa, &wb, kind, &opts) {
                Ok(p) if starts_at_q(&p) => return Ok(p),
                // A plan that starts elsewhere: the other offset may start where the arm is;
                // if it cannot, this plan is the answer (as before the offsets were tried).
                Ok(p) => {
                    if first.is_none() {
                        first = Some(Ok(p));
                    }
                }
                // A refusal is the same for both offsets (the ends and the grid do not depend
                // on the hand's yaw); after a plan that starts elsewhere, that plan stands.
                Err(e) => {
                    return match first {
                        Some(Ok(p)) => Ok(self.turned_to_start(q_from, p)),
                        _ => Err(e),
                    };
                }
            }
        }
        match first {
            Some(Ok(p)) => Ok(self.turned_to_start(q_from, p)),
            _ => Err(SceneError::BranchNotServed { branch }),
        }
    }

    /// A plan whose first configuration has the hand a half turn from the arm's (the gripper
    /// is symmetric, so the plan took the other yaw) begins with the hand turned in place: a
    /// joint motion from `q_from`, exactly checked; if that turn is not free, the plan is
    /// returned as it is (its first configuration says where it starts).
    pub(super) fn turned_to_start(&self, q_from: &Joints, mut plan: MotionPlan) -> MotionPlan {
        let Some(q0) = plan.trajectory.q_rad.first().copied() else {
            return plan;
        };
        let turn = joint_motion(&self.robot, q_from, &q0, 0.02);
        let report = check_free_motion(
            &self.robot,
            self.gripper_width_m,
            self.exact_obstacles(),
            self.arm().floor_z_m,
            &turn,
            0.01,
        );
        if !report.is_free() {
            return plan;
        }
        let Ok(trajectory) = crate::motion::concat(vec![turn, plan.trajectory.clone()]) else {
            return plan;
        };
        plan.exact = exact_check(
            &self.robot,
            self.gripper_width_m,
            self.exact_obstacles(),
            &trajectory,
            0.02,
        );
        plan.trajectory = trajectory;
        plan
    }

    /// Wrist positions at which to change from `a` to `b`: the start, then cells free on both
    /// branches by increasing distance from the start (at most a few dozen).
    pub(super) fn switch_candidates(
        &self,
        from: &Iso3,
        a: KinematicState,
        b: KinematicState,
    ) -> Vec<Point3> {
        let start = self.robot.wrist_for_tool(from);
        let mut out = vec![start];
        let (Some(ma), Some(mb)) = (self.map_of(a), self.map_of(b)) else {
            return out;
        };
        let spec = *ma.table().spec();
        if spec != *mb.table().spec() {
            return out;
        }
        let mut free: Vec<(f64, Point3)> = Vec::new();
        // A coarse lattice of cells (every other index) keeps the search short.
        for z in (0..spec.n_z).step_by(2) {
            for r in (0..spec.n_r).step_by(2) {
                for phi in (0..spec.n_phi).step_by(usize::from((spec.n_phi / 36).max(1))) {
                    let c = CCell { r, phi, z };
                    if ma.explain(c).is_none() && mb.explain(c).is_none() {
                        let p = spec.centre(c).to_xyz();
                        let p = Point3::new(p[0], p[1], p[2]);
                        free.push(((p - start).norm(), p));
                    }
                }
            }
        }
        free.sort_by(|x, y| x.0.total_cmp(&y.0));
        out.extend(free.into_iter().take(24).map(|(_, p)| p));
        out
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn try_switch(
        &self,
        planner: &mut Planner,
        q_from: &Joints,
        from: &Iso3,
        a: KinematicState,
        b: KinematicState,
        w_switch: &Point3,
        to: &Iso3,
        yaw_to: f64,
        kind: PlannerKind,
    ) -> Option<GrossPlan> {
        let mut segments = Vec::new();
        let start_wrist = self.robot.wrist_for_tool(from);
        let at_start = (w_switch - start_wrist).norm() < 1e-9;
        // The hand keeps the start's yaw offset through the change.
        let yaw_from = yaw_offset(from, &start_wrist);
        let q_a = if at_start {
            *q_from
        } else {
            let opts = MotionOptions {
                yaw_offset_rad: (yaw_from, yaw_from),
                branch: a,
                ..MotionOptions::default()
            };
            // The branch's own grid only (`thorough` off): a change of branch tries many
            // candidate motions, over which the finer grid's and the lattice search's cost would
            // multiply.
            let p = self
                .plan_wrist_complete(planner, &start_wrist, w_switch, kind, &opts, false)
                .ok()?;
            if !p.exact.is_free() {
                return None;
            }
            let q = *p.trajectory.q_rad.last()?;
            segments.push(GrossSegment::Path(p));
            q
        };
        let phi = w_switch.y.atan2(w_switch.x);
        let rot = wismo_robot::math::hand_down(phi + yaw_from);
        let tool = Iso3::from_parts(
            (w_switch.coords - rot * self.robot.wrist_in_tool().coords).into(),
            rot,
        );
        let q_b = self.robot.ik_tool(&tool, b).ok()?;
        let change = joint_motion(&self.robot, &q_a, &q_b, 0.01);
        let exact = check_free_motion(
            &self.robot,
            self.gripper_width_m,
            &self.exact,
            self.spaces[0].arm.floor_z_m,
            &change,
            0.01,
        );
        if !exact.is_free() {
            return None;
        }
        let q_b = *change.q_rad.last()?;
        segments.push(GrossSegment::BranchChange(BranchChange {
            from: a,
            to: b,
            trajectory: change,
            exact,
        }));
        let wb = self.robot.wrist_for_tool(to);
        let opts = MotionOptions {
            yaw_offset_rad: (yaw_from, yaw_to),
            branch: b,
            ..MotionOptions::default()
        };
        let mut p = self
            .plan_wrist_complete(planner, w_switch, &wb, kind, &opts, false)
            .ok()?;
        if !p.exact.is_free() {
            return None;
        }
        // The path starts where the change ended (the same wrist and hand; J6 may differ by
        // a whole turn, which the path keeps).
        let first = *p.trajectory.q_rad.first()?;
        if (0..6).any(|j| (first[j] - q_b[j]).abs() > 1e-6) {
            return None;
        }
        p.trajectory.q_rad[0] = q_b;
        segments.push(GrossSegment::Path(p));
        Some(GrossPlan { segments })
    }

    /// Exact check of any trajectory against the scene's obstacles.
    pub fn exact_check(&self, traj: &JointTrajectory) -> ExactReport {
        exact_check(&self.robot, self.gripper_width_m, &self.exact, traj, 0.02)
    }
}

/// A signed distance in words.
pub(super) fn depth(distance_m: f64) -> String {
    if distance_m < 0.0 {
        format!("{:.1} mm deep", -distance_m * 1000.0)
    } else {
        "touching".into()
    }
}
