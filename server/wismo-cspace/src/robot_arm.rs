//! Building the planar [`ArmModel`] from a [`Robot`] loaded from its URDF.

use wismo_robot::{Iso3, KinematicState, Point3, Robot, Shape, Shoulder, Vec3};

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

/// The plane frame at J1 = 0: its x and y axes in the world.
struct PlaneFrame {
    x: Vec3,
    y: Vec3,
}

impl PlaneFrame {
    fn of(p: &Point3, f: &PlaneFrame) -> [f64; 3] {
        [p.coords.dot(&f.x), p.coords.dot(&f.y), p.z]
    }
}

/// A link frame of the planar chain: origin and unit direction in the x-z plane.
struct ChainFrame {
    origin: [f64; 2],
    u: [f64; 2],
}

impl ChainFrame {
    fn new(from: [f64; 2], to: [f64; 2]) -> Self {
        let (dx, dz) = (to[0] - from[0], to[1] - from[1]);
        let l = dx.hypot(dz);
        Self {
            origin: from,
            u: [dx / l, dz / l],
        }
    }

    /// `[along, across, y]` of a plane point.
    fn local(&self, p: [f64; 3]) -> [f64; 3] {
        let (dx, dz) = (p[0] - self.origin[0], p[2] - self.origin[1]);
        [
            dx * self.u[0] + dz * self.u[1],
            -dx * self.u[1] + dz * self.u[0],
            p[1],
        ]
    }
}

impl ArmModel {
    /// The planar model of `robot` on its default branch (shoulder front, elbow up, no wrist
    /// flip); see [`ArmModel::from_robot_branch`].
    pub fn from_robot(robot: &Robot, load: Option<Load>) -> Result<Self, ArmModelError> {
        Self::from_robot_branch(robot, load, KinematicState::default())
    }

    /// The planar model of `robot` on `branch`: the chain from the robot's derived
    /// [`wismo_robot::ArmGeometry`] (shoulder, lateral and elbow offsets), link bounds from its
    /// collision shapes (each enclosed by a capsule; J4's links symmetrically about J4's axis;
    /// the hand by a yaw-free envelope over every J6 angle and gripper width, so the table
    /// holds for any hand yaw), joint conventions fitted to its IK and verified against it.
    /// Refuses an arm without a closed form (with the reason) and a branch no probe reaches.
    pub fn from_robot_branch(
        robot: &Robot,
        load: Option<Load>,
        branch: KinematicState,
    ) -> Result<Self, ArmModelError> {
        let fail = |reason: String| ArmModelError::Unsupported {
            robot: robot.name().to_owned(),
            reason,
        };
        let g = robot.arm_geometry().ok_or_else(|| {
            fail(
                robot
                    .closed_form_refusal()
                    .unwrap_or("no closed-form kinematics")
                    .to_owned(),
            )
        })?;
        let q0 = [0.0; 6];
        let poses = robot.link_poses(&q0, 0.0);
        let seg = link_segments(robot);
        // The plane frame at J1 = 0 and the chain's points at the zero configuration, from the
        // IK's own geometry: the plane x axis points where the IK's "front" is.
        let psi0 = g.plane_azimuth_rad(0.0);
        let frame = PlaneFrame {
            x: Vec3::new(psi0.cos(), psi0.sin(), 0.0),
            y: Vec3::new(-psi0.sin(), psi0.cos(), 0.0),
        };
        let w0 = PlaneFrame::of(&robot.wrist_centre(&q0), &frame);
        let (te0, _) = g.planar_angles(&q0);
        let s = [g.shoulder_offset_m, g.shoulder_height_m];
        let e = [
            s[0] + g.upper_arm_m * te0.cos(),
            s[1] + g.upper_arm_m * te0.sin(),
        ];
        let upper_frame = ChainFrame::new(s, e);
        let fore_frame = ChainFrame::new(e, [w0[0], w0[2]]);
        let mut arm = ArmModel {
            branch,
            shoulder_x_m: s[0],
            shoulder_z_m: s[1],
            lateral_m: g.lateral_offset_m,
            upper_arm_m: g.upper_arm_m,
            forearm_m: g.forearm_m,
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
        let frames4 = {
            // J4's axis in the plane frame: through the wrist centre, in the x-z plane.
            let a4 = robot.joint_axes(&q0)[3].1;
            let d = [a4.dot(&frame.x), a4.z];
            let l = d[0].hypot(d[1]);
            [d[0] / l, d[1] / l]
        };
        for (i, link) in robot.links().iter().enumerate() {
            for c in &link.colliders {
                let world_from_shape = poses[i] * c.link_from_shape;
                let (a, b, r) = enclosing_capsule(&c.shape, &world_from_shape);
                let (pa, pb) = (PlaneFrame::of(&a, &frame), PlaneFrame::of(&b, &frame));
                match seg[i] {
                    0 => {
                        arm.pedestal_radius_m = arm
                            .pedestal_radius_m
                            .max(a.x.hypot(a.y).max(b.x.hypot(b.y)) + r);
                        arm.pedestal_top_z_m = arm.pedestal_top_z_m.max(a.z.max(b.z) + r);
                    }
                    1 => arm.column.push(HandBody::Capsule {
                        a_m: pa,
                        b_m: pb,
                        radius_m: r,
                    }),
                    2 => arm.upper_arm.push(AxialCapsule {
                        a_m: upper_frame.local(pa),
                        b_m: upper_frame.local(pb),
                        radius_m: r,
                    }),
                    3 => arm.forearm.push(AxialCapsule {
                        a_m: fore_frame.local(pa),
                        b_m: fore_frame.local(pb),
                        radius_m: r,
                    }),
                    4 => {
                        // Turned by J4: enclose symmetrically about J4's axis through W.
                        let on_axis = |p: [f64; 3]| {
                            let (dx, dy, dz) = (p[0] - w0[0], p[1] - w0[1], p[2] - w0[2]);
                            let t = dx * frames4[0] + dz * frames4[1];
                            let off = (dx - t * frames4[0]).hypot(dz - t * frames4[1]).hypot(dy);
                            (t, off)
                        };
                        let (ta, oa) = on_axis(pa);
                        let (tb, ob) = on_axis(pb);
                        let point =
                            |t: f64| [w0[0] + t * frames4[0], w0[1], w0[2] + t * frames4[1]];
                        arm.forearm.push(AxialCapsule {
                            a_m: fore_frame.local(point(ta)),
                            b_m: fore_frame.local(point(tb)),
                            radius_m: r + oa.max(ob),
                        });
                    }
                    5 => {
                        let c_w =
                            world_from_shape.translation.vector - robot.wrist_centre(&q0).coords;
                        arm.wrist_radius_m = arm
                            .wrist_radius_m
                            .max(c_w.norm() + c.shape.bounding_radius_m());
                    }
                    _ => {}
                }
            }
        }
        // The hand in the hand-down orientation at φ = 0, for both extreme gripper widths. With
        // the tool pose fixed the hand's pose is the same on every branch, so any reachable
        // reference will do.
        let (w_ref, q_ref) = reference_configuration(robot, g)
            .ok_or_else(|| fail("no reachable reference point for the hand".into()))?;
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

    /// Fits signs and offsets of the joint map to the robot's own IK on this branch and
    /// verifies them at every probe.
    fn fit_joint_map(&mut self, robot: &Robot) -> Result<(), String> {
        use std::f64::consts::{FRAC_PI_2, PI};
        let wrap = wismo_robot::math::wrap_angle;
        let (sx, sz) = (self.shoulder_x_m, self.shoulder_z_m);
        let reach = self.upper_arm_m + self.forearm_m;
        let side = match self.branch.shoulder {
            Shoulder::Front => 1.0,
            Shoulder::Back => -1.0,
        };
        // Probes relative to the shoulder, scaled to the arm, on the branch's side; those the
        // joint limits refuse are skipped, and each is tried at the azimuths where J1 may
        // allow it (a back branch turns J1 by half a turn).
        let rel = [
            (0.45, 0.28),
            (0.77, -0.2),
            (0.49, -0.45),
            (0.3, 0.49),
            (0.6, 0.1),
            (0.35, -0.6),
            (0.55, 0.5),
            (0.7, -0.45),
            (0.25, 0.7),
            (0.4, -0.75),
        ];
        struct Probe {
            x: f64,
            z: f64,
            phi: f64,
            q: wismo_robot::Joints,
            angles: [f64; 3],
        }
        let mut samples: Vec<Probe> = Vec::new();
        let mut last_error = String::new();
        for &(dx, dz) in &rel {
            let x = sx + side * dx * reach;
            let z = sz + dz * reach;
            // The probe must lie on the branch's side of J1's axis.
            if side * x <= 1e-6 {
                continue;
            }
            let r = x.hypot(self.lateral_m);
            let Some((te, tf)) = self.planar_ik(x, z) else {
                continue;
            };
            for phi in [0.0, FRAC_PI_2, -FRAC_PI_2, PI] {
                match robot.ik_wrist(&Point3::new(r * phi.cos(), r * phi.sin(), z), self.branch) {
                    Ok(q) => {
                        samples.push(Probe {
                            x,
                            z,
                            phi,
                            q,
                            angles: [te, te - tf, tf - self.joints.hand_elevation_rad],
                        });
                        break;
                    }
                    Err(e) => last_error = e.to_string(),
                }
            }
        }
        if samples.len() < 2 {
            return Err(format!(
                "the branch {} reaches too few probe points within the joint limits ({last_error})",
                self.branch
            ));
        }
        let a = &samples[0];
        let b = samples
            .iter()
            .find(|s| (0..3).all(|k| wrap(s.angles[k] - a.angles[k]).abs() > 1e-3))
            .ok_or("the probes do not separate the joint angles")?;
        for (slot, joint) in [(1usize, 1usize), (2, 2), (3, 4)] {
            let angle = slot - 1;
            let ds = wrap(b.q[joint] - a.q[joint]) / wrap(b.angles[angle] - a.angles[angle]);
            let s = ds.signum();
            self.joints.sign[slot] = s;
            self.joints.offset_rad[slot] = a.q[joint] - s * a.angles[angle];
        }
        // J1: q1 = s1·(φ + δ) + o1, its sign from the first probe turned by a small azimuth.
        let (da, db) = (self.plane_delta_rad(a.x), self.plane_delta_rad(b.x));
        let ra = a.x.hypot(self.lateral_m);
        let mut s1 = 0.0;
        for turn in [0.3f64, -0.3] {
            let phi = a.phi + turn;
            if let Ok(q) = robot.ik_wrist(
                &Point3::new(ra * phi.cos(), ra * phi.sin(), a.z),
                self.branch,
            ) {
                s1 = (wrap(q[0] - a.q[0]) / turn).signum();
                break;
            }
        }
        if s1 == 0.0 {
            return Err("J1 does not turn the arm about its axis".into());
        }
        self.joints.sign[0] = s1;
        self.joints.offset_rad[0] = a.q[0] - s1 * (a.phi + da);
        // J6 holds the hand's yaw (the wrist's azimuth) while the plane frame turns with φ + δ:
        // with q6 = q6_0 + k·δ, k follows from two probes with different δ.
        self.joints.q6_per_delta = if (db - da).abs() > 1e-6 {
            let k = wrap(b.q[5] - a.q[5]) / (db - da);
            if k.is_finite() { k.round() } else { 0.0 }
        } else {
            0.0
        };
        self.joints.q4_q6_rad = [a.q[3], a.q[5] - self.joints.q6_per_delta * da];
        for p in &samples {
            let r = p.x.hypot(self.lateral_m);
            for phi in [p.phi - 0.4, p.phi, p.phi + 0.4] {
                let w = Point3::new(r * phi.cos(), r * phi.sin(), p.z);
                let Ok(q) = robot.ik_wrist(&w, self.branch) else {
                    continue;
                };
                let mine = self
                    .joints_for(phi, r, p.z)
                    .ok_or("probe out of planar reach")?;
                let bad = (0..6).find(|&k| wrap(q[k] - mine[k]).abs() > 1e-6);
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
        // J5 is bounded by the bends at which the hand would touch the forearm.
        let (lo, hi) = self.limits_rad[4];
        let (fold_neg, fold_pos) = self.hand_fold_limits(robot);
        self.limits_rad[4] = (lo.max(-fold_neg), hi.min(fold_pos));
        Ok(())
    }
}

/// A hand-down configuration at φ = 0 on any branch, for the hand's envelope.
fn reference_configuration(
    robot: &Robot,
    g: &wismo_robot::ArmGeometry,
) -> Option<(Point3, wismo_robot::Joints)> {
    let reach = g.upper_arm_m + g.forearm_m;
    for frac in [0.57, 0.45, 0.7, 0.35] {
        for dz in [0.0, 0.2, -0.2] {
            let x = g.shoulder_offset_m + frac * reach;
            let r = x.hypot(g.lateral_offset_m);
            let w = Point3::new(r, 0.0, g.shoulder_height_m + dz * reach);
            for state in KinematicState::all() {
                if let Ok(q) = robot.ik_wrist(&w, state) {
                    return Some((w, q));
                }
            }
        }
    }
    None
}

impl ArmModel {
    /// The J5 bends (below and above zero, as magnitudes) at which the hand first touches the
    /// forearm (over every J6 angle and gripper width), less a margin: cells that would bend
    /// the wrist further are forbidden.
    fn hand_fold_limits(&self, robot: &Robot) -> (f64, f64) {
        let (lo, hi) = self.limits_rad[4];
        let q4 = self.joints.q4_q6_rad[0];
        let widths = [0.0, robot.gripper().max_width_m];
        let fold = |sign: f64, end: f64| {
            let mut bend = 0.0;
            while bend <= end {
                for k in 0..36 {
                    let q6 = -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 36.0;
                    for &w in &widths {
                        let q = [0.0, 0.0, 0.0, q4, sign * bend, q6];
                        if robot.self_collision(&q, w).is_some() {
                            return bend - 0.1;
                        }
                    }
                }
                bend += 0.01;
            }
            end
        };
        (fold(-1.0, -lo), fold(1.0, hi))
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
