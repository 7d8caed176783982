//! Inverse kinematics: closed form for 6R arms with a spherical wrist, a vertical J1 and J2, J3
//! parallel to each other (PUMA-type arms with or without in-plane shoulder, lateral shoulder and
//! elbow offsets: the MANUTEC r3, the PUMA 560, the KUKA KR 6 R900), and a damped least-squares
//! solver as the check of the closed form and the fallback for other 6R spherical-wrist arms.
//!
//! Both work in the product-of-exponentials form: with `a_i` the world axis directions at the
//! zero configuration, `R(q) = Rot(a1,q1)…Rot(a6,q6)·R(0)`, independent of how the URDF happens
//! to orient its link frames.

use super::{Joints, Robot};
use crate::math::{Mat3, Point3, Rot3, Vec3, rot_y, rot_z, wrap_angle};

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

/// The wrist branch: which of the two J4 angles (half a turn apart) orients the hand.
///
/// J4 stays on its branch through J5 = 0 (where J4 and J6 align), so a branch is one
/// continuous family of configurations for a hand held in a fixed orientation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Wrist {
    /// J4 within a quarter turn of its zero (`cos q4 ≥ 0`).
    #[default]
    NoFlip,
    /// J4 more than a quarter turn from its zero.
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

impl KinematicState {
    /// The branch's name, `shoulder-elbow-wrist`: `front-up-noflip`, `back-down-flip`, …
    pub fn name(&self) -> String {
        format!(
            "{}-{}-{}",
            match self.shoulder {
                Shoulder::Front => "front",
                Shoulder::Back => "back",
            },
            match self.elbow {
                Elbow::Up => "up",
                Elbow::Down => "down",
            },
            match self.wrist {
                Wrist::NoFlip => "noflip",
                Wrist::Flip => "flip",
            }
        )
    }

    /// The branch named as [`KinematicState::name`] writes it.
    pub fn from_name(name: &str) -> Option<KinematicState> {
        KinematicState::all().into_iter().find(|s| s.name() == name)
    }
}

impl std::fmt::Display for KinematicState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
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
    /// The wrist centre is closer to J1's axis than the arm's lateral offset: no J1 puts the
    /// arm's plane through it.
    #[error(
        "inside the lateral offset: wrist centre {radius_m:.3} m from J1's axis, the arm's plane lies {offset_m:.3} m beside it"
    )]
    InsideLateralOffset {
        /// Distance of the wrist centre from J1's axis.
        radius_m: f64,
        /// The lateral offset.
        offset_m: f64,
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

/// The arm's kinematic parameters as derived from the URDF's joint origins and axes at the zero
/// configuration (no DH table is read: link-frame conventions do not matter).
///
/// Lengths are measured in the **arm plane frame** of J1 = 0: z up along J1's axis, x
/// horizontal and perpendicular to J2 towards the front (the side of the shoulder offset, or of
/// the wrist at zero), y = z × x, parallel to J2's axis. J2, J3
/// and J5 rotate about lines parallel to y, so every point of the arm keeps its y coordinate and
/// the arm's shape is a planar two-link chain in the x-z projection plus constant lateral
/// offsets — the reason the (r, φ, z) c-space and OCMEM's symmetry about J1 hold for offset arms.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmGeometry {
    /// Height of J2's axis above the base frame, metres.
    pub shoulder_height_m: f64,
    /// In-plane shoulder offset: J2's axis ahead of J1's axis along x, metres (KUKA's A1→A2).
    pub shoulder_offset_m: f64,
    /// Lateral offset: the wrist centre's signed distance along y from the x-z plane through
    /// J1's axis, metres (the PUMA 560's d3: the arm's plane lies beside J1's axis).
    pub lateral_offset_m: f64,
    /// J2 axis → J3 axis in the x-z plane, metres.
    pub upper_arm_m: f64,
    /// Elbow offset: the wrist centre's distance from J3 measured across J4's axis, metres.
    pub elbow_offset_m: f64,
    /// J3 → wrist centre along J4's axis, metres.
    pub forearm_along_j4_m: f64,
    /// J3 axis → wrist centre in the x-z plane (the effective forearm of the planar chain),
    /// metres: `hypot(elbow_offset_m, forearm_along_j4_m)`.
    pub forearm_m: f64,
    /// The wrist centre → tool point distance, metres.
    pub wrist_to_tool_m: f64,
    /// Azimuth of the plane frame's x axis in the world at the zero configuration, radians.
    pub(crate) psi0_rad: f64,
    /// Sign of J1's axis along world z.
    pub(crate) s1: f64,
    /// Signs of J2's and J3's axes along the plane frame's y.
    pub(crate) s2: f64,
    pub(crate) s3: f64,
    /// Sign of J6's axis along J4's at the zero configuration.
    pub(crate) s6: f64,
    /// Planar elevation of J2 → J3 and of J3 → wrist centre at zero, radians.
    pub(crate) theta_e0_rad: f64,
    pub(crate) theta_f0_rad: f64,
    /// Shoulder (J2 axis) in the plane frame, x and z.
    pub(crate) shoulder_xz_m: [f64; 2],
    /// Zero-configuration axes of J1..J6 (world).
    pub(crate) axes: [Vec3; 6],
    /// `C = [J5 × J4, J5, J4]` at zero: the frame in which the wrist is Rz·Ry·Rz.
    pub(crate) wrist_frame: Mat3,
    pub(crate) tool_rot_zero: Rot3,
}

impl ArmGeometry {
    /// Derives the geometry, or says why the arm does not fit: J1 not the vertical base axis,
    /// J2 not horizontal, J3 not parallel to J2, J4 not perpendicular to J3, J4 and J6 not
    /// coaxial at zero, J5 not perpendicular to J4 and J6, a degenerate link.
    pub(crate) fn derive(robot: &Robot) -> Result<ArmGeometry, String> {
        let zero = [0.0; 6];
        let frames = robot.joint_frames(&zero);
        let tol = 1e-9;
        let unit = |v: Vec3| v / v.norm();
        let axes: [Vec3; 6] = std::array::from_fn(|i| unit(frames[i].1));
        let (o1, a1) = (frames[0].0, axes[0]);
        if (a1.z.abs() - 1.0).abs() > tol {
            return Err("J1 is not vertical".into());
        }
        if o1.x.hypot(o1.y) > tol {
            return Err("J1's axis is not the base frame's z axis".into());
        }
        let a2 = axes[1];
        if a2.z.abs() > tol {
            return Err("J2 is not perpendicular to J1 (not horizontal)".into());
        }
        if (a2.dot(&axes[2]).abs() - 1.0).abs() > tol {
            return Err("J3 is not parallel to J2".into());
        }
        if axes[3].dot(&a2).abs() > tol {
            return Err("J4 is not perpendicular to J3".into());
        }
        let s6 = axes[3].dot(&axes[5]);
        if (s6.abs() - 1.0).abs() > tol {
            return Err("J4 and J6 are not coaxial at the zero configuration".into());
        }
        if axes[4].dot(&axes[3]).abs() > tol {
            return Err("J5 is not perpendicular to J4".into());
        }
        // Which side of J1's axis is "front" is a convention; take the side of the shoulder
        // offset, else the side the wrist is on at zero, else `J2 × J1` (the arm upright at
        // zero, as the MANUTEC r3 is).
        let w = robot.wrist_centre(&zero);
        let base_x = a2.cross(&a1);
        let side = |p: &Point3| p.coords.dot(&base_x);
        let flip = if side(&frames[1].0).abs() > 1e-6 {
            side(&frames[1].0) < 0.0
        } else if side(&w).abs() > 1e-6 {
            side(&w) < 0.0
        } else {
            false
        };
        let x = if flip { -base_x } else { base_x };
        let y = Vec3::z().cross(&x);
        let psi0 = x.y.atan2(x.x);
        let s2 = a2.dot(&y).signum();
        let s3 = axes[2].dot(&y).signum();
        let plane = |p: &Point3| {
            let v = p.coords;
            (v.dot(&x), v.dot(&y), v.z)
        };
        let (sx, _, sz) = plane(&frames[1].0);
        let (ex, _, ez) = plane(&frames[2].0);
        let (wx, wy, wz) = plane(&w);
        let upper = (ex - sx).hypot(ez - sz);
        let forearm = (wx - ex).hypot(wz - ez);
        if upper <= 1e-6 || forearm <= 1e-6 {
            return Err("a zero-length upper arm or forearm".into());
        }
        let a4 = axes[3];
        let along = Vec3::new(wx - ex, 0.0, wz - ez);
        // J4's direction in plane coordinates (it has no y component, checked above).
        let a4p = Vec3::new(a4.dot(&x), 0.0, a4.z);
        let along_j4 = along.dot(&a4p).abs();
        let across = (along - a4p * along.dot(&a4p)).norm();
        let wrist_frame = Mat3::from_columns(&[axes[4].cross(&a4), axes[4], a4]);
        let tool = robot.tool_pose(&zero);
        Ok(ArmGeometry {
            shoulder_height_m: sz,
            shoulder_offset_m: sx,
            lateral_offset_m: wy,
            upper_arm_m: upper,
            elbow_offset_m: across,
            forearm_along_j4_m: along_j4,
            forearm_m: forearm,
            wrist_to_tool_m: (tool.translation.vector - w.coords).norm(),
            psi0_rad: psi0,
            s1: a1.z.signum(),
            s2,
            s3,
            s6: s6.signum(),
            theta_e0_rad: (ez - sz).atan2(ex - sx),
            theta_f0_rad: (wz - ez).atan2(wx - ex),
            shoulder_xz_m: [sx, sz],
            axes,
            wrist_frame,
            tool_rot_zero: tool.rotation,
        })
    }

    /// The planar elbow sign of a branch: the forearm turns by `τ = θ_F − θ_E` of this sign
    /// relative to the upper arm. Elbow up puts J3 above the shoulder–wrist line: for a wrist in
    /// front that is a clockwise forearm turn (τ < 0), behind it counter-clockwise.
    pub fn elbow_sign(state: KinematicState) -> f64 {
        match (state.shoulder, state.elbow) {
            (Shoulder::Front, Elbow::Up) | (Shoulder::Back, Elbow::Down) => -1.0,
            _ => 1.0,
        }
    }

    /// The wrist centre in the plane frame, x coordinate, for a wrist at distance `r_m` from
    /// J1's axis: `±√(r² − d²)` by shoulder branch; `None` inside the lateral offset.
    pub fn plane_x_m(&self, r_m: f64, shoulder: Shoulder) -> Option<f64> {
        let d = self.lateral_offset_m;
        let x2 = r_m * r_m - d * d;
        if x2 < 0.0 {
            return None;
        }
        Some(match shoulder {
            Shoulder::Front => x2.sqrt(),
            Shoulder::Back => -x2.sqrt(),
        })
    }

    /// The azimuth of the plane frame's x axis relative to the wrist centre's: `−atan2(d, x)`
    /// (0 for a front wrist without lateral offset, π behind).
    pub fn plane_azimuth_offset_rad(&self, x_m: f64) -> f64 {
        -self.lateral_offset_m.atan2(x_m)
    }

    /// Planar angles `(θ_E, θ_F)` (elevations of J2 → J3 and J3 → wrist centre, counter-clockwise
    /// from +x towards +z) for a wrist centre at plane `(x, z)` on `state`'s elbow branch.
    pub fn planar_ik(
        &self,
        x_m: f64,
        z_m: f64,
        state: KinematicState,
    ) -> Result<(f64, f64), IkError> {
        let [sx, sz] = self.shoulder_xz_m;
        let (dx, dz) = (x_m - sx, z_m - sz);
        let (l1, l2) = (self.upper_arm_m, self.forearm_m);
        let dist2 = dx * dx + dz * dz;
        let dist = dist2.sqrt();
        let c = (dist2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if c > 1.0 {
            return Err(IkError::OutOfReach {
                distance_m: dist,
                max_m: l1 + l2,
            });
        }
        if c < -1.0 || dist == 0.0 {
            return Err(IkError::TooClose {
                distance_m: dist,
                min_m: (l1 - l2).abs(),
            });
        }
        let tau = Self::elbow_sign(state) * c.clamp(-1.0, 1.0).acos();
        let theta_e = dz.atan2(dx) - (l2 * tau.sin()).atan2(l1 + l2 * tau.cos());
        Ok((theta_e, theta_e + tau))
    }

    /// J2 and J3 for planar angles (inverse of the planar forward kinematics).
    pub fn q2_q3_rad(&self, theta_e: f64, theta_f: f64) -> (f64, f64) {
        // A rotation by q about +y turns x-z directions clockwise by q.
        let q2 = self.s2 * (self.theta_e0_rad - theta_e);
        let q3 = self.s3 * (self.theta_f0_rad - theta_f - self.s2 * q2);
        (q2, q3)
    }

    /// Planar angles of a configuration (the forward direction of [`ArmGeometry::q2_q3_rad`]).
    pub fn planar_angles(&self, q: &Joints) -> (f64, f64) {
        let theta_e = self.theta_e0_rad - self.s2 * q[1];
        let theta_f = self.theta_f0_rad - self.s2 * q[1] - self.s3 * q[2];
        (theta_e, theta_f)
    }

    /// J1 for a plane frame whose x axis points to world azimuth `azimuth_rad`.
    pub fn q1_rad(&self, azimuth_rad: f64) -> f64 {
        self.s1 * (azimuth_rad - self.psi0_rad)
    }

    /// World azimuth of the plane frame's x axis for J1 = `q1`.
    pub fn plane_azimuth_rad(&self, q1: f64) -> f64 {
        self.psi0_rad + self.s1 * q1
    }

    pub(crate) fn solve(
        &self,
        robot: &Robot,
        wrist: &Point3,
        world_from_tool_rot: &Rot3,
        state: KinematicState,
    ) -> Result<Joints, IkError> {
        // Plain square roots, not glibc's overflow-guarded `hypot` (an arm's metres never
        // overflow): the trajectory solves this at every sample.
        let r = (wrist.x * wrist.x + wrist.y * wrist.y).sqrt();
        let phi = wrist.y.atan2(wrist.x);
        let x = self
            .plane_x_m(r, state.shoulder)
            .ok_or(IkError::InsideLateralOffset {
                radius_m: r,
                offset_m: self.lateral_offset_m.abs(),
            })?;
        let q1 = self.q1_rad(phi + self.plane_azimuth_offset_rad(x));
        let (theta_e, theta_f) = self.planar_ik(x, wrist.z, state)?;
        let (q2, q3) = self.q2_q3_rad(theta_e, theta_f);
        let a = &self.axes;
        let rot = |k: usize, q: f64| Rot3::from_axis_angle(&nalgebra::Unit::new_unchecked(a[k]), q);
        let r03 = rot(0, q1) * rot(1, q2) * rot(2, q3);
        let m = (r03.inverse() * world_from_tool_rot * self.tool_rot_zero.inverse())
            .to_rotation_matrix();
        let c = self.wrist_frame;
        let n = c.transpose() * m.matrix() * c;
        let (q4, q5, c6) = zyz(&n, state.wrist, 1.0);
        let theta = [q1, q2, q3, q4, q5, self.s6 * c6];
        let mut q = [0.0; 6];
        for i in 0..6 {
            q[i] = fit_limits(robot, i, wrap_angle(theta[i]));
        }
        robot.check_limits(&q)?;
        Ok(q)
    }

    /// The branch of a configuration in this geometry's terms (see [`kinematic_state`]).
    pub(crate) fn state_of(&self, robot: &Robot, q: &Joints) -> KinematicState {
        let w = robot.wrist_centre(q);
        let az = self.plane_azimuth_rad(q[0]);
        let x = w.x * az.cos() + w.y * az.sin();
        let front = x >= 0.0;
        let (te, tf) = self.planar_angles(q);
        let tau = wrap_angle(tf - te);
        let up_sign = if front { -1.0 } else { 1.0 };
        branch_of(front, tau * up_sign >= 0.0, q[3])
    }
}

/// The kinematic state named by its shoulder (`front`: the wrist centre ahead of J1's axis),
/// its elbow (`elbow_up`) and J4 (no flip within a quarter turn of zero), as both ways of
/// measuring a configuration's branch decide them.
fn branch_of(front: bool, elbow_up: bool, q4_rad: f64) -> KinematicState {
    KinematicState {
        shoulder: if front {
            Shoulder::Front
        } else {
            Shoulder::Back
        },
        elbow: if elbow_up { Elbow::Up } else { Elbow::Down },
        wrist: if q4_rad.cos() >= 0.0 {
            Wrist::NoFlip
        } else {
            Wrist::Flip
        },
    }
}

/// ZYZ Euler angles `(a, b, c)` with `M = Rz(a)·Ry(b)·Rz(c)`, on the requested wrist branch:
/// no flip keeps the first angle (J4) within a quarter turn of zero, a flip a half turn from it.
/// (`_s5` is kept for the call sites; the branch is J4's, not J5's sign.)
fn zyz(m: &Mat3, wrist: Wrist, _s5: f64) -> (f64, f64, f64) {
    let sb = (m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)]).sqrt();
    let mut b = sb.atan2(m[(2, 2)]);
    let flip = wrist == Wrist::Flip;
    let mut a = if sb > 1e-9 {
        m[(1, 2)].atan2(m[(0, 2)])
    } else if flip {
        // J4 and J6 are coaxial: any split is exact; keep J4 at the branch's nominal angle.
        std::f64::consts::PI
    } else {
        0.0
    };
    if sb > 1e-9 && (a.cos() < 0.0) != flip {
        a += std::f64::consts::PI;
        b = -b;
    } else if sb <= 1e-9 && flip {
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
///
/// For an arm with a closed form (see [`ArmGeometry`]) the branches are those of its plane
/// frame: the shoulder by the side of J1's axis the wrist centre is on, the elbow by the sense
/// of the forearm's turn relative to the upper arm. Otherwise they are measured from the joint
/// axes directly (shoulder by the side of the shoulder, elbow above or below the shoulder–wrist
/// line).
pub fn kinematic_state(robot: &Robot, q: &Joints) -> KinematicState {
    if let Some(g) = robot.arm_geometry() {
        return g.state_of(robot, q);
    }
    let frames = robot.joint_frames(q);
    let wrist = robot.wrist_centre(q);
    let j1 = frames[0].1;
    let (shoulder_pt, j2) = frames[1];
    let elbow_pt = frames[2].0;
    let forward = j2.cross(&j1);
    let to_wrist = wrist - shoulder_pt;
    let front = to_wrist.dot(&forward) >= 0.0;
    // The in-plane normal to the shoulder–wrist line that points up.
    let mut n = j2.cross(&to_wrist);
    if n.z < 0.0 {
        n = -n;
    }
    branch_of(front, (elbow_pt - shoulder_pt).dot(&n) >= 0.0, q[3])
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
    // J1 may turn either way about the vertical: seed both senses.
    for q1 in [
        azimuth,
        azimuth + pi,
        azimuth + pi / 2.0,
        azimuth - pi / 2.0,
        -azimuth,
        -azimuth + pi,
        -azimuth + pi / 2.0,
        -azimuth - pi / 2.0,
    ] {
        for q2 in [0.4, -0.4] {
            for q3 in [1.2, -1.2] {
                for (q4, q5) in [(0.0, 1.0), (0.0, -1.0), (pi, 1.0), (pi, -1.0)] {
                    let seed = [wrap_angle(q1), q2, q3, q4, q5, 0.0];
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
