//! What the two searches in the exact geometry share (the end motions of [`crate::escape`], the
//! whole motion of [`crate::direct`]): a lattice of wrist positions with the hand pointing down,
//! each node one IK and one exact clearance, edges continuous in the joints, and straight wrist
//! pieces checked continuously.

use wismo_robot::math::wrap_angle;
use wismo_robot::{Joints, KinematicState, Point3, Robot};

use crate::bounds::RobotBounds;
use crate::branch::{ClearanceProbe, check_free_motion};
use crate::motion::{JointTrajectory, MotionOptions, Waypoint, trajectory};
use crate::obstacle::ExactObstacle;
use wismo_robot::Cyl;

/// A lattice node: steps from the search's origin along x, y and z.
pub(crate) type Key = [i32; 3];

/// Edges out of a near contact that the continuous exact check may prove, per search, where the
/// sum of the nodes' clearances says nothing (a contact a millimetre away).
pub(crate) const MAX_EXACT_EDGES: usize = 60;

/// Paths whose exact check failed on an edge, struck out and searched again, per search.
pub(crate) const MAX_REPAIRS: usize = 8;

/// What a node beyond the end zone keeps above the padding, metres. A path that runs along a
/// surface at exactly the padding passes a few micrometres closer between its nodes (a straight
/// (r, φ, z) piece bows, the links move on arcs), so every one of its edges fails the exact
/// check and the search strikes them out one by one; a node this much farther away has edges
/// that hold.
pub(crate) const NODE_MARGIN_M: f64 = 1e-3;

/// The largest joint step between neighbouring nodes (larger: an IK branch jump).
const MAX_JOINT_STEP_RAD: f64 = 0.3;

/// The wrist position of node `k` on the lattice of spacing `h_m` around `origin` (the origin
/// itself at `[0, 0, 0]`), φ unwrapped next to the origin's.
pub(crate) fn lattice_point(origin: Cyl, h_m: f64, k: Key) -> Cyl {
    if k == [0, 0, 0] {
        return origin;
    }
    let o = origin.to_xyz();
    let mut c = Cyl::from_xyz([
        o[0] + h_m * f64::from(k[0]),
        o[1] + h_m * f64::from(k[1]),
        o[2] + h_m * f64::from(k[2]),
    ]);
    c.phi_rad = origin.phi_rad + wrap_angle(c.phi_rad - origin.phi_rad);
    c
}

/// The 26 neighbours of `k`.
pub(crate) fn neighbours(k: Key) -> impl Iterator<Item = Key> {
    (-1..=1).flat_map(move |dz| {
        (-1..=1).flat_map(move |dy| {
            (-1..=1)
                .filter(move |&dx| dx != 0 || dy != 0 || dz != 0)
                .map(move |dx| [k[0] + dx, k[1] + dy, k[2] + dz])
        })
    })
}

/// Whether two nodes' configurations are close enough in every joint to be one motion.
pub(crate) fn continuous(a: &Joints, b: &Joints) -> bool {
    (0..6).all(|j| wrap_angle(b[j] - a[j]).abs() <= MAX_JOINT_STEP_RAD)
}

/// What the exact searches check against: the robot, the exact obstacles, the floor, and the
/// map's safety padding (metres) a motion keeps beyond the end zone.
#[derive(Clone, Copy)]
pub(crate) struct SearchWorld<'a> {
    pub robot: &'a Robot,
    pub obstacles: &'a [ExactObstacle],
    pub gripper_width_m: f64,
    pub floor_z_m: f64,
    pub padding_m: f64,
}

impl<'a> SearchWorld<'a> {
    /// The exact world on `branch`.
    pub(crate) fn on(&self, branch: KinematicState) -> ExactWorld<'a> {
        ExactWorld::new(
            self.robot,
            self.obstacles,
            self.gripper_width_m,
            self.floor_z_m,
            branch,
        )
    }
}

/// The exact world as the searches see it: the robot on one branch, the obstacles, the floor.
pub(crate) struct ExactWorld<'a> {
    robot: &'a Robot,
    obstacles: &'a [ExactObstacle],
    gripper_width_m: f64,
    floor_z_m: f64,
    branch: KinematicState,
    probe: ClearanceProbe<'a>,
    /// Each moving primitive's levers ([`crate::bounds::ColliderBound::lever_m`]).
    levers: Vec<[f64; 6]>,
}

impl<'a> ExactWorld<'a> {
    pub(crate) fn new(
        robot: &'a Robot,
        obstacles: &'a [ExactObstacle],
        gripper_width_m: f64,
        floor_z_m: f64,
        branch: KinematicState,
    ) -> Self {
        Self {
            robot,
            obstacles,
            gripper_width_m,
            floor_z_m,
            branch,
            probe: ClearanceProbe::new(robot, gripper_width_m, obstacles, floor_z_m),
            levers: RobotBounds::new(robot, gripper_width_m)
                .colliders
                .iter()
                .map(|c| c.lever_m)
                .collect(),
        }
    }

    /// A bound on how far any point of the arm moves on the joint-linear motion from `a` to `b`,
    /// metres (`Σ_j |Δq_j|` times the primitive's lever about axis j, the largest over the
    /// primitives).
    pub(crate) fn sweep_bound_m(&self, a: &Joints, b: &Joints) -> f64 {
        self.levers
            .iter()
            .map(|l| {
                (0..6)
                    .map(|j| wrap_angle(b[j] - a[j]).abs() * l[j])
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    }

    /// The configuration with the wrist at `p` and the hand pointing down, yawed `yaw_offset_rad`
    /// from φ, and its exact clearance, if the branch reaches it and the clearance exceeds
    /// `need_m`.
    pub(crate) fn node(&self, p: &Cyl, yaw_offset_rad: f64, need_m: f64) -> Option<(Joints, f64)> {
        let wrist = Point3::from(p.to_xyz());
        let q = self
            .robot
            .ik_tool(
                &tool_at(self.robot, &wrist, p.phi_rad + yaw_offset_rad),
                self.branch,
            )
            .ok()?;
        let d = self.probe.clearance_m(&q);
        (d > need_m).then_some((q, d))
    }

    /// The straight wrist pieces through `pts` (each with its yaw offset, turning from one to
    /// the next), at rest at every point. Each point's φ is taken on the turn nearest the
    /// previous point's: lattice points are unwrapped around the search's origin, and a path
    /// that goes round the base the long way crosses the seam opposite it, where φ of two
    /// neighbouring nodes differs by a whole turn (a piece through it would sweep the wrist all
    /// the way round).
    pub(crate) fn piece(&self, pts: &[(Cyl, f64)]) -> Option<JointTrajectory> {
        let (first, last) = (pts.first()?, pts.last()?);
        let opts = MotionOptions {
            yaw_offset_rad: (first.1, last.1),
            branch: self.branch,
            ..MotionOptions::default()
        };
        let mut waypoints: Vec<Waypoint> = Vec::with_capacity(pts.len());
        for &(mut wrist, _) in pts {
            if let Some(prev) = waypoints.last() {
                wrist.phi_rad = prev.wrist.phi_rad + wrap_angle(wrist.phi_rad - prev.wrist.phi_rad);
            }
            waypoints.push(Waypoint { wrist });
        }
        trajectory(self.robot, &waypoints, &opts).ok()
    }

    /// The least exact clearance of the motion through `pts` ([`ExactWorld::piece`]), if it is
    /// exactly free (obstacles, floor, pedestal, self-contact, continuously) and keeps more than
    /// `need_m`.
    pub(crate) fn piece_clearance(&self, pts: &[(Cyl, f64)], need_m: f64) -> Option<f64> {
        let traj = self.piece(pts)?;
        let report = check_free_motion(
            self.robot,
            self.gripper_width_m,
            self.obstacles,
            self.floor_z_m,
            &traj,
            0.01,
        );
        (report.is_free() && report.min_clearance_m > need_m).then_some(report.min_clearance_m)
    }
}

/// Distance between two points, metres.
/// The path of a best-first search to `end`, from the node with no predecessor: `best` holds
/// each reached node's cost and predecessor.
pub(crate) fn back_chain<K: Copy + Eq + std::hash::Hash>(
    best: &std::collections::HashMap<K, (f64, Option<K>)>,
    end: K,
) -> Vec<K> {
    let mut chain = vec![end];
    let mut at = end;
    while let Some(p) = best.get(&at).and_then(|b| b.1) {
        chain.push(p);
        at = p;
    }
    chain.reverse();
    chain
}

pub(crate) fn xyz_dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The tool pose whose wrist centre is `wrist` with the hand pointing down, yawed by `yaw_rad`.
pub(crate) fn tool_at(robot: &Robot, wrist: &Point3, yaw_rad: f64) -> wismo_robot::Iso3 {
    let rot = wismo_robot::math::hand_down(yaw_rad);
    wismo_robot::Iso3::from_parts(
        (wrist.coords - rot * robot.wrist_in_tool().coords).into(),
        rot,
    )
}
