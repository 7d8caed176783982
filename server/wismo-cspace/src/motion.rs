//! From a cell path to wrist-centre waypoints to a time-parameterised joint trajectory.

use std::f64::consts::TAU;

use wismo_robot::math::{hand_down, wrap_angle};
use wismo_robot::{Iso3, Joints, KinematicState, Point3, Robot};

use crate::grid::{CCell, GridSpec};
use crate::plan::GridView;
use wismo_robot::Cyl;

/// A wrist-centre waypoint in cylindrical coordinates of the base frame, with φ unwrapped along
/// the path (so consecutive waypoints never differ by a full turn).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// Wrist centre.
    pub wrist: Cyl,
}

/// Continuous grid coordinates (cell units) of a cylindrical point, φ unwrapped as given.
fn grid_coords(spec: &GridSpec, p: Cyl) -> [f64; 3] {
    [
        p.r_m / spec.dr_m,
        p.phi_rad / spec.dphi_rad(),
        (p.z_m - spec.z0_m) / spec.dz_m,
    ]
}

/// Whether the straight segment a → b in (r, φ, z) crosses only free cells.
///
/// The segment is linear in grid coordinates, so a 3-D DDA visits exactly the cells it passes
/// through; every point of it then lies in a visited closed cell, and a free cell is free for every
/// wrist position inside it.
pub fn segment_free(view: &impl GridView, a: Cyl, b: Cyl) -> bool {
    let spec = *view.spec();
    let pa = grid_coords(&spec, a);
    let pb = grid_coords(&spec, b);
    let n_phi = i64::from(spec.n_phi);
    let mut cell = [
        pa[0].floor() as i64,
        pa[1].floor() as i64,
        pa[2].floor() as i64,
    ];
    let end = [
        pb[0].floor() as i64,
        pb[1].floor() as i64,
        pb[2].floor() as i64,
    ];
    let d = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
    let mut step = [0i64; 3];
    let mut t_max = [f64::INFINITY; 3];
    let mut t_delta = [f64::INFINITY; 3];
    for k in 0..3 {
        if d[k] > 0.0 {
            step[k] = 1;
            t_max[k] = ((cell[k] + 1) as f64 - pa[k]) / d[k];
            t_delta[k] = 1.0 / d[k];
        } else if d[k] < 0.0 {
            step[k] = -1;
            t_max[k] = (pa[k] - cell[k] as f64) / -d[k];
            t_delta[k] = -1.0 / d[k];
        }
    }
    let free = |c: [i64; 3]| {
        if c[0] < 0 || c[2] < 0 || c[0] >= i64::from(spec.n_r) || c[2] >= i64::from(spec.n_z) {
            return false;
        }
        view.is_free(CCell {
            r: c[0] as u16,
            phi: c[1].rem_euclid(n_phi) as u16,
            z: c[2] as u16,
        })
    };
    let max_steps = (d[0].abs() + d[1].abs() + d[2].abs()) as usize + 4;
    for _ in 0..=max_steps {
        if !free(cell) {
            return false;
        }
        if cell == end {
            return true;
        }
        let k = if t_max[0] <= t_max[1] && t_max[0] <= t_max[2] {
            0
        } else if t_max[1] <= t_max[2] {
            1
        } else {
            2
        };
        if t_max[k] > 1.0 {
            return true;
        }
        cell[k] += step[k];
        t_max[k] += t_delta[k];
    }
    true
}

/// Waypoints along a cell path: the exact start, the cell centres, the exact goal (φ unwrapped),
/// then shortened greedily: from each kept waypoint, jump to the farthest later one whose straight
/// segment stays in free cells. The result stays in free cells by [`segment_free`].
pub fn smooth_path(view: &impl GridView, cells: &[CCell], start: Cyl, goal: Cyl) -> Vec<Waypoint> {
    let spec = *view.spec();
    let mut pts: Vec<Cyl> = Vec::with_capacity(cells.len() + 2);
    pts.push(start);
    for &c in cells.iter().skip(1).take(cells.len().saturating_sub(2)) {
        pts.push(spec.centre(c));
    }
    pts.push(goal);
    if cells.len() == 1 {
        pts = vec![start, goal];
    }
    // Unwrap φ so each waypoint is within half a turn of the previous one.
    for i in 1..pts.len() {
        let prev = pts[i - 1].phi_rad;
        let d = wrap_angle(pts[i].phi_rad - prev);
        pts[i].phi_rad = prev + d;
    }
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut j = pts.len() - 1;
        while j > i + 1 && !segment_free(view, pts[i], pts[j]) {
            j -= 1;
        }
        out.push(pts[j]);
        i = j;
    }
    out.into_iter().map(|wrist| Waypoint { wrist }).collect()
}

/// A joint trajectory: samples joined by straight lines in joint space.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct JointTrajectory {
    /// Sample times, seconds, strictly increasing from 0.
    pub t_s: Vec<f64>,
    /// Joint values at the samples, radians.
    pub q_rad: Vec<Joints>,
    /// Wrist centre at the samples (world frame).
    pub wrist_m: Vec<[f64; 3]>,
}

impl JointTrajectory {
    /// A motion as it was executed, `(time, joints)` samples (a cell's report), for checking
    /// it: the times as given, a sample at the time of the one before left out, no wrist
    /// positions.
    pub fn from_samples(samples: &[(f64, Joints)]) -> JointTrajectory {
        let mut t = JointTrajectory::default();
        for (ts, q) in samples {
            if t.t_s.last().is_some_and(|l| ts - l < 1e-9) {
                continue;
            }
            t.t_s.push(*ts);
            t.q_rad.push(*q);
        }
        t
    }

    /// Duration, seconds.
    pub fn duration_s(&self) -> f64 {
        self.t_s.last().copied().unwrap_or(0.0)
    }

    /// Appends `next`, which starts where this one ends (its first sample is that end and is
    /// not repeated), its times shifted by this one's duration.
    pub fn append(&mut self, next: &JointTrajectory) {
        let offset = self.duration_s();
        let skip = usize::from(!self.t_s.is_empty());
        for i in skip..next.t_s.len() {
            self.t_s.push(offset + next.t_s[i]);
            self.q_rad.push(next.q_rad[i]);
            if let Some(w) = next.wrist_m.get(i) {
                self.wrist_m.push(*w);
            }
        }
    }

    /// Joint values at time `t_s` (clamped), interpolated linearly.
    pub fn sample(&self, t_s: f64) -> Joints {
        let n = self.t_s.len();
        if n == 0 {
            return [0.0; 6];
        }
        if t_s <= self.t_s[0] {
            return self.q_rad[0];
        }
        let k = self.t_s.partition_point(|&t| t <= t_s);
        if k >= n {
            return self.q_rad[n - 1];
        }
        let (t0, t1) = (self.t_s[k - 1], self.t_s[k]);
        let a = (t_s - t0) / (t1 - t0);
        let (q0, q1) = (self.q_rad[k - 1], self.q_rad[k]);
        std::array::from_fn(|j| q0[j] + a * (q1[j] - q0[j]))
    }

    /// The largest ratio of joint speed and of joint acceleration to their limits, by finite
    /// differences over the samples (≤ 1 means within limits).
    pub fn limit_ratios(
        &self,
        max_speed_rad_s: &[f64; 6],
        max_accel_rad_s2: &[f64; 6],
    ) -> (f64, f64) {
        limit_ratios(&self.t_s, &self.q_rad, max_speed_rad_s, max_accel_rad_s2)
    }
}

/// [`JointTrajectory::limit_ratios`] of samples `q_rad` at times `t_s`.
fn limit_ratios(
    t_s: &[f64],
    q_rad: &[Joints],
    max_speed_rad_s: &[f64; 6],
    max_accel_rad_s2: &[f64; 6],
) -> (f64, f64) {
    let n = t_s.len();
    let mut v_ratio = 0.0f64;
    let mut a_ratio = 0.0f64;
    let vel = |i: usize, j: usize| (q_rad[i + 1][j] - q_rad[i][j]) / (t_s[i + 1] - t_s[i]);
    for i in 0..n.saturating_sub(1) {
        for (j, vmax) in max_speed_rad_s.iter().enumerate() {
            v_ratio = v_ratio.max(vel(i, j).abs() / vmax);
        }
    }
    for i in 1..n.saturating_sub(1) {
        let dt = 0.5 * (t_s[i + 1] - t_s[i - 1]);
        for (j, amax) in max_accel_rad_s2.iter().enumerate() {
            a_ratio = a_ratio.max(((vel(i, j) - vel(i - 1, j)) / dt).abs() / amax);
        }
    }
    (v_ratio, a_ratio)
}

/// Why a path could not become a trajectory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// The robot's IK failed along the path (the c-space should have forbidden this).
    #[error("IK failed at wrist ({x:.3}, {y:.3}, {z:.3}): {reason}")]
    Ik {
        /// Wrist centre, world frame, metres.
        x: f64,
        /// y.
        y: f64,
        /// z.
        z: f64,
        /// The IK's reason.
        reason: String,
    },
    /// Two neighbouring samples lie on different IK branches.
    #[error("joint J{joint} jumps by {jump_rad:.3} rad between samples (IK branch change)")]
    Discontinuous {
        /// 1-based joint number.
        joint: usize,
        /// The jump.
        jump_rad: f64,
    },
}

/// Options for [`trajectory`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionOptions {
    /// Wrist path length between IK samples, metres.
    pub sample_step_m: f64,
    /// Hand yaw relative to φ at the start and at the goal, radians (interpolated along the path;
    /// the table's hand envelope is yaw-free, so any yaw is covered).
    pub yaw_offset_rad: (f64, f64),
    /// The kinematic branch the whole motion keeps (a c-space path never changes branch).
    pub branch: KinematicState,
}

impl Default for MotionOptions {
    fn default() -> Self {
        Self {
            sample_step_m: 0.005,
            yaw_offset_rad: (0.0, 0.0),
            branch: KinematicState::default(),
        }
    }
}

/// A two-jaw gripper is symmetric under a half turn about its axis, so a position's yaw is taken
/// modulo π: the offset from φ then stays within ±π/2 and J6 far from its limits.
pub(crate) fn yaw_offset(t: &Iso3, w: &Point3) -> f64 {
    let off = wismo_robot::math::wrap_angle(wismo_robot::math::hand_yaw(t) - w.y.atan2(w.x));
    let half = std::f64::consts::FRAC_PI_2;
    if off > half {
        off - std::f64::consts::PI
    } else if off <= -half {
        off + std::f64::consts::PI
    } else {
        off
    }
}

/// `fraction` of each joint's velocity and acceleration limit (rad/s, rad/s²); an acceleration
/// the arm does not limit counts as 10⁶ rad/s².
pub(crate) fn joint_limits(robot: &Robot, fraction: f64) -> ([f64; 6], [f64; 6]) {
    let joints = robot.joints();
    (
        std::array::from_fn(|j| fraction * joints[j].max_velocity_rad_s),
        std::array::from_fn(|j| fraction * joints[j].max_acceleration_rad_s2.min(1e6)),
    )
}

/// Joint values for a wrist centre with the hand pointing down, yawed by `yaw_rad` in the world.
pub(crate) fn ik_at(
    robot: &Robot,
    wrist: &Point3,
    yaw_rad: f64,
    branch: KinematicState,
) -> Result<Joints, MotionError> {
    let rot = hand_down(yaw_rad);
    let tool_from_wrist = robot.wrist_in_tool().coords;
    let world_from_tool = Iso3::from_parts((wrist.coords - rot * tool_from_wrist).into(), rot);
    robot
        .ik_tool(&world_from_tool, branch)
        .map_err(|e| MotionError::Ik {
            x: wrist.x,
            y: wrist.y,
            z: wrist.z,
            reason: e.to_string(),
        })
}

/// The most the hand's yaw turns between two trajectory samples, radians.
const MAX_YAW_STEP_RAD: f64 = 0.05;

/// The joint trajectory through `waypoints` (base frame = world frame): each straight
/// (r, φ, z) segment is sampled every `sample_step_m`, solved by IK on `opts.branch`, and
/// timed rest-to-rest with a trapezoidal profile scaled until every joint keeps its speed and
/// acceleration limits (checked by finite differences).
pub fn trajectory(
    robot: &Robot,
    waypoints: &[Waypoint],
    opts: &MotionOptions,
) -> Result<JointTrajectory, MotionError> {
    let (vmax, amax) = joint_limits(robot, 1.0);
    let seg_len: Vec<f64> = waypoints
        .windows(2)
        .map(|w| cyl_segment_length(w[0].wrist, w[1].wrist))
        .collect();
    let total: f64 = seg_len.iter().sum::<f64>();
    // The share of the hand's turn done at parameter `s` of segment `k`: by wrist travel, or
    // by segment where the wrist does not travel (the hand turns in place).
    let share = |k: usize, travelled: f64, s: f64| {
        if total > 1e-9 {
            (travelled + s * seg_len[k]) / total
        } else {
            (k as f64 + s) / seg_len.len() as f64
        }
    };
    let mut out = JointTrajectory::default();
    let mut travelled = 0.0;
    let mut t_offset = 0.0;
    let mut prev_q: Option<Joints> = None;
    for (k, w) in waypoints.windows(2).enumerate() {
        let (a, b) = (w[0].wrist, w[1].wrist);
        // Samples every `sample_step_m` of wrist travel, and often enough that the hand's yaw
        // (φ plus the offset turning from the start's to the goal's) turns at most
        // MAX_YAW_STEP_RAD between two: a turn of the hand on a short path is not a jump.
        let turn = (b.phi_rad - a.phi_rad)
            + (share(k, travelled, 1.0) - share(k, travelled, 0.0))
                * wrap_angle(opts.yaw_offset_rad.1 - opts.yaw_offset_rad.0);
        let n = ((seg_len[k] / opts.sample_step_m).ceil() as usize)
            .max((turn.abs() / MAX_YAW_STEP_RAD).ceil() as usize)
            .max(1);
        let mut qs = Vec::with_capacity(n + 1);
        let mut ps = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let s = i as f64 / n as f64;
            let c = a.lerp(b, s);
            let frac = share(k, travelled, s);
            let yaw_off = opts.yaw_offset_rad.0
                + frac * wrap_angle(opts.yaw_offset_rad.1 - opts.yaw_offset_rad.0);
            let xyz = c.to_xyz();
            let p = Point3::new(xyz[0], xyz[1], xyz[2]);
            let mut q = ik_at(robot, &p, c.phi_rad + yaw_off, opts.branch)?;
            if let Some(pq) = prev_q {
                continue_from(robot, &pq, &mut q)?;
            }
            prev_q = Some(q);
            qs.push(q);
            ps.push(xyz);
        }
        travelled += seg_len[k];
        let times = time_segment(&qs, &vmax, &amax);
        let skip = usize::from(!out.t_s.is_empty());
        for i in skip..qs.len() {
            out.t_s.push(t_offset + times[i]);
            out.q_rad.push(qs[i]);
            out.wrist_m.push(ps[i]);
        }
        t_offset += times.last().copied().unwrap_or(0.0);
    }
    if waypoints.len() == 1 {
        let c = waypoints[0].wrist.to_xyz();
        let q = ik_at(
            robot,
            &Point3::new(c[0], c[1], c[2]),
            waypoints[0].wrist.phi_rad + opts.yaw_offset_rad.0,
            opts.branch,
        )?;
        out = JointTrajectory {
            t_s: vec![0.0],
            q_rad: vec![q],
            wrist_m: vec![c],
        };
    }
    Ok(out)
}

/// Length of the straight (r, φ, z) segment as the wrist travels it (integrated numerically).
/// The joints `q` of the sample after `prev` on a continuous motion: J4 and J6 moved to the turn
/// nearest `prev` where the limits allow it (a wrist flip holds J4 near ±π, where the inverse
/// kinematics' wrap may pick either turn), then no joint may jump more than 0.25 rad.
pub(crate) fn continue_from(
    robot: &Robot,
    prev: &Joints,
    q: &mut Joints,
) -> Result<(), MotionError> {
    for j in [3, 5] {
        let joint = &robot.joints()[j];
        for turn in [-TAU, TAU] {
            let alt = q[j] + turn;
            if (alt - prev[j]).abs() < (q[j] - prev[j]).abs()
                && alt >= joint.lower_rad
                && alt <= joint.upper_rad
            {
                q[j] = alt;
            }
        }
    }
    for j in 0..6 {
        let jump = (q[j] - prev[j]).abs();
        if jump > 0.25 {
            return Err(MotionError::Discontinuous {
                joint: j + 1,
                jump_rad: jump,
            });
        }
    }
    Ok(())
}

fn cyl_segment_length(a: Cyl, b: Cyl) -> f64 {
    let n = 16;
    let at = |s: f64| a.lerp(b, s).to_xyz();
    (0..n)
        .map(|i| {
            let p = at(i as f64 / n as f64);
            let q = at((i + 1) as f64 / n as f64);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum()
}

/// Sample times for one rest-to-rest segment through joint samples `qs` (uniform in path
/// parameter): a trapezoidal profile in the path parameter whose speed and acceleration bounds come
/// from the largest first and second differences, then stretched until the finite-difference check
/// passes.
pub(crate) fn time_segment(qs: &[Joints], vmax: &[f64; 6], amax: &[f64; 6]) -> Vec<f64> {
    let n = qs.len() - 1;
    if n == 0 {
        return vec![0.0];
    }
    // Path parameter s in samples; q' per sample and q'' per sample².
    let mut d1 = [0.0f64; 6];
    let mut d2 = [0.0f64; 6];
    for i in 0..n {
        for j in 0..6 {
            d1[j] = d1[j].max((qs[i + 1][j] - qs[i][j]).abs());
            if i > 0 {
                d2[j] = d2[j].max((qs[i + 1][j] - 2.0 * qs[i][j] + qs[i - 1][j]).abs());
            }
        }
    }
    let mut v_s = f64::INFINITY;
    let mut a_s = f64::INFINITY;
    for j in 0..6 {
        if d1[j] > 0.0 {
            v_s = v_s.min(vmax[j] / d1[j]);
            a_s = a_s.min(0.5 * amax[j] / d1[j]);
        }
        if d2[j] > 0.0 {
            v_s = v_s.min((0.5 * amax[j] / d2[j]).sqrt());
        }
    }
    if !v_s.is_finite() || !a_s.is_finite() {
        return (0..=n).map(|i| i as f64 * 1e-3).collect();
    }
    let len = n as f64;
    let profile = |v: f64, a: f64| -> Vec<f64> {
        // Trapezoid (or triangle) in s: accelerate at a to v, cruise, decelerate.
        let s_acc = v * v / (2.0 * a);
        let (v_peak, s_acc) = if 2.0 * s_acc > len {
            ((a * len).sqrt(), len / 2.0)
        } else {
            (v, s_acc)
        };
        let t_acc = v_peak / a;
        let t_cruise = (len - 2.0 * s_acc) / v_peak;
        (0..=n)
            .map(|i| {
                let s = i as f64;
                if s <= s_acc {
                    (2.0 * s / a).sqrt()
                } else if s <= len - s_acc {
                    t_acc + (s - s_acc) / v_peak
                } else {
                    let rest = (len - s).max(0.0);
                    2.0 * t_acc + t_cruise - (2.0 * rest / a).sqrt()
                }
            })
            .collect()
    };
    let mut times = profile(v_s, a_s);
    for _ in 0..20 {
        let (vr, ar) = limit_ratios(&times, qs, vmax, amax);
        if vr <= 1.0 && ar <= 1.0 {
            break;
        }
        // Stretching time by k divides speeds by k and accelerations by k².
        let k = vr.max(ar.sqrt()).max(1.0) * 1.02;
        for t in &mut times {
            *t *= k;
        }
    }
    times
}

/// The pieces of a motion one after another (each starts where the one before ends; a piece
/// whose IK took another whole turn of a joint is shifted by that turn), or a discontinuity
/// error if one starts elsewhere.
pub(crate) fn concat(pieces: Vec<JointTrajectory>) -> Result<JointTrajectory, MotionError> {
    let tau = std::f64::consts::TAU;
    let mut out = JointTrajectory::default();
    for mut t in pieces {
        if let (Some(last), Some(first)) = (out.q_rad.last().copied(), t.q_rad.first().copied()) {
            for j in 0..6 {
                let turns = ((last[j] - first[j]) / tau).round();
                if turns != 0.0 {
                    for q in &mut t.q_rad {
                        q[j] += turns * tau;
                    }
                }
                let jump_rad = (last[j] - t.q_rad[0][j]).abs();
                if jump_rad > 1e-6 {
                    return Err(MotionError::Discontinuous {
                        joint: j + 1,
                        jump_rad,
                    });
                }
            }
        }
        out.append(&t);
    }
    Ok(out)
}
