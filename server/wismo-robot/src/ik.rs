//! Inverse kinematics: closed form for PUMA-type arms without offsets (the MANUTEC r3), and a
//! damped least-squares fallback for other 6R arms with a spherical wrist.
//!
//! Both work in the product-of-exponentials form: with `a_i` the world axis directions at the
//! zero configuration, `R(q) = Rot(a1,q1)…Rot(a6,q6)·R(0)`, independent of how the URDF happens
//! to orient its link frames.

use crate::math::{Mat3, Point3, Rot3, Vec3, rot_y, rot_z, wrap_angle};
use crate::{Joints, Robot};

/// Which side of J1's axis the wrist centre is on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Shoulder {
    /// In front: the wrist centre lies along `J2 axis × J1 axis`.
    #[default]
    Front,
    /// Reaching over the back.
    Back,
}

/// Whether the elbow (J3) lies above or below the line from the shoulder to the wrist centre.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Elbow {
    /// Above the shoulder–wrist line.
    #[default]
    Up,
    /// Below it.
    Down,
}

/// The wrist branch: the sign of J5.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Wrist {
    /// J5 ≥ 0.
    #[default]
    NoFlip,
    /// J5 < 0.
    Flip,
}

/// The kinematic state (branch) of a configuration. Together with a wrist-centre position and
/// the fixed hand orientation it determines the arm's shape uniquely.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct KinematicState {
    /// Shoulder branch.
    pub shoulder: Shoulder,
    /// Elbow branch.
    pub elbow: Elbow,
    /// Wrist branch.
    pub wrist: Wrist,
}

impl KinematicState {
    /// All eight branches, in a fixed order.
    pub fn all() -> [KinematicState; 8] {
        let mut out = [KinematicState::default(); 8];
        let mut k = 0;
        for shoulder in [Shoulder::Front, Shoulder::Back] {
            for elbow in [Elbow::Up, Elbow::Down] {
                for wrist in [Wrist::NoFlip, Wrist::Flip] {
                    out[k] = KinematicState {
                        shoulder,
                        elbow,
                        wrist,
                    };
                    k += 1;
                }
            }
        }
        out
    }
}

/// Why a target has no inverse-kinematics solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The wrist centre is farther from the shoulder than the arm reaches.
    #[error(
        "out of reach: wrist centre {distance_m:.3} m from the shoulder, arm reaches {max_m:.3} m"
    )]
    OutOfReach {
        /// Shoulder-to-wrist distance asked for.
        distance_m: f64,
        /// The most the arm reaches.
        max_m: f64,
    },
    /// The wrist centre is closer to the shoulder than the folded arm allows.
    #[error(
        "too close: wrist centre {distance_m:.3} m from the shoulder, at least {min_m:.3} m needed"
    )]
    TooClose {
        /// Shoulder-to-wrist distance asked for.
        distance_m: f64,
        /// The least the arm allows.
        min_m: f64,
    },
    /// The solution of the requested branch violates a joint limit.
    #[error("joint J{} at {value_rad:.4} rad is outside [{lower_rad:.4}, {upper_rad:.4}]", joint + 1)]
    JointLimit {
        /// Index of the joint, 0 = J1.
        joint: usize,
        /// The value the solution needs.
        value_rad: f64,
        /// Lower limit.
        lower_rad: f64,
        /// Upper limit.
        upper_rad: f64,
    },
    /// The numeric solver found no solution of the requested branch.
    #[error("numeric inverse kinematics did not converge (residual {residual:.3e})")]
    NoConvergence {
        /// The smallest residual reached.
        residual: f64,
    },
    /// The target has a NaN or infinite coordinate.
    #[error("target is not finite")]
    NonFinite,
}

/// Geometry of an arm the closed form applies to, measured from the URDF at zero configuration.
#[derive(Clone, Debug)]
pub(crate) struct ClosedForm {
    /// Axis signs: axis i is `sign[i]` times world z (J1, J4, J6) or world y (J2, J3, J5).
    sign: [f64; 6],
    /// Height of the shoulder (J2 axis) above the floor.
    shoulder_z_m: f64,
    /// Shoulder to elbow (J2 → J3).
    upper_arm_m: f64,
    /// Elbow to wrist centre (J3 → wrist centre).
    forearm_m: f64,
    /// Tool orientation at zero configuration.
    tool_rot_zero: Rot3,
}

impl ClosedForm {
    /// Detects a PUMA-type arm without offsets: at zero configuration J1 is the world z axis,
    /// J2, J3, J5 are parallel to world y in the plane x = 0, J4 and J6 lie on the z axis and
    /// the arm points straight up.
    pub(crate) fn detect(robot: &Robot) -> Option<ClosedForm> {
        let zero = [0.0; 6];
        let frames = robot.joint_frames(&zero);
        let tol = 1e-9;
        let mut sign = [0.0; 6];
        for (i, (origin, axis)) in frames.iter().enumerate() {
            let along = if matches!(i, 0 | 3 | 5) {
                Vec3::z()
            } else {
                Vec3::y()
            };
            let d = axis.dot(&along);
            if (d.abs() - 1.0).abs() > tol {
                return None;
            }
            sign[i] = d.signum();
            let on_line = if matches!(i, 0 | 3 | 5) {
                origin.x.abs() < tol && origin.y.abs() < tol
            } else {
                origin.x.abs() < tol
            };
            if !on_line {
                return None;
            }
        }
        let wrist = robot.wrist_centre(&zero);
        if wrist.x.abs() > tol || wrist.y.abs() > tol {
            return None;
        }
        let shoulder_z_m = frames[1].0.z;
        let upper_arm_m = frames[2].0.z - shoulder_z_m;
        let forearm_m = wrist.z - frames[2].0.z;
        if upper_arm_m <= tol || forearm_m <= tol {
            return None;
        }
        Some(ClosedForm {
            sign,
            shoulder_z_m,
            upper_arm_m,
            forearm_m,
            tool_rot_zero: robot.tool_pose(&zero).rotation,
        })
    }

    pub(crate) fn solve(
        &self,
        robot: &Robot,
        wrist: &Point3,
        world_from_tool_rot: &Rot3,
        state: KinematicState,
    ) -> Result<Joints, IkError> {
        let s = &self.sign;
        // Front means the wrist lies along `J2 axis × J1 axis` = s1·s2·x', where x' is the
        // in-plane horizontal axis (cos θ1, sin θ1, 0). ρ is the wrist's coordinate along x'.
        let azimuth = wrist.y.atan2(wrist.x);
        let r = wrist.x.hypot(wrist.y);
        let along_azimuth = (s[0] * s[1] > 0.0) == (state.shoulder == Shoulder::Front);
        let (theta1, rho) = if along_azimuth {
            (azimuth, r)
        } else {
            (wrap_angle(azimuth + std::f64::consts::PI), -r)
        };
        let zeta = wrist.z - self.shoulder_z_m;
        let (a2, d4) = (self.upper_arm_m, self.forearm_m);
        let dist2 = rho * rho + zeta * zeta;
        let dist = dist2.sqrt();
        let c3 = (dist2 - a2 * a2 - d4 * d4) / (2.0 * a2 * d4);
        if c3 > 1.0 {
            return Err(IkError::OutOfReach {
                distance_m: dist,
                max_m: a2 + d4,
            });
        }
        if c3 < -1.0 {
            return Err(IkError::TooClose {
                distance_m: dist,
                min_m: (a2 - d4).abs(),
            });
        }
        // Elbow up puts J3 above the shoulder–wrist line. In the plane (ρ, ζ), θ3 > 0 bends the
        // forearm towards +ρ, which lifts the elbow when the wrist lies at ρ > 0, and lowers it
        // at ρ < 0 — hence the sign of ρ (the rotation sense also flips with s2·s3 below).
        let plane_sign = if rho >= 0.0 { 1.0 } else { -1.0 };
        let up = match state.elbow {
            Elbow::Up => 1.0,
            Elbow::Down => -1.0,
        };
        let theta3 = up * plane_sign * c3.clamp(-1.0, 1.0).acos();
        let theta2 = rho.atan2(zeta) - (d4 * theta3.sin()).atan2(a2 + d4 * theta3.cos());

        // The world rotations are Rz(θ1)·Ry(θ2')·Ry(θ3')… with θ' = the rotation about world
        // y, which for J2 = s2·y is s2·q2; our planar θ2, θ3 are rotations about the in-plane
        // normal y' = Rz(θ1)·y, so θ' = θ.
        let r03 = rot_z(theta1) * rot_y(theta2 + theta3);
        let m = (r03.inverse() * world_from_tool_rot * self.tool_rot_zero.inverse())
            .to_rotation_matrix();
        let (a, b, c) = zyz(m.matrix(), state.wrist, s[4]);
        let theta = [theta1, theta2, theta3, a, b, c];
        let mut q = [0.0; 6];
        for i in 0..6 {
            // Rotation θ about s·axis is rotation s·θ about the axis: q_i = s_i·θ_i.
            q[i] = fit_limits(robot, i, wrap_angle(s[i] * theta[i]));
        }
        // For the Rz(θ1)·Ry(…) product above, J2 and J3 rotate about the same world axis
        // s2·y' = s3·y'; a sign mismatch between them is folded in by q_i = s_i·θ_i.
        robot.check_limits(&q)?;
        Ok(q)
    }
}

/// ZYZ Euler angles `(a, b, c)` with `M = Rz(a)·Ry(b)·Rz(c)`, on the requested wrist branch
/// (`q5 = s5·b ≥ 0` for no flip).
fn zyz(m: &Mat3, wrist: Wrist, s5: f64) -> (f64, f64, f64) {
    let sb = m[(0, 2)].hypot(m[(1, 2)]);
    let mut b = sb.atan2(m[(2, 2)]);
    let mut a = if sb > 1e-12 {
        m[(1, 2)].atan2(m[(0, 2)])
    } else {
        0.0
    };
    let want_positive_q5 = wrist == Wrist::NoFlip;
    if (s5 * b >= 0.0) != want_positive_q5 && sb > 1e-12 {
        a += std::f64::consts::PI;
        b = -b;
    }
    // c from the remainder, which is exact even at the singular b = 0 or π.
    let rest = (rot_y(b).inverse() * rot_z(a).inverse())
        .to_rotation_matrix()
        .matrix()
        * m;
    let c = rest[(1, 0)].atan2(rest[(0, 0)]);
    (wrap_angle(a), b, c)
}

/// Brings a revolute joint value into its limits by a whole turn where the range allows it.
fn fit_limits(robot: &Robot, joint: usize, q: f64) -> f64 {
    let j = &robot.joints()[joint];
    let tau = std::f64::consts::TAU;
    for candidate in [q, q - tau, q + tau] {
        if candidate >= j.lower_rad && candidate <= j.upper_rad {
            return candidate;
        }
    }
    q
}

/// The kinematic state of configuration `q` (see [`Shoulder`], [`Elbow`], [`Wrist`]).
pub fn kinematic_state(robot: &Robot, q: &Joints) -> KinematicState {
    let frames = robot.joint_frames(q);
    let wrist = robot.wrist_centre(q);
    let j1 = frames[0].1;
    let (shoulder_pt, j2) = frames[1];
    let elbow_pt = frames[2].0;
    let forward = j2.cross(&j1);
    let to_wrist = wrist - shoulder_pt;
    let shoulder = if to_wrist.dot(&forward) >= 0.0 {
        Shoulder::Front
    } else {
        Shoulder::Back
    };
    // The in-plane normal to the shoulder–wrist line that points up.
    let mut n = j2.cross(&to_wrist);
    if n.z < 0.0 {
        n = -n;
    }
    let elbow = if (elbow_pt - shoulder_pt).dot(&n) >= 0.0 {
        Elbow::Up
    } else {
        Elbow::Down
    };
    let wrist = if q[4] >= 0.0 {
        Wrist::NoFlip
    } else {
        Wrist::Flip
    };
    KinematicState {
        shoulder,
        elbow,
        wrist,
    }
}

/// Damped least squares on wrist-centre position and tool orientation, from seeds chosen for
/// the requested branch; deterministic (fixed seeds and iteration counts).
pub(crate) fn solve_numeric(
    robot: &Robot,
    wrist: &Point3,
    world_from_tool_rot: &Rot3,
    state: KinematicState,
) -> Result<Joints, IkError> {
    let azimuth = wrist.y.atan2(wrist.x);
    let mut best_residual = f64::INFINITY;
    let mut limit_error = None;
    let pi = std::f64::consts::PI;
    for q1 in [
        azimuth,
        azimuth + pi,
        azimuth + pi / 2.0,
        azimuth - pi / 2.0,
    ] {
        for q2 in [0.4, -0.4] {
            for q3 in [1.2, -1.2] {
                for q5 in [1.0, -1.0] {
                    let seed = [wrap_angle(q1), q2, q3, 0.0, q5, 0.0];
                    let (q, residual) = newton(robot, seed, wrist, world_from_tool_rot);
                    best_residual = best_residual.min(residual);
                    if residual > 1e-11 {
                        continue;
                    }
                    let mut q = q;
                    for (i, v) in q.iter_mut().enumerate() {
                        *v = fit_limits(robot, i, wrap_angle(*v));
                    }
                    if kinematic_state(robot, &q) != state {
                        continue;
                    }
                    match robot.check_limits(&q) {
                        Ok(()) => return Ok(q),
                        Err(e) => limit_error = limit_error.or(Some(e)),
                    }
                }
            }
        }
    }
    Err(limit_error.unwrap_or(IkError::NoConvergence {
        residual: best_residual,
    }))
}

fn pose_error(robot: &Robot, q: &Joints, wrist: &Point3, rot: &Rot3) -> nalgebra::Vector6<f64> {
    let dp = wrist - robot.wrist_centre(q);
    let dr = (rot * robot.tool_pose(q).rotation.inverse()).scaled_axis();
    nalgebra::Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

fn newton(robot: &Robot, seed: Joints, wrist: &Point3, rot: &Rot3) -> (Joints, f64) {
    let mut q = seed;
    let mut err = pose_error(robot, &q, wrist, rot);
    for _ in 0..100 {
        if err.norm() < 1e-13 {
            break;
        }
        let mut jac = nalgebra::Matrix6::<f64>::zeros();
        let h = 1e-7;
        for i in 0..6 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            // The error decreases as the configuration approaches the target, so the Jacobian
            // of the pose is minus the derivative of the error.
            let col = (pose_error(robot, &qm, wrist, rot) - pose_error(robot, &qp, wrist, rot))
                / (2.0 * h);
            jac.set_column(i, &col);
        }
        let lambda2 = if err.norm() > 1e-3 { 1e-4 } else { 1e-12 };
        let jjt = jac * jac.transpose() + nalgebra::Matrix6::identity() * lambda2;
        let Some(step) = jjt.lu().solve(&err) else {
            break;
        };
        let dq = jac.transpose() * step;
        let scale = (0.5 / dq.norm()).min(1.0);
        for i in 0..6 {
            q[i] += dq[i] * scale;
        }
        err = pose_error(robot, &q, wrist, rot);
    }
    (q, err.norm())
}
