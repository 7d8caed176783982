//! Online replanning without stopping: a trajectory that starts at the arm's *current* joints with
//! its *current* joint velocity, follows a freshly planned free path with rounded corners, and
//! comes to rest at the goal within the joint speed and acceleration limits; and, when no path
//! exists, a safe stop along the path the arm is on.
//!
//! The splice is built in the c-space's own coordinates (wrist centre in (r, φ, z), hand down,
//! yaw offset ψ from φ), so every sample is an IK solution on the default branch, exactly as the
//! planner's cells assume, and joint velocity is continuous because wrist velocity is:
//!
//! 1. a *lead-in*: the straight continuation of the current wrist motion, a fraction of the
//!    longest continuation that is free in the c-space (longest first: the timing slows along it
//!    only as much as the turn that follows needs);
//! 2. the planned cell path from the lead-in's end, smoothed ([`smooth_path`]);
//! 3. every corner rounded by a quadratic Bézier arc whose chords are checked free
//!    ([`segment_free`]), shrunk until it is, so the arm need not stop at corners;
//! 4. resampled every `sample_step_m` of wrist path, solved by IK, timed by a forward/backward
//!    pass over the samples (speed and acceleration bounds per sample) from the current path
//!    speed to rest, and sampled in time at the controller's step (the path position is exact
//!    under the pass's constant path acceleration per interval). The limits are checked on
//!    exactly those samples, with the arm's last step in front, and tightened until they hold:
//!    what the controller runs is what was checked.
//!
//! The cells are conservative. With [`SpliceOptions::exact_ends`] a splice may leave a forbidden
//! start cell along the current motion and reach a forbidden goal from the nearest free cell;
//! it is then marked for an exact check by the caller. [`SpliceOptions::retime_for_control`]
//! gives planned rest-to-rest motions the same control-step timing.

use wismo_robot::math::wrap_angle;
use wismo_robot::{Iso3, Joints, KinematicState, Point3, Robot};

use crate::grid::CCell;
use crate::motion::{
    JointTrajectory, MotionError, Waypoint, continue_from, ik_at, joint_limits, segment_free,
    smooth_path, yaw_offset,
};
use crate::plan::{CellPath, GridView, PlanError, Planner, PlannerKind};
use wismo_robot::Cyl;

/// The arm's state at the splice instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Joint positions, radians.
    pub q_rad: Joints,
    /// Joint velocities, rad/s.
    pub qdot_rad_s: Joints,
}

/// Settings of [`splice`] and [`brake_along`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpliceOptions {
    /// Wrist path length between IK samples, metres.
    pub sample_step_m: f64,
    /// Fraction of the joint speed and acceleration limits the new trajectory may use (the rest
    /// absorbs the discretisation).
    pub limit_fraction: f64,
    /// Largest distance from a corner at which its rounding arc may start, metres.
    pub max_round_m: f64,
    /// The controller's cycle: a splice is sampled uniformly at this step from its start, and
    /// its limits are checked on exactly these samples, seconds.
    pub control_step_s: f64,
    /// Whether the new path may leave a forbidden start cell along the current motion and
    /// reach a forbidden goal cell from its nearest free neighbour. The cells are conservative;
    /// such a splice is marked [`Splice::exact_check_needed`] and the caller must check it
    /// against the exact obstacles before running it.
    pub exact_ends: bool,
    /// The kinematic branch the arm is on and the splice keeps.
    pub branch: KinematicState,
}

impl Default for SpliceOptions {
    fn default() -> Self {
        Self {
            sample_step_m: 0.005,
            limit_fraction: 0.9,
            max_round_m: 0.3,
            control_step_s: 0.01,
            exact_ends: false,
            branch: KinematicState::default(),
        }
    }
}

/// Where a splice goes: the wrist centre (world = base frame) and the hand's yaw offset from φ
/// there, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpliceGoal {
    /// Wrist centre at the goal.
    pub wrist: Point3,
    /// Hand yaw relative to φ at the goal.
    pub yaw_offset_rad: f64,
}

impl SpliceGoal {
    /// The goal of reaching `world_from_tool` (hand pointing down) with `robot`, its yaw taken
    /// modulo π as the scene plans it.
    pub fn for_tool(robot: &Robot, world_from_tool: &Iso3) -> Self {
        let wrist = robot.wrist_for_tool(world_from_tool);
        SpliceGoal {
            wrist,
            yaw_offset_rad: yaw_offset(world_from_tool, &wrist),
        }
    }
}

impl SpliceOptions {
    /// A rest-to-rest trajectory (such as [`crate::trajectory`] makes) re-timed for a
    /// controller that runs it every [`SpliceOptions::control_step_s`]: the joint path is kept
    /// sample for sample, the arm still comes to rest wherever the path turns a corner, and
    /// between rests the samples are timed by the same forward/backward pass as a splice and
    /// sampled at the control step, so the speed and acceleration limits hold on exactly the
    /// samples the controller runs (linear interpolation of the long sample intervals near a rest
    /// breaks them). `None` if no fraction of the limits passes that check.
    pub fn retime_for_control(
        &self,
        robot: &Robot,
        traj: &JointTrajectory,
    ) -> Option<JointTrajectory> {
        retime_for_control(robot, traj, self)
    }
}

/// Why no splice could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpliceError {
    /// The arm's current position lies outside the c-space grid.
    #[error("the arm's wrist ({x:.3}, {y:.3}, {z:.3}) is outside the c-space grid")]
    OutsideGrid {
        /// World x, metres.
        x: f64,
        /// World y.
        y: f64,
        /// World z.
        z: f64,
    },
    /// The planner found no path (or the current cell is forbidden).
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The path could not become joint samples.
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// The arm moves too fast to take any of the new paths within the acceleration limits.
    #[error("at {speed_m_s:.2} m/s the arm cannot take the new path within its limits")]
    TooFast {
        /// Wrist speed at the splice instant, m/s.
        speed_m_s: f64,
    },
}

/// A spliced motion.
#[derive(Clone, Debug)]
pub struct Splice {
    /// The planned cell path (from the lead-in's end to the goal).
    pub path: CellPath,
    /// The corner points of the new wrist path: the current wrist, the lead-in's end, then the
    /// smoothed waypoints (base = world frame).
    pub waypoints: Vec<Waypoint>,
    /// Length of the lead-in, metres.
    pub lead_in_m: f64,
    /// The trajectory; its first sample is the current joints, its time starts at 0.
    pub trajectory: JointTrajectory,
    /// Whether part of the path (leaving a forbidden start cell, entering a forbidden goal
    /// cell) lies outside free cells, so only an exact check can accept it
    /// ([`SpliceOptions::exact_ends`]).
    pub exact_check_needed: bool,
}

fn xyz_dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The hand's yaw in the world for joints `q`, in the convention of [`hand_down`].
fn hand_yaw(robot: &Robot, q: &Joints) -> f64 {
    wismo_robot::math::hand_yaw(&robot.tool_pose(q))
}

/// Wrist (cylindrical, φ unwrapped near `phi_near`) and yaw offset ψ = yaw − φ of joints `q`.
fn wrist_state(robot: &Robot, q: &Joints, phi_near: f64) -> (Cyl, f64) {
    let w = robot.wrist_centre(q);
    let mut c = Cyl::from_xyz([w.x, w.y, w.z]);
    c.phi_rad = phi_near + wrap_angle(c.phi_rad - phi_near);
    let psi = wrap_angle(hand_yaw(robot, q) - c.phi_rad);
    (c, psi)
}

/// Plans from the arm's current state to `goal` and returns a trajectory that starts with the
/// arm's current joints and joint velocity and ends at rest at the goal.
///
/// The lead-in is tried at a few lengths (longest first, it gives the most room to turn); each
/// try plans once. Errors are those of the last try.
pub fn splice(
    robot: &Robot,
    view: &impl GridView,
    planner: &mut Planner,
    kind: PlannerKind,
    state: &ArmState,
    goal: &SpliceGoal,
    opts: &SpliceOptions,
) -> Result<Splice, SpliceError> {
    let goal_yaw_offset_rad = goal.yaw_offset_rad;
    let goal = goal.wrist;
    let spec = *view.spec();
    let q0 = state.q_rad;
    let w0 = robot.wrist_centre(&q0);
    let (c0, psi0) = wrist_state(robot, &q0, Cyl::from_xyz([w0.x, w0.y, w0.z]).phi_rad);
    // Wrist and yaw-offset velocity by a central difference of the kinematics.
    let h = 1e-4;
    let qa: Joints = std::array::from_fn(|j| q0[j] - h * state.qdot_rad_s[j]);
    let qb: Joints = std::array::from_fn(|j| q0[j] + h * state.qdot_rad_s[j]);
    let (ca, psia) = wrist_state(robot, &qa, c0.phi_rad);
    let (cb, psib) = wrist_state(robot, &qb, c0.phi_rad);
    let speed = xyz_dist(ca.to_xyz(), cb.to_xyz()) / (2.0 * h);
    let psi_rate_per_m = if speed > 1e-6 {
        wrap_angle(psib - psia) / (2.0 * h) / speed
    } else {
        0.0
    };
    let goal_c = {
        let mut g = Cyl::from_xyz([goal.x, goal.y, goal.z]);
        g.phi_rad = c0.phi_rad + wrap_angle(g.phi_rad - c0.phi_rad);
        g
    };
    let outside = || SpliceError::OutsideGrid {
        x: w0.x,
        y: w0.y,
        z: w0.z,
    };
    let mut goal_cell = spec.ccell_at(goal_c).ok_or_else(outside)?;
    let mut exact_check_needed = false;
    // A forbidden goal cell: plan to the nearest free cell around it, then straight on.
    let mut approach: Option<Cyl> = None;
    if opts.exact_ends
        && !view.is_free(goal_cell)
        && let Some(c) = nearest_free(view, goal_cell, goal_c)
    {
        let mut a = spec.centre(c);
        a.phi_rad = goal_c.phi_rad + wrap_angle(a.phi_rad - goal_c.phi_rad);
        approach = Some(a);
        goal_cell = c;
        exact_check_needed = true;
    }
    // The straight continuation of the current (r, φ, z) velocity, `lead` metres ahead.
    let ahead = |lead: f64| {
        let scale = lead / (speed * 2.0 * h);
        Cyl {
            r_m: c0.r_m + (cb.r_m - ca.r_m) * scale,
            phi_rad: c0.phi_rad + (cb.phi_rad - ca.phi_rad) * scale,
            z_m: c0.z_m + (cb.z_m - ca.z_m) * scale,
        }
    };
    // Lead-in candidates: fractions of the longest free continuation (up to the distance covered
    // in 0.45 s), longest first: it gives the most room to slow down before turning, and the
    // timing slows along it only as much as the turn needs. None when the arm is at rest.
    // A forbidden start cell (the arm inside an obstacle's conservative margin): the lead-in
    // first leaves it along the current motion, up to the first free cell.
    let mut skip = 0.0;
    if opts.exact_ends && speed >= 1e-3 && spec.ccell_at(c0).is_none_or(|c| !view.is_free(c)) {
        let step = 0.5 * spec.dr_m.min(spec.dz_m);
        let limit = speed * 0.45;
        while skip < limit && spec.ccell_at(ahead(skip)).is_none_or(|c| !view.is_free(c)) {
            skip += step;
        }
        if skip < limit {
            exact_check_needed = true;
        } else {
            skip = 0.0;
        }
    }
    let leads: Vec<f64> = if speed < 1e-3 {
        vec![0.0]
    } else {
        let from = ahead(skip);
        let (mut lo, mut hi) = (skip, speed * 0.45);
        if !segment_free(view, from, ahead(hi)) {
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                if segment_free(view, from, ahead(mid)) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hi = lo;
        }
        let mut v: Vec<f64> = [0.95, 0.7, 0.45, 0.25, 0.1]
            .iter()
            .map(|f| skip + f * (hi - skip))
            .filter(|l| *l >= 0.01)
            .collect();
        if skip > 0.0 {
            v.push(skip);
        }
        if v.is_empty() {
            v.push(0.0);
        }
        v
    };
    let mut last_err = SpliceError::TooFast { speed_m_s: speed };
    for lead in leads {
        let j_pt = if lead > 0.0 {
            // The current segment is straight in these coordinates.
            let j = ahead(lead);
            if !segment_free(view, ahead(skip), j) {
                continue;
            }
            j
        } else {
            c0
        };
        let Some(start_cell) = spec.ccell_at(j_pt) else {
            continue;
        };
        let path = match planner.plan(kind, view, start_cell, goal_cell) {
            Ok(p) => p,
            Err(e) => {
                last_err = e.into();
                continue;
            }
        };
        let mut corners: Vec<Cyl> = vec![c0];
        let mut ends: Vec<Waypoint> =
            smooth_path(view, &path.cells, j_pt, approach.unwrap_or(goal_c));
        if approach.is_some() {
            ends.push(Waypoint { wrist: goal_c });
        }
        for w in ends {
            let prev = corners.last().map_or(0.0, |c| c.phi_rad);
            let mut c = w.wrist;
            c.phi_rad = prev + wrap_angle(c.phi_rad - prev);
            if xyz_dist(c.to_xyz(), corners[corners.len() - 1].to_xyz()) > 1e-9 {
                corners.push(c);
            }
        }
        match time_corners(
            robot,
            view,
            &corners,
            (psi0, psi_rate_per_m, goal_yaw_offset_rad),
            state,
            opts,
        ) {
            Ok(trajectory) => {
                return Ok(Splice {
                    path,
                    waypoints: corners
                        .into_iter()
                        .map(|wrist| Waypoint { wrist })
                        .collect(),
                    lead_in_m: lead,
                    trajectory,
                    exact_check_needed,
                });
            }
            Err(e) => last_err = e,
        }
    }
    Err(last_err)
}

/// The free cell nearest to `p` (by centre distance) within four cells of `cell`.
fn nearest_free(view: &impl GridView, cell: CCell, p: Cyl) -> Option<CCell> {
    let spec = *view.spec();
    let mut best: Option<(f64, CCell)> = None;
    for dr in -4i32..=4 {
        for dphi in -4i32..=4 {
            for dz in -4i32..=4 {
                let r = i32::from(cell.r) + dr;
                let z = i32::from(cell.z) + dz;
                if r < 0 || z < 0 || r >= i32::from(spec.n_r) || z >= i32::from(spec.n_z) {
                    continue;
                }
                let phi = (i32::from(cell.phi) + dphi).rem_euclid(i32::from(spec.n_phi));
                let c = CCell {
                    r: r as u16,
                    phi: phi as u16,
                    z: z as u16,
                };
                if !view.is_free(c) {
                    continue;
                }
                let mut q = spec.centre(c);
                q.phi_rad = p.phi_rad + wrap_angle(q.phi_rad - p.phi_rad);
                let d = xyz_dist(q.to_xyz(), p.to_xyz());
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, c));
                }
            }
        }
    }
    best.map(|(_, c)| c)
}

/// Rounds the corners of the polyline, resamples it, solves IK and times it from the arm's state.
fn time_corners(
    robot: &Robot,
    view: &impl GridView,
    corners: &[Cyl],
    (psi0, psi_rate_per_m, psi_goal): (f64, f64, f64),
    state: &ArmState,
    opts: &SpliceOptions,
) -> Result<JointTrajectory, SpliceError> {
    let dense = rounded_polyline(view, corners, opts.max_round_m);
    // Cumulative wrist path length over the dense points.
    let xyz: Vec<[f64; 3]> = dense.iter().map(|c| c.to_xyz()).collect();
    let mut cum = vec![0.0];
    for w in xyz.windows(2) {
        let l = cum[cum.len() - 1] + xyz_dist(w[0], w[1]);
        cum.push(l);
    }
    let total = cum[cum.len() - 1];
    // At least two intervals: a splice from rest needs a sample to speed up and slow down.
    let n = ((total / opts.sample_step_m).ceil() as usize).max(2);
    // ψ(ℓ) = ψ0 + ψ'0 ℓ + k ℓ²: the current yaw rate at the start, the goal's offset at the end.
    let dpsi = wrap_angle(psi_goal - psi0);
    let k = if total > 1e-9 {
        (dpsi - psi_rate_per_m * total) / (total * total)
    } else {
        0.0
    };
    let mut qs: Vec<Joints> = Vec::with_capacity(n + 1);
    let mut ps: Vec<[f64; 3]> = Vec::with_capacity(n + 1);
    let mut seg = 0;
    for i in 0..=n {
        let l = total * i as f64 / n as f64;
        while seg + 2 < cum.len() && cum[seg + 1] < l {
            seg += 1;
        }
        let span = (cum[seg + 1] - cum[seg]).max(1e-12);
        let c = if dense.len() == 1 {
            dense[0]
        } else {
            dense[seg].lerp(dense[seg + 1], ((l - cum[seg]) / span).clamp(0.0, 1.0))
        };
        let psi = psi0 + psi_rate_per_m * l + k * l * l;
        let mut q = if i == 0 {
            state.q_rad
        } else {
            ik_at(
                robot,
                &Point3::from(c.to_xyz()),
                c.phi_rad + psi,
                opts.branch,
            )?
        };
        if let Some(pq) = qs.last() {
            continue_from(robot, pq, &mut q)?;
        }
        qs.push(q);
        ps.push(c.to_xyz());
    }
    let speed_m_s = {
        let w = robot.wrist_centre(&state.q_rad);
        let h = 1e-4;
        let qb: Joints = std::array::from_fn(|j| state.q_rad[j] + h * state.qdot_rad_s[j]);
        let wb = robot.wrist_centre(&qb);
        (wb - w).norm() / h
    };
    // The per-sample bounds are local estimates: check the trajectory as the controller will
    // run it (sampled every control step), with the arm's last step in front (the junction
    // counts), and tighten if needed.
    let (vmax, amax) = joint_limits(robot, 1.0);
    let step_s = opts.control_step_s;
    let mut fraction = opts.limit_fraction;
    for _ in 0..6 {
        let u = speed_profile(robot, &qs, &state.qdot_rad_s, fraction)
            .ok_or(SpliceError::TooFast { speed_m_s })?;
        let traj =
            uniform_in_time(&qs, &ps, &u, step_s).ok_or(SpliceError::TooFast { speed_m_s })?;
        let mut check = JointTrajectory {
            t_s: vec![-step_s],
            q_rad: vec![std::array::from_fn(|j| {
                state.q_rad[j] - step_s * state.qdot_rad_s[j]
            })],
            wrist_m: Vec::new(),
        };
        check.t_s.extend(&traj.t_s);
        check.q_rad.extend(&traj.q_rad);
        let (vr, ar) = check.limit_ratios(&vmax, &amax);
        if vr <= 1.0 && ar <= 1.0 {
            return Ok(traj);
        }
        fraction *= 0.9 / ar.max(vr).max(1.0).sqrt();
    }
    Err(SpliceError::TooFast { speed_m_s })
}

/// See [`SpliceOptions::retime_for_control`]: the joint path is kept sample for
/// sample, the arm still comes to rest wherever the path turns a corner, and between rests the
/// samples are timed by the same forward/backward pass as a splice and sampled at the control
/// step, so the speed and acceleration limits hold on exactly the samples the controller runs
/// (linear interpolation of long sample intervals near a rest would break them). `None` if no
/// fraction of the limits passes that check.
fn retime_for_control(
    robot: &Robot,
    traj: &JointTrajectory,
    opts: &SpliceOptions,
) -> Option<JointTrajectory> {
    let qs = &traj.q_rad;
    let n = qs.len();
    if n < 2 || traj.wrist_m.len() != n {
        return None;
    }
    // Corners: the joint step turns by more than ~25° (within a straight (r, φ, z) segment
    // consecutive steps are nearly parallel).
    let step = |i: usize| -> Joints { std::array::from_fn(|j| qs[i + 1][j] - qs[i][j]) };
    let mut cuts = vec![0];
    for i in 1..n - 1 {
        let (a, b) = (step(i - 1), step(i));
        let dot: f64 = (0..6).map(|j| a[j] * b[j]).sum();
        let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
        if na > 0.0 && nb > 0.0 && dot < 0.9 * na * nb {
            cuts.push(i);
        }
    }
    cuts.push(n - 1);
    let (vmax, amax) = joint_limits(robot, 1.0);
    let step_s = opts.control_step_s;
    let mut fraction = opts.limit_fraction;
    for _ in 0..6 {
        let mut out = JointTrajectory {
            t_s: vec![0.0],
            q_rad: vec![qs[0]],
            wrist_m: vec![traj.wrist_m[0]],
        };
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (mut piece, mut wrists) = (qs[a..=b].to_vec(), traj.wrist_m[a..=b].to_vec());
            if piece.len() == 2 {
                // Rest to rest needs a sample in between to speed up and slow down.
                let (q0, q1, p0, p1) = (piece[0], piece[1], wrists[0], wrists[1]);
                piece.insert(1, std::array::from_fn(|j| 0.5 * (q0[j] + q1[j])));
                wrists.insert(1, std::array::from_fn(|j| 0.5 * (p0[j] + p1[j])));
            }
            let u = speed_profile(robot, &piece, &[0.0; 6], fraction)?;
            let part = uniform_in_time(&piece, &wrists, &u, step_s)?;
            let offset = out.duration_s();
            for k in 1..part.t_s.len() {
                out.t_s.push(offset + part.t_s[k]);
                out.q_rad.push(part.q_rad[k]);
                out.wrist_m.push(part.wrist_m[k]);
            }
        }
        let (vr, ar) = out.limit_ratios(&vmax, &amax);
        if vr <= 1.0 && ar <= 1.0 {
            return Some(out);
        }
        fraction *= 0.9 / ar.max(vr).max(1.0).sqrt();
    }
    None
}

/// The timed samples resampled every `step_s` from time 0 (the controller's cycle), the last
/// sample at rest at the end at the first whole step after arrival. Between two path samples the
/// path speed changes at a constant rate (as [`speed_profile`] assumes), so the path position at
/// any time is exact; joints and wrist are interpolated linearly in the path parameter.
///
/// `None` if the profile (nearly) stands still between two samples (a rest-to-rest single
/// interval), which no sampling in time can run.
fn uniform_in_time(
    qs: &[Joints],
    ps: &[[f64; 3]],
    u: &[f64],
    step_s: f64,
) -> Option<JointTrajectory> {
    let n = qs.len() - 1;
    let mut out = JointTrajectory {
        t_s: vec![0.0],
        q_rad: vec![qs[0]],
        wrist_m: vec![ps[0]],
    };
    if n == 0 {
        return Some(out);
    }
    // A motion of more than an hour is a profile that (nearly) stands still somewhere.
    let duration_s: f64 = u.windows(2).map(|w| 2.0 / (w[0] + w[1])).sum();
    if !duration_s.is_finite() || duration_s > 3600.0 {
        return None;
    }
    let mut seg = 0;
    let mut seg_start_s = 0.0;
    let mut k = 1u32;
    loop {
        let t = f64::from(k) * step_s;
        // Advance to the sample interval holding t.
        while seg < n && seg_start_s + 2.0 / (u[seg] + u[seg + 1]).max(1e-12) <= t {
            seg_start_s += 2.0 / (u[seg] + u[seg + 1]).max(1e-12);
            seg += 1;
        }
        if seg >= n {
            out.t_s.push(t);
            out.q_rad.push(qs[n]);
            out.wrist_m.push(ps[n]);
            return Some(out);
        }
        let tau = t - seg_start_s;
        let alpha = 0.5 * (u[seg + 1] * u[seg + 1] - u[seg] * u[seg]);
        let s = (u[seg] * tau + 0.5 * alpha * tau * tau).clamp(0.0, 1.0);
        let (qa, qb) = (qs[seg], qs[seg + 1]);
        let (pa, pb) = (ps[seg], ps[seg + 1]);
        out.t_s.push(t);
        out.q_rad
            .push(std::array::from_fn(|j| qa[j] + s * (qb[j] - qa[j])));
        out.wrist_m
            .push(std::array::from_fn(|j| pa[j] + s * (pb[j] - pa[j])));
        k += 1;
    }
}

/// The polyline through `corners` with every interior corner replaced by a quadratic Bézier arc
/// (control point at the corner) whose sampled chords stay in free cells; densely sampled.
fn rounded_polyline(view: &impl GridView, corners: &[Cyl], max_round_m: f64) -> Vec<Cyl> {
    let m = corners.len();
    if m <= 2 {
        return corners.to_vec();
    }
    let len: Vec<f64> = corners
        .windows(2)
        .map(|w| xyz_dist(w[0].to_xyz(), w[1].to_xyz()).max(1e-9))
        .collect();
    let mut out = vec![corners[0]];
    for k in 1..m - 1 {
        let (a, v, b) = (corners[k - 1], corners[k], corners[k + 1]);
        let mut d = max_round_m.min(0.45 * len[k - 1]).min(0.45 * len[k]);
        let mut arc: Option<Vec<Cyl>> = None;
        while d > 0.002 {
            let p = v.lerp(a, d / len[k - 1]);
            let q = v.lerp(b, d / len[k]);
            let pts: Vec<Cyl> = (0..=16)
                .map(|i| {
                    let s = f64::from(i) / 16.0;
                    let (u, w) = ((1.0 - s) * (1.0 - s), s * s);
                    let c = 2.0 * s * (1.0 - s);
                    Cyl {
                        r_m: u * p.r_m + c * v.r_m + w * q.r_m,
                        phi_rad: u * p.phi_rad + c * v.phi_rad + w * q.phi_rad,
                        z_m: u * p.z_m + c * v.z_m + w * q.z_m,
                    }
                })
                .collect();
            if pts.windows(2).all(|w| segment_free(view, w[0], w[1])) {
                arc = Some(pts);
                break;
            }
            d *= 0.5;
        }
        match arc {
            Some(pts) => out.extend(pts),
            None => out.push(v),
        }
    }
    out.push(corners[m - 1]);
    out
}

/// The path speed (samples per second) at each of the joint samples `qs` (uniform in path
/// parameter) from the initial joint velocity `qdot0` to rest: per sample a speed bound from the
/// velocity limits and the curvature term, a tangential acceleration bound, then a backward pass
/// (rest at the end) and a forward pass (the given start speed). `None` if the start speed
/// exceeds what the backward pass allows.
fn speed_profile(robot: &Robot, qs: &[Joints], qdot0: &Joints, fraction: f64) -> Option<Vec<f64>> {
    let n = qs.len() - 1;
    if n == 0 {
        return Some(vec![0.0]);
    }
    let (vmax, amax) = joint_limits(robot, fraction);
    let d1 = |i: usize| -> Joints { std::array::from_fn(|j| qs[i + 1][j] - qs[i][j]) };
    // Speed bound per sample (in samples per second) and acceleration bound per segment.
    let mut u_max = vec![f64::INFINITY; n + 1];
    let mut alpha = vec![f64::INFINITY; n];
    for i in 0..n {
        let d = d1(i);
        for j in 0..6 {
            if d[j].abs() > 0.0 {
                let seg_v = vmax[j] / d[j].abs();
                u_max[i] = u_max[i].min(seg_v);
                u_max[i + 1] = u_max[i + 1].min(seg_v);
                alpha[i] = alpha[i].min(0.5 * amax[j] / d[j].abs());
            }
        }
        if i > 0 {
            let dp = d1(i - 1);
            for j in 0..6 {
                let dd = (d[j] - dp[j]).abs();
                if dd > 0.0 {
                    u_max[i] = u_max[i].min((0.5 * amax[j] / dd).sqrt());
                }
            }
        }
    }
    for a in &mut alpha {
        if !a.is_finite() {
            *a = 1e6;
        }
    }
    // The start speed: the joint velocity projected on the first step.
    let d0 = d1(0);
    let dd0: f64 = d0.iter().map(|x| x * x).sum();
    let u0 = if dd0 > 0.0 {
        (0..6).map(|j| qdot0[j] * d0[j]).sum::<f64>() / dd0
    } else {
        0.0
    }
    .max(0.0);
    let mut w = vec![0.0; n + 1];
    for i in (0..n).rev() {
        let cap = if i == 0 { f64::INFINITY } else { u_max[i] };
        w[i] = cap.min((w[i + 1] * w[i + 1] + 2.0 * alpha[i]).sqrt());
    }
    if u0 > w[0] * 1.0001 {
        return None;
    }
    let mut u = vec![0.0; n + 1];
    u[0] = u0;
    for i in 0..n {
        u[i + 1] = w[i + 1].min((u[i] * u[i] + 2.0 * alpha[i]).sqrt());
    }
    Some(u)
}

/// A safe stop: the arm keeps to the path of `traj` from time `from_s` and decelerates along it
/// to rest, as fast as the joint acceleration limits (times `opts.limit_fraction`) allow.
///
/// The path is followed through a time warp τ(t) with τ' falling from 1 to 0, so the stop stays
/// on the path that was checked; each 1 ms step takes the largest τ'' the limits leave after the
/// path's own curvature term.
pub fn brake_along(
    robot: &Robot,
    traj: &JointTrajectory,
    from_s: f64,
    opts: &SpliceOptions,
) -> JointTrajectory {
    let (_, amax) = joint_limits(robot, opts.limit_fraction);
    let dt = 1e-3;
    let h = 5e-3;
    let mut tau = from_s;
    let mut rate = 1.0f64;
    let mut out = JointTrajectory::default();
    let mut t = 0.0;
    let end = traj.duration_s();
    loop {
        let q = traj.sample(tau);
        let w = robot.wrist_centre(&q);
        out.t_s.push(t);
        out.q_rad.push(q);
        out.wrist_m.push([w.x, w.y, w.z]);
        if rate <= 0.0 || tau >= end {
            break;
        }
        // Path velocity and acceleration (in trajectory time) around τ.
        let qm = traj.sample((tau - h).max(0.0));
        let qp = traj.sample(tau + h);
        let mut beta = f64::INFINITY;
        for j in 0..6 {
            let v = (qp[j] - qm[j]) / (2.0 * h);
            let a = (qp[j] - 2.0 * q[j] + qm[j]) / (h * h);
            if v.abs() > 1e-9 {
                let room = (amax[j] - a.abs() * rate * rate).max(0.1 * amax[j]);
                beta = beta.min(room / v.abs());
            }
        }
        if !beta.is_finite() {
            beta = 1e3;
        }
        let new_rate = (rate - beta * dt).max(0.0);
        tau += 0.5 * (rate + new_rate) * dt;
        rate = new_rate;
        t += dt;
    }
    out
}
