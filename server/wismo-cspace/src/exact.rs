//! The exact check: a joint trajectory against the world's exact obstacle geometry (parry).

use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use wismo_robot::{Iso3, Joints, Robot};

use crate::motion::JointTrajectory;
use crate::robot_arm::link_segments;

/// An obstacle with exact geometry, world frame.
#[derive(Clone)]
pub struct ExactObstacle {
    /// Name (for reports).
    pub name: String,
    /// Pose of the parry shape in the world.
    pub world_from_shape: Iso3,
    /// The shape.
    pub shape: SharedShape,
}

impl std::fmt::Debug for ExactObstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactObstacle")
            .field("name", &self.name)
            .field("world_from_shape", &self.world_from_shape)
            .finish_non_exhaustive()
    }
}

/// One contact found by the exact check.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactHit {
    /// Path parameter (index into the trajectory samples, fractional).
    pub at_sample: f64,
    /// Robot link name.
    pub link: String,
    /// Obstacle name.
    pub obstacle: String,
}

/// Result of [`exact_check`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExactReport {
    /// Configurations tested.
    pub configurations: usize,
    /// Contacts (empty = collision-free).
    pub hits: Vec<ExactHit>,
    /// Smallest distance between any moving link and any obstacle, metres.
    pub min_clearance_m: f64,
    /// Whether the motion *between* the tested configurations is proven free as well: each step
    /// moves no arm point farther than the clearance at its ends allows.
    pub continuous: bool,
}

impl ExactReport {
    /// Whether the trajectory is collision-free (at the tested configurations and in between).
    pub fn is_free(&self) -> bool {
        self.hits.is_empty() && self.continuous
    }
}

/// Checks every configuration along the trajectory's joint path against `obstacles`.
///
/// Links that no arm axis moves (the pedestal) are not checked: they are the robot's own static
/// body. Steps adapt to clearance: with `d` the clearance at a configuration and `lever_m` a bound on
/// any arm point's distance from any joint axis, a step of `Σ|Δq| ≤ d / lever_m` moves no point by
/// more than `d`, so the motion between two configurations with clearances `d_a`, `d_b` is free when
/// the step's displacement bound is below `d_a + d_b`. Steps never exceed `max_step_rad` either.
pub fn exact_check(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    traj: &JointTrajectory,
    max_step_rad: f64,
) -> ExactReport {
    let seg = link_segments(robot);
    let lever_m = 2.5;
    let clearance = |q: &Joints, at: f64, hits: &mut Vec<ExactHit>| -> f64 {
        let mut best = f64::INFINITY;
        for p in robot.placed_shapes(q, gripper_width_m) {
            if seg[p.link] == 0 {
                continue;
            }
            let (shape_from_parry, shape) = p.shape.to_parry();
            let pose = p.world_from_shape * shape_from_parry;
            for o in obstacles {
                let d =
                    query::distance(&pose, shape.as_ref(), &o.world_from_shape, o.shape.as_ref())
                        .unwrap_or(0.0);
                if d <= 0.0 {
                    hits.push(ExactHit {
                        at_sample: at,
                        link: robot.links()[p.link].name.clone(),
                        obstacle: o.name.clone(),
                    });
                }
                best = best.min(d);
            }
        }
        best
    };
    let mut hits = Vec::new();
    let mut configurations = 0;
    let mut min_clearance = f64::INFINITY;
    let mut continuous = true;
    let qs = &traj.q_rad;
    if qs.is_empty() {
        return ExactReport {
            configurations,
            hits,
            min_clearance_m: min_clearance,
            continuous,
        };
    }
    let mut d_prev = clearance(&qs[0], 0.0, &mut hits);
    configurations += 1;
    min_clearance = min_clearance.min(d_prev);
    for i in 0..qs.len().saturating_sub(1) {
        let (qa, qb) = (qs[i], qs[i + 1]);
        let total: f64 = (0..6).map(|j| (qb[j] - qa[j]).abs()).sum();
        let mut s = 0.0;
        while s < 1.0 {
            // Step so the displacement stays below the current clearance (or the cap).
            let room = if d_prev > 0.0 { d_prev / lever_m } else { 1e-4 };
            let ds = if total > 0.0 {
                (room.min(max_step_rad) / total).max(1e-4)
            } else {
                1.0
            };
            let s_next = (s + ds).min(1.0);
            let q: Joints = std::array::from_fn(|j| qa[j] + s_next * (qb[j] - qa[j]));
            let d = clearance(&q, i as f64 + s_next, &mut hits);
            configurations += 1;
            min_clearance = min_clearance.min(d);
            let moved = (s_next - s) * total * lever_m;
            if moved >= d_prev.max(0.0) + d.max(0.0) {
                continuous = false;
            }
            d_prev = d;
            s = s_next;
        }
    }
    ExactReport {
        configurations,
        hits,
        min_clearance_m: min_clearance,
        continuous,
    }
}
