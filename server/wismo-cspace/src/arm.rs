//! The planar arm model: what the c-space needs to know of a 6R arm on one kinematic branch.
//!
//! J2, J3 and J5 rotate about lines parallel to the y axis of the arm's **plane frame** (x
//! horizontal towards the front, y along J2, z up along J1's axis; it turns with J1). Every arm
//! point therefore keeps its plane-y coordinate, and the arm is a planar two-link chain in the
//! x-z projection: shoulder S (J2's axis, possibly ahead of J1's axis), elbow E (J3's axis),
//! wrist centre W, with constant lateral offsets (the PUMA 560's arm plane beside J1's axis) and
//! the forearm's bodies rigid in the frame of E → W (an elbow offset is just a body beside that
//! line). With the hand orientation fixed relative to the wrist's azimuth, the arm shape depends
//! only on the wrist centre's (r, z) and the branch; a wrist at azimuth φ puts the plane frame's
//! x axis at φ + δ(x), where δ = −atan2(lateral, x) (0 for a front wrist without lateral offset,
//! −π behind). This module describes the arm in the plane frame and bounds how far each link can
//! sweep while the wrist centre moves inside one c-space cell.

use std::f64::consts::{FRAC_PI_2, PI};

use wismo_robot::{KinematicState, Shoulder};

use crate::grid::GridSpec;

/// A capsule rigid in a link's frame: the link frame's origin is the proximal joint (S for the
/// upper arm, E for the forearm), its first axis points to the distal joint (E, resp. W), its
/// second is that axis turned by +90° in the x-z plane; `y` is the plane-frame y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxialCapsule {
    /// First end `[along, across, y]`, metres.
    pub a_m: [f64; 3],
    /// Second end `[along, across, y]`, metres.
    pub b_m: [f64; 3],
    /// Radius, metres.
    pub radius_m: f64,
}

/// A convex body fixed in the plane frame relative to the wrist centre (the hand, gripper, load).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HandBody {
    /// A capsule between two points (plane frame, relative to the wrist centre).
    Capsule {
        /// First end, metres.
        a_m: [f64; 3],
        /// Second end, metres.
        b_m: [f64; 3],
        /// Radius, metres.
        radius_m: f64,
    },
    /// A box aligned with the plane frame.
    Cuboid {
        /// Centre relative to the wrist centre, metres.
        centre_m: [f64; 3],
        /// Half extents along x (radial), y (tangential), z, metres.
        half_m: [f64; 3],
    },
}

/// How the planar angles map to joint values on one branch.
///
/// The planar angles are elevations in the plane frame, counter-clockwise from +x towards +z:
/// `θ_E` of the upper arm (S → E), `θ_F` of the forearm (E → W), and the fixed hand direction
/// `θ_H`. With `δ` the plane frame's azimuth relative to the wrist's (see the module docs):
/// `q1 = s1·(φ + δ) + o1`, `q2 = s2·θ_E + o2`, `q3 = s3·(θ_E − θ_F) + o3`,
/// `q5 = s5·(θ_F − θ_H) + o5`, `q4` constant and `q6 = q6_0 + k6·δ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointMap {
    /// Signs of q1, q2, q3, q5.
    pub sign: [f64; 4],
    /// Offsets of q1, q2, q3, q5, radians.
    pub offset_rad: [f64; 4],
    /// q4 and q6 at δ = 0, radians.
    pub q4_q6_rad: [f64; 2],
    /// How q6 follows δ (−1, 0 or 1): the hand keeps its yaw while the plane frame turns.
    pub q6_per_delta: f64,
    /// Hand direction θ_H in the plane frame, radians (−π/2: pointing down).
    pub hand_elevation_rad: f64,
}

impl Default for JointMap {
    /// All joint axes along +y of their link at the zero pose, arm upright at zero, hand pointing
    /// down: `q2 = π/2 − θ_E`, `q3 = θ_E − θ_F`, `q5 = θ_F + π/2`.
    fn default() -> Self {
        Self {
            sign: [1.0, -1.0, 1.0, 1.0],
            offset_rad: [0.0, FRAC_PI_2, 0.0, 0.0],
            q4_q6_rad: [0.0, 0.0],
            q6_per_delta: 0.0,
            hand_elevation_rad: -FRAC_PI_2,
        }
    }
}

/// The arm as the c-space sees it on one branch. Lengths in metres, angles in radians, plane
/// frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    /// The kinematic branch every cell of this model's c-space stands for.
    pub branch: KinematicState,
    /// J2's axis ahead of J1's axis (in-plane shoulder offset), plane x.
    pub shoulder_x_m: f64,
    /// Height of J2's axis in the base frame.
    pub shoulder_z_m: f64,
    /// The wrist centre's plane y (lateral offset of the arm's plane from J1's axis).
    pub lateral_m: f64,
    /// S → E length.
    pub upper_arm_m: f64,
    /// E → W length (with an elbow offset, the hypotenuse).
    pub forearm_m: f64,
    /// Collision capsules of the upper arm, in its frame (S, S → E).
    pub upper_arm: Vec<AxialCapsule>,
    /// Collision capsules of the forearm, in its frame (E, E → W); bodies turned by J4 are
    /// enclosed symmetrically about J4's axis, so every J4 angle is covered.
    pub forearm: Vec<AxialCapsule>,
    /// Radius of a ball about the wrist centre enclosing the wrist links (which pitch with J5).
    pub wrist_radius_m: f64,
    /// The hand with its gripper, rigid relative to the wrist centre in the plane frame.
    pub hand: Vec<HandBody>,
    /// Bodies that turn with J1 only (the J1 column, the shoulder housing), absolute plane frame.
    pub column: Vec<HandBody>,
    /// The fixed pedestal: a vertical cylinder about the J1 axis of this radius up to `pedestal_top_z_m`.
    pub pedestal_radius_m: f64,
    /// Top of the pedestal in the base frame.
    pub pedestal_top_z_m: f64,
    /// Floor height in the base frame.
    pub floor_z_m: f64,
    /// Joint convention.
    pub joints: JointMap,
    /// Joint limits (lower, upper) for J1..J6, radians.
    pub limits_rad: [(f64, f64); 6],
    /// Maximum joint speeds, rad/s.
    pub max_speed_rad_s: [f64; 6],
    /// Maximum joint accelerations, rad/s².
    pub max_accel_rad_s2: [f64; 6],
    /// Cells whose wrist distance from the shoulder comes closer than this to full stretch or full
    /// fold are forbidden: the IK is ill-conditioned there and joint speeds would explode. The
    /// same margin keeps the wrist off the shoulder singularity of an arm with a lateral offset.
    pub reach_margin_m: f64,
}

/// The plane-frame rectangle of one c-space row on a branch.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlaneRect {
    /// Plane x of the wrist centre.
    pub x: Interval,
    /// Plane z of the wrist centre.
    pub z: Interval,
    /// δ, the plane frame's azimuth relative to the wrist's, over the row.
    pub delta: Interval,
}

impl ArmModel {
    /// Adds a load held in the gripper (a box in the plane frame relative to the wrist centre).
    pub fn with_load(mut self, centre_m: [f64; 3], half_m: [f64; 3]) -> Self {
        self.hand.push(HandBody::Cuboid { centre_m, half_m });
        self
    }

    /// A grid that covers everything the arm can reach, at the given resolution.
    pub fn default_grid(&self, dr_m: f64, dz_m: f64, n_phi: u16) -> GridSpec {
        let reach = self.upper_arm_m + self.forearm_m;
        let extra = self.hand_extent_m() + 0.1;
        let horizontal = (self.shoulder_x_m.abs() + reach).hypot(self.lateral_m);
        let n_r = ((horizontal + extra) / dr_m).ceil() as u16;
        let top = self.shoulder_z_m + reach + extra;
        let z0 = self.floor_z_m;
        let n_z = ((top - z0) / dz_m).ceil() as u16;
        GridSpec {
            dr_m,
            dz_m,
            n_phi,
            n_r,
            n_z,
            z0_m: z0,
        }
    }

    /// Farthest point of the hand bodies from the wrist centre, metres.
    pub fn hand_extent_m(&self) -> f64 {
        self.hand
            .iter()
            .map(|b| match *b {
                HandBody::Capsule { a_m, b_m, radius_m } => norm(a_m).max(norm(b_m)) + radius_m,
                HandBody::Cuboid { centre_m, half_m } => norm(centre_m) + norm(half_m),
            })
            .fold(self.wrist_radius_m, f64::max)
    }

    /// The forearm's turn relative to the upper arm has this sign on this model's branch
    /// (`θ_F − θ_E = σ·(π − β)` with β the interior elbow angle).
    pub fn elbow_sign(&self) -> f64 {
        wismo_robot::ArmGeometry::elbow_sign(self.branch)
    }

    /// The wrist centre's plane x for a distance `r_m` from J1's axis on this branch, `None`
    /// inside the lateral offset.
    pub fn plane_x_m(&self, r_m: f64) -> Option<f64> {
        let x2 = r_m * r_m - self.lateral_m * self.lateral_m;
        (x2 >= 0.0).then(|| match self.branch.shoulder {
            Shoulder::Front => x2.sqrt(),
            Shoulder::Back => -x2.sqrt(),
        })
    }

    /// δ for a wrist at plane x: the plane frame's azimuth minus the wrist's.
    pub fn plane_delta_rad(&self, x_m: f64) -> f64 {
        -self.lateral_m.atan2(x_m)
    }

    /// Inverse kinematics of the planar chain on this branch: `(θ_E, θ_F)` for a wrist centre at
    /// `(x_m, z_m)` in the plane frame, or `None` if out of reach.
    pub fn planar_ik(&self, x_m: f64, z_m: f64) -> Option<(f64, f64)> {
        let (l1, l2) = (self.upper_arm_m, self.forearm_m);
        let dx = x_m - self.shoulder_x_m;
        let dz = z_m - self.shoulder_z_m;
        let d = dx.hypot(dz);
        if d > l1 + l2 || d < (l1 - l2).abs() || d == 0.0 {
            return None;
        }
        let alpha = dz.atan2(dx);
        let gamma = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d))
            .clamp(-1.0, 1.0)
            .acos();
        let theta_e = alpha - self.elbow_sign() * gamma;
        let ex = self.shoulder_x_m + l1 * theta_e.cos();
        let ez = self.shoulder_z_m + l1 * theta_e.sin();
        let theta_f = (z_m - ez).atan2(x_m - ex);
        Some((theta_e, theta_f))
    }

    /// Joint values for a wrist centre at azimuth `phi_rad`, distance `r_m` from J1's axis and
    /// height `z_m` on this branch.
    pub fn joints_for(&self, phi_rad: f64, r_m: f64, z_m: f64) -> Option<[f64; 6]> {
        let x = self.plane_x_m(r_m)?;
        let delta = self.plane_delta_rad(x);
        let (te, tf) = self.planar_ik(x, z_m)?;
        let m = &self.joints;
        Some([
            m.sign[0] * (phi_rad + delta) + m.offset_rad[0],
            m.sign[1] * te + m.offset_rad[1],
            m.sign[2] * (te - tf) + m.offset_rad[2],
            m.q4_q6_rad[0],
            m.sign[3] * (tf - m.hand_elevation_rad) + m.offset_rad[3],
            m.q4_q6_rad[1] + m.q6_per_delta * delta,
        ])
    }

    /// Shoulder, elbow and wrist centre in the plane frame (x, z) for planar angles.
    pub fn planar_points(&self, theta_e: f64, theta_f: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let s = [self.shoulder_x_m, self.shoulder_z_m];
        let e = [
            s[0] + self.upper_arm_m * theta_e.cos(),
            s[1] + self.upper_arm_m * theta_e.sin(),
        ];
        let w = [
            e[0] + self.forearm_m * theta_f.cos(),
            e[1] + self.forearm_m * theta_f.sin(),
        ];
        (s, e, w)
    }

    /// The plane-frame rectangle of the wrist positions `r ∈ [r0, r1]`, `z ∈ [z0, z1]` on this
    /// branch. `Err(Unreachable)` where part of it lies inside the lateral offset (or within the
    /// reach margin of it, where J1 would have to turn without bound).
    pub(crate) fn plane_rect(&self, r: Interval, z: Interval) -> Result<PlaneRect, StaticReason> {
        let d = self.lateral_m.abs();
        if d > 0.0 && r.lo < d + self.reach_margin_m {
            return Err(StaticReason::Unreachable);
        }
        let (a, b) = match (self.plane_x_m(r.lo), self.plane_x_m(r.hi)) {
            (Some(a), Some(b)) => (a, b),
            _ => return Err(StaticReason::Unreachable),
        };
        let x = Interval {
            lo: a.min(b),
            hi: a.max(b),
        };
        // δ is monotone in x along one branch (x keeps its sign), so its ends bound it.
        let (da, db) = (self.plane_delta_rad(a), self.plane_delta_rad(b));
        Ok(PlaneRect {
            x,
            z,
            delta: Interval {
                lo: da.min(db),
                hi: da.max(db),
            },
        })
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A closed interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Interval {
    pub lo: f64,
    pub hi: f64,
}

/// What a link can reach while the wrist centre stays in one cell: the convex hull of `pts_xz`
/// in the x-z plane, extruded over `y ∈ [y_lo, y_hi]`, inflated by `radius_m`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Blob {
    pub pts_xz: Vec<[f64; 2]>,
    pub y_lo: f64,
    pub y_hi: f64,
    pub radius_m: f64,
    pub part: Part,
}

/// Which part of the arm a blob bounds (the static mask tests parts differently).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Part {
    Column,
    UpperArm,
    Forearm,
    Wrist,
    Hand,
}

/// Why a c-space cell is forbidden regardless of obstacles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum StaticReason {
    /// The wrist centre is out of reach (or too close to a singularity) somewhere in the cell.
    Unreachable,
    /// A joint limit is exceeded somewhere in the cell.
    JointLimit,
    /// The arm would touch the floor.
    Floor,
    /// The arm would touch its own pedestal.
    Pedestal,
    /// The hand or load would touch the upper arm.
    SelfCollision,
}

impl std::fmt::Display for StaticReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Unreachable => "out of reach (IK fails or too close to a singularity)",
            Self::JointLimit => "a joint limit is exceeded",
            Self::Floor => "the arm would touch the floor",
            Self::Pedestal => "the arm would touch its pedestal",
            Self::SelfCollision => "the hand would touch the upper arm",
        })
    }
}

/// Bounds of the planar state over a wrist rectangle.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CellBounds {
    pub theta_e: Interval,
    pub theta_f: Interval,
    /// `θ_E − θ_F`: `π − β` on an elbow turning clockwise, `−(π − β)` otherwise.
    pub fold: Interval,
}

impl ArmModel {
    /// Interval bounds of the planar angles while the wrist centre moves over the plane
    /// rectangle `x ∈ [x0, x1]`, `z ∈ [z0, z1]` on this model's branch. `Err(Unreachable)` if
    /// any point is out of reach.
    ///
    /// The bounds are rigorous: the direction α of S→W over a convex set not containing S is
    /// extreme at vertices (measured from the direction to the rectangle's centre, so it never
    /// wraps); the distance d is bounded by the nearest point and the farthest vertex; γ(d) and
    /// β(d) are monotone in d except at one stationary point, which is included.
    pub(crate) fn cell_bounds(&self, x: Interval, z: Interval) -> Result<CellBounds, StaticReason> {
        let (l1, l2) = (self.upper_arm_m, self.forearm_m);
        let (sx, sz) = (self.shoulder_x_m, self.shoulder_z_m);
        let corners = [[x.lo, z.lo], [x.hi, z.lo], [x.lo, z.hi], [x.hi, z.hi]];
        let nx = sx.clamp(x.lo, x.hi);
        let nz = sz.clamp(z.lo, z.hi);
        let d_lo = (nx - sx).hypot(nz - sz);
        let d_hi = corners
            .iter()
            .map(|c| (c[0] - sx).hypot(c[1] - sz))
            .fold(0.0, f64::max);
        if d_hi > l1 + l2 - self.reach_margin_m || d_lo < (l1 - l2).abs() + self.reach_margin_m {
            return Err(StaticReason::Unreachable);
        }
        let mid = (0.5 * (z.lo + z.hi) - sz).atan2(0.5 * (x.lo + x.hi) - sx);
        let mut a_lo = f64::INFINITY;
        let mut a_hi = f64::NEG_INFINITY;
        for c in corners {
            let a = mid + wismo_robot::math::wrap_angle((c[1] - sz).atan2(c[0] - sx) - mid);
            a_lo = a_lo.min(a);
            a_hi = a_hi.max(a);
        }
        let gamma = |d: f64| {
            ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d))
                .clamp(-1.0, 1.0)
                .acos()
        };
        let beta = |d: f64| {
            ((l1 * l1 + l2 * l2 - d * d) / (2.0 * l1 * l2))
                .clamp(-1.0, 1.0)
                .acos()
        };
        let mut g = [gamma(d_lo), gamma(d_hi)].to_vec();
        let d_star2 = l1 * l1 - l2 * l2;
        if d_star2 > 0.0 {
            let d_star = d_star2.sqrt();
            if d_star > d_lo && d_star < d_hi {
                g.push(gamma(d_star));
            }
        }
        let g_lo = g.iter().copied().fold(f64::INFINITY, f64::min);
        let g_hi = g.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // β grows with d, so the fold magnitude π − β shrinks with d. θ_E = α − σγ and
        // θ_E − θ_F = −σ(π − β).
        let bend = Interval {
            lo: PI - beta(d_hi),
            hi: PI - beta(d_lo),
        };
        let (theta_e, fold) = if self.elbow_sign() < 0.0 {
            (
                Interval {
                    lo: a_lo + g_lo,
                    hi: a_hi + g_hi,
                },
                bend,
            )
        } else {
            (
                Interval {
                    lo: a_lo - g_hi,
                    hi: a_hi - g_lo,
                },
                Interval {
                    lo: -bend.hi,
                    hi: -bend.lo,
                },
            )
        };
        let theta_f = Interval {
            lo: theta_e.lo - fold.hi,
            hi: theta_e.hi - fold.lo,
        };
        Ok(CellBounds {
            theta_e,
            theta_f,
            fold,
        })
    }

    /// Whether the joint limits of J2–J6 hold everywhere in the bounds (J1 depends on φ and is
    /// checked per azimuth cell; δ ranges over `delta`).
    pub(crate) fn limits_hold(&self, b: &CellBounds, delta: Interval) -> bool {
        let m = &self.joints;
        let map = |s: f64, o: f64, i: Interval| {
            let (a, c) = (s * i.lo + o, s * i.hi + o);
            Interval {
                lo: a.min(c),
                hi: a.max(c),
            }
        };
        let q2 = map(m.sign[1], m.offset_rad[1], b.theta_e);
        let q3 = map(m.sign[2], m.offset_rad[2], b.fold);
        let tf_h = Interval {
            lo: b.theta_f.lo - m.hand_elevation_rad,
            hi: b.theta_f.hi - m.hand_elevation_rad,
        };
        let q5 = map(m.sign[3], m.offset_rad[3], tf_h);
        let q4 = Interval {
            lo: m.q4_q6_rad[0],
            hi: m.q4_q6_rad[0],
        };
        // The hand may be yawed from φ (a two-jaw gripper's yaw is taken modulo π, so by up to
        // a quarter turn), which J6 takes up: the band is checked up to `YAW_BAND_RAD`.
        let q6 = map(m.q6_per_delta, m.q4_q6_rad[1], delta);
        let q6 = Interval {
            lo: q6.lo - YAW_BAND_RAD,
            hi: q6.hi + YAW_BAND_RAD,
        };
        within_turns(q2, self.limits_rad[1])
            && within_turns(q3, self.limits_rad[2])
            && within_turns(q4, self.limits_rad[3])
            && within_turns(q5, self.limits_rad[4])
            && within_turns(q6, self.limits_rad[5])
    }

    /// Conservative bodies covering every link for every wrist centre in the plane rectangle.
    pub(crate) fn swept_blobs(
        &self,
        x: Interval,
        z: Interval,
        b: &CellBounds,
        pad_m: f64,
    ) -> Vec<Blob> {
        let s = [self.shoulder_x_m, self.shoulder_z_m];
        let mut blobs = Vec::new();
        for body in &self.column {
            blobs.push(hand_blob(body, &[[0.0, 0.0]], 0.0, pad_m, Part::Column));
        }
        // A capsule's blob: the hull points its axis sweeps, over the capsule's y extent.
        let capsule_blob = |pts_xz: Vec<[f64; 2]>, c: &AxialCapsule, part: Part| Blob {
            pts_xz,
            y_lo: c.a_m[2].min(c.b_m[2]),
            y_hi: c.a_m[2].max(c.b_m[2]),
            radius_m: c.radius_m + pad_m,
            part,
        };
        for cap in &self.upper_arm {
            let mut pts = Vec::new();
            for p in [cap.a_m, cap.b_m] {
                // A point rigid with the upper arm at (along, across) turns with θ_E on the
                // circle of radius hypot(along, across) about S, ahead of θ_E by atan2.
                let rho = p[0].hypot(p[1]);
                let ahead = p[1].atan2(p[0]);
                pts.extend(arc_hull(
                    s,
                    rho,
                    Interval {
                        lo: b.theta_e.lo + ahead,
                        hi: b.theta_e.hi + ahead,
                    },
                ));
            }
            blobs.push(capsule_blob(pts, cap, Part::UpperArm));
        }
        let elbow = arc_hull(s, self.upper_arm_m, b.theta_e);
        let corners = [[x.lo, z.lo], [x.hi, z.lo], [x.lo, z.hi], [x.hi, z.hi]];
        for cap in &self.forearm {
            let mut pts = Vec::with_capacity(2 * elbow.len() * corners.len());
            for p in [cap.a_m, cap.b_m] {
                // A point at (along, across) rigid with E → W is E + λ(W − E) + μ·J(W − E) with
                // λ = along/|EW|, μ = across/|EW| and J the quarter turn: linear in E and W, so
                // its set is the hull of the images of the elbow's and the wrist's hull points.
                let lam = p[0] / self.forearm_m;
                let mu = p[1] / self.forearm_m;
                for e in &elbow {
                    for w in &corners {
                        let (dx, dz) = (w[0] - e[0], w[1] - e[1]);
                        pts.push([e[0] + lam * dx - mu * dz, e[1] + lam * dz + mu * dx]);
                    }
                }
            }
            blobs.push(capsule_blob(pts, cap, Part::Forearm));
        }
        blobs.push(Blob {
            pts_xz: corners.to_vec(),
            y_lo: self.lateral_m,
            y_hi: self.lateral_m,
            radius_m: self.wrist_radius_m + pad_m,
            part: Part::Wrist,
        });
        for body in &self.hand {
            blobs.push(hand_blob(body, &corners, self.lateral_m, pad_m, Part::Hand));
        }
        blobs
    }
}

/// The hand yaw relative to φ up to which the J6 limit is checked in every free cell, radians:
/// a quarter turn less 0.02 rad (an arm whose J6 reaches exactly ±3π/2, as the r3's ±4.71 rad
/// does, keeps its back branch); a yaw closer to the quarter turn may meet J6's limit, which the
/// trajectory reports as an error, never runs.
pub const YAW_BAND_RAD: f64 = FRAC_PI_2 - 0.02;

/// Whether an interval of joint values fits the limits as it is or shifted by a whole turn
/// (the IK brings revolute values into their limits by whole turns).
fn within_turns(i: Interval, (lo, hi): (f64, f64)) -> bool {
    let tau = std::f64::consts::TAU;
    [0.0, -tau, tau]
        .iter()
        .any(|k| i.lo + k >= lo - 1e-12 && i.hi + k <= hi + 1e-12)
}

/// The blob of a rigid hand body translated by every wrist position of `offsets` (their hull)
/// and by `y_shift_m` along y.
fn hand_blob(
    body: &HandBody,
    offsets: &[[f64; 2]],
    y_shift_m: f64,
    pad_m: f64,
    part: Part,
) -> Blob {
    let (vs, y_lo, y_hi, radius): (Vec<[f64; 2]>, f64, f64, f64) = match *body {
        HandBody::Capsule { a_m, b_m, radius_m } => (
            vec![[a_m[0], a_m[2]], [b_m[0], b_m[2]]],
            a_m[1].min(b_m[1]),
            a_m[1].max(b_m[1]),
            radius_m,
        ),
        HandBody::Cuboid {
            centre_m: c,
            half_m: h,
        } => (
            vec![
                [c[0] - h[0], c[2] - h[2]],
                [c[0] + h[0], c[2] - h[2]],
                [c[0] - h[0], c[2] + h[2]],
                [c[0] + h[0], c[2] + h[2]],
            ],
            c[1] - h[1],
            c[1] + h[1],
            0.0,
        ),
    };
    let mut pts = Vec::with_capacity(vs.len() * offsets.len());
    for v in &vs {
        for o in offsets {
            pts.push([v[0] + o[0], v[1] + o[1]]);
        }
    }
    Blob {
        pts_xz: pts,
        y_lo: y_lo + y_shift_m,
        y_hi: y_hi + y_shift_m,
        radius_m: radius + pad_m,
        part,
    }
}

/// Points whose convex hull contains the arc of radius `|t|` about `centre` for directions in
/// `theta` (negative `t` points the opposite way). Long arcs are split so that each piece's
/// tangent apex stays close.
pub(crate) fn arc_hull(centre: [f64; 2], t: f64, theta: Interval) -> Vec<[f64; 2]> {
    if t == 0.0 {
        return vec![centre];
    }
    let (radius, shift) = if t < 0.0 { (-t, PI) } else { (t, 0.0) };
    let span = theta.hi - theta.lo;
    let pieces = ((span / 0.5).ceil() as usize).max(1);
    let step = span / pieces as f64;
    let at = |a: f64, rr: f64| {
        [
            centre[0] + rr * (a + shift).cos(),
            centre[1] + rr * (a + shift).sin(),
        ]
    };
    let mut pts = Vec::with_capacity(2 * pieces + 1);
    pts.push(at(theta.lo, radius));
    for i in 0..pieces {
        let a0 = theta.lo + step * i as f64;
        // The tangents at both ends of a piece meet at radius r / cos(step/2) on the bisector.
        pts.push(at(a0 + step / 2.0, radius / (step / 2.0).cos()));
        pts.push(at(a0 + step, radius));
    }
    pts
}
