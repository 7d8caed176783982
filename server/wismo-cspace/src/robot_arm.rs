//! Building the planar [`ArmModel`] from a [`Robot`] loaded from its URDF.

use wismo_robot::{Iso3, KinematicState, Point3, Robot, Shape, Vec3};

use crate::arm::{ArmModel, AxialCapsule, HandBody, JointMap};

/// Why a robot cannot be used for the c-space.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmModelError {
    /// The robot lacks a property the c-space relies on.
    #[error("robot `{robot}` does not fit the (r, φ, z) c-space: {reason}")]
    Unsupported {
        /// Robot name.
        robot: String,
        /// What is wrong.
        reason: String,
    },
}

/// A load held in the gripper: a box in the tool frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Load {
    /// Box centre in the tool frame, metres.
    pub centre_in_tool_m: Vec3,
    /// Half extents, metres.
    pub half_extents_m: Vec3,
}

/// The capsule enclosing a shape, as world endpoints and radius.
fn enclosing_capsule(shape: &Shape, world_from_shape: &Iso3) -> (Point3, Point3, f64) {
    let (a, b, r) = match *shape {
        Shape::Capsule {
            radius_m,
            half_length_m,
        }
        | Shape::Cylinder {
            radius_m,
            half_length_m,
        } => (
            Vec3::new(0.0, 0.0, -half_length_m),
            Vec3::new(0.0, 0.0, half_length_m),
            radius_m,
        ),
        Shape::Box { half_extents_m: h } => {
            let (axis, r) = if h.x >= h.y && h.x >= h.z {
                (Vec3::new(h.x, 0.0, 0.0), h.y.hypot(h.z))
            } else if h.y >= h.z {
                (Vec3::new(0.0, h.y, 0.0), h.x.hypot(h.z))
            } else {
                (Vec3::new(0.0, 0.0, h.z), h.x.hypot(h.y))
            };
            (-axis, axis, r)
        }
        Shape::Sphere { radius_m } => (Vec3::zeros(), Vec3::zeros(), radius_m),
    };
    (
        world_from_shape * Point3::from(a),
        world_from_shape * Point3::from(b),
        r,
    )
}

/// Points whose hull (inflated by the returned radius) contains the shape; used for the hand's
/// yaw-free envelope.
fn hull_points(shape: &Shape, world_from_shape: &Iso3) -> (Vec<Point3>, f64) {
    match *shape {
        Shape::Box { half_extents_m: h } => {
            let mut pts = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        pts.push(world_from_shape * Point3::new(sx * h.x, sy * h.y, sz * h.z));
                    }
                }
            }
            (pts, 0.0)
        }
        _ => {
            let (a, b, r) = enclosing_capsule(shape, world_from_shape);
            (vec![a, b], r)
        }
    }
}

/// For each link, the deepest arm axis that moves it (0 = static, 1 = J1, …, 6 = J6).
pub(crate) fn link_segments(robot: &Robot) -> Vec<usize> {
    let q0 = [0.0; 6];
    let p0 = robot.link_poses(&q0, 0.0);
    let mut seg = vec![0; p0.len()];
    for j in 0..6 {
        let mut q = q0;
        q[j] = 0.3;
        let p = robot.link_poses(&q, 0.0);
        for (i, (a, b)) in p0.iter().zip(&p).enumerate() {
            if (a.translation.vector - b.translation.vector).norm() > 1e-9
                || a.rotation.angle_to(&b.rotation) > 1e-9
            {
                seg[i] = j + 1;
            }
        }
    }
    seg
}

impl ArmModel {
    /// The planar model of `robot`: lengths from its kinematics, link bounds from its collision
    /// shapes (each enclosed by a capsule; the hand by a yaw-free envelope over every J6 angle and
    /// gripper width, so the table holds for any hand yaw), joint conventions fitted to its IK.
    pub fn from_robot(robot: &Robot, load: Option<Load>) -> Result<Self, ArmModelError> {
        let fail = |reason: String| ArmModelError::Unsupported {
            robot: robot.name().to_owned(),
            reason,
        };
        let q0 = [0.0; 6];
        let poses = robot.link_poses(&q0, 0.0);
        let seg = link_segments(robot);
        let first = |k: usize| {
            seg.iter()
                .position(|&s| s == k)
                .ok_or_else(|| fail(format!("no link moved by J{k}")))
        };
        let s = poses[first(2)?].translation.vector;
        let e = poses[first(3)?].translation.vector;
        let w = robot.wrist_centre(&q0).coords;
        if s.x.hypot(s.y) > 1e-6 {
            return Err(fail("J2 is not on J1's axis (shoulder offset)".into()));
        }
        let l1 = (e - s).norm();
        let l2 = (w - e).norm();
        let u = (e - s) / l1;
        let v = (w - e) / l2;
        let mut arm = ArmModel {
            shoulder_z_m: s.z,
            upper_arm_m: l1,
            forearm_m: l2,
            upper_arm: Vec::new(),
            forearm: Vec::new(),
            wrist_radius_m: 0.0,
            hand: Vec::new(),
            column: Vec::new(),
            pedestal_radius_m: 0.0,
            pedestal_top_z_m: 0.0,
            floor_z_m: 0.0,
            joints: JointMap::default(),
            limits_rad: [(0.0, 0.0); 6],
            max_speed_rad_s: [0.0; 6],
            max_accel_rad_s2: [0.0; 6],
            reach_margin_m: 0.01,
        };
        for (i, link) in robot.links().iter().enumerate() {
            for c in &link.colliders {
                let world_from_shape = poses[i] * c.link_from_shape;
                let (a, b, r) = enclosing_capsule(&c.shape, &world_from_shape);
                let axial = |origin: Vec3, axis: Vec3| {
                    let ts = [
                        (a.coords - origin).dot(&axis),
                        (b.coords - origin).dot(&axis),
                    ];
                    let perp = [
                        (a.coords - origin - axis * ts[0]).norm(),
                        (b.coords - origin - axis * ts[1]).norm(),
                    ];
                    AxialCapsule {
                        t0_m: ts[0].min(ts[1]),
                        t1_m: ts[0].max(ts[1]),
                        radius_m: r + perp[0].max(perp[1]),
                    }
                };
                match seg[i] {
                    0 => {
                        arm.pedestal_radius_m = arm
                            .pedestal_radius_m
                            .max(a.x.hypot(a.y).max(b.x.hypot(b.y)) + r);
                        arm.pedestal_top_z_m = arm.pedestal_top_z_m.max(a.z.max(b.z) + r);
                    }
                    1 => arm.column.push(HandBody::Capsule {
                        a_m: [a.x, a.y, a.z],
                        b_m: [b.x, b.y, b.z],
                        radius_m: r,
                    }),
                    2 => arm.upper_arm.push(axial(s, u)),
                    3 | 4 => arm.forearm.push(axial(e, v)),
                    5 => {
                        let c_w = world_from_shape.translation.vector - w;
                        arm.wrist_radius_m = arm
                            .wrist_radius_m
                            .max(c_w.norm() + c.shape.bounding_radius_m());
                    }
                    _ => {}
                }
            }
        }
        // The hand in the hand-down orientation at φ = 0, for both extreme gripper widths.
        let w_ref = Point3::new(0.7, 0.0, arm.shoulder_z_m);
        let q_ref = robot
            .ik_wrist(&w_ref, KinematicState::default())
            .map_err(|e| fail(format!("IK at a reference point: {e}")))?;
        for width in [0.0, robot.gripper().max_width_m] {
            let placed = robot.placed_shapes(&q_ref, width);
            for p in placed.iter().filter(|p| seg[p.link] == 6) {
                let (pts, r) = hull_points(&p.shape, &p.world_from_shape);
                arm.hand.push(yaw_free_envelope(&pts, r, &w_ref));
            }
        }
        if let Some(load) = load {
            let world_from_tool = robot.tool_pose(&q_ref);
            let world_from_load = world_from_tool
                * Iso3::translation(
                    load.centre_in_tool_m.x,
                    load.centre_in_tool_m.y,
                    load.centre_in_tool_m.z,
                );
            let (pts, r) = hull_points(
                &Shape::Box {
                    half_extents_m: load.half_extents_m,
                },
                &world_from_load,
            );
            arm.hand.push(yaw_free_envelope(&pts, r, &w_ref));
        }
        for (k, j) in robot.joints().iter().enumerate() {
            arm.limits_rad[k] = (j.lower_rad, j.upper_rad);
            arm.max_speed_rad_s[k] = j.max_velocity_rad_s;
            arm.max_accel_rad_s2[k] = j.max_acceleration_rad_s2;
        }
        arm.fit_joint_map(robot).map_err(fail)?;
        Ok(arm)
    }

    /// Fits signs and offsets of the joint map to the robot's own IK and verifies them.
    fn fit_joint_map(&mut self, robot: &Robot) -> Result<(), String> {
        let sz = self.shoulder_z_m;
        let probes = [
            (0.55, sz + 0.35),
            (0.95, sz - 0.25),
            (0.6, sz - 0.55),
            (0.3, sz + 0.6),
        ];
        let mut samples = Vec::new();
        for &(x, z) in &probes {
            let q = robot
                .ik_wrist(&Point3::new(x, 0.0, z), KinematicState::default())
                .map_err(|e| format!("IK probe at ({x}, {z}): {e}"))?;
            let (te, tf) = self.planar_ik(x, z).ok_or("probe out of planar reach")?;
            samples.push((q, [te, te - tf, tf - self.joints.hand_elevation_rad]));
        }
        let (qa, aa) = samples[0];
        let (qb, ab) = samples[1];
        for (slot, joint) in [(1usize, 1usize), (2, 2), (3, 4)] {
            let angle = slot - 1;
            let s = ((qb[joint] - qa[joint]) / (ab[angle] - aa[angle])).signum();
            self.joints.sign[slot] = s;
            self.joints.offset_rad[slot] = qa[joint] - s * aa[angle];
        }
        self.joints.sign[0] = 1.0;
        self.joints.offset_rad[0] = 0.0;
        self.joints.q4_q6_rad = [qa[3], qa[5]];
        for &(x, z) in &probes {
            for phi in [-1.0f64, 0.5] {
                let p = Point3::new(x * phi.cos(), x * phi.sin(), z);
                let q = robot
                    .ik_wrist(&p, KinematicState::default())
                    .map_err(|e| e.to_string())?;
                let mine = self
                    .joints_for(phi, x, z)
                    .ok_or("probe out of planar reach")?;
                let bad =
                    (0..6).find(|&k| (wismo_robot::math::wrap_angle(q[k] - mine[k])).abs() > 1e-6);
                if let Some(k) = bad {
                    return Err(format!(
                        "joint J{} does not follow the planar model: IK {:.4}, model {:.4}",
                        k + 1,
                        q[k],
                        mine[k]
                    ));
                }
            }
        }
        // The IK's default branch keeps J5 ≥ 0; near 0 the wrist is singular, so the c-space
        // keeps a small margin and never asks the IK to switch branches.
        let (lo, hi) = self.limits_rad[4];
        self.limits_rad[4] = (lo.max(0.05), hi.min(self.hand_fold_limit(robot)));
        Ok(())
    }
}

impl ArmModel {
    /// The J5 bend at which the hand first touches the forearm (over every J6 angle and gripper
    /// width), less a margin: cells that would bend the wrist further are forbidden.
    fn hand_fold_limit(&self, robot: &Robot) -> f64 {
        let (_, hi) = self.limits_rad[4];
        let q4 = self.joints.q4_q6_rad[0];
        let widths = [0.0, robot.gripper().max_width_m];
        let mut q5 = 0.0;
        while q5 <= hi {
            for k in 0..36 {
                let q6 = -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 36.0;
                for &w in &widths {
                    let q = [0.0, 0.0, 0.0, q4, q5, q6];
                    if robot.self_collision(&q, w).is_some() {
                        return q5 - 0.1;
                    }
                }
            }
            q5 += 0.01;
        }
        hi
    }
}

/// A box about the vertical tool axis through `w` that contains the points (inflated by `r`)
/// turned by any yaw: the hand may yaw freely without leaving it.
fn yaw_free_envelope(pts: &[Point3], r: f64, w: &Point3) -> HandBody {
    let mut rad = 0.0f64;
    let mut z_lo = f64::INFINITY;
    let mut z_hi = f64::NEG_INFINITY;
    for p in pts {
        rad = rad.max((p.x - w.x).hypot(p.y - w.y) + r);
        z_lo = z_lo.min(p.z - w.z - r);
        z_hi = z_hi.max(p.z - w.z + r);
    }
    HandBody::Cuboid {
        centre_m: [0.0, 0.0, 0.5 * (z_lo + z_hi)],
        half_m: [rad, rad, 0.5 * (z_hi - z_lo)],
    }
}
