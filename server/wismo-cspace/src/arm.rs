//! The planar arm model: what the c-space needs to know of a 6R arm without shoulder offset.
//!
//! Because the arm has no shoulder offset, J1 = φ puts the whole arm into the vertical half-plane at
//! azimuth φ, and with the hand orientation fixed relative to that half-plane the arm shape depends
//! only on the wrist centre's (r, z). This module describes the arm in that *plane frame*
//! (x radial, y tangential, z up, origin on the J1 axis at the base) and bounds how far each link
//! can sweep while the wrist centre moves inside one c-space cell.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::grid::GridSpec;

/// A capsule along a link's axis: points `t ∈ [t0_m, t1_m]` along the link from its joint,
/// inflated by `radius_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxialCapsule {
    /// Start along the link axis from the proximal joint, metres (may be negative).
    pub t0_m: f64,
    /// End along the link axis, metres.
    pub t1_m: f64,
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

/// How the planar angles map to joint values: `q = sign · angle + offset` per joint.
///
/// The planar angles are elevations in the plane frame, counter-clockwise from +x towards +z:
/// `θ_E` of the upper arm (J2 → J3), `θ_F` of the forearm (J3 → wrist centre), and the fixed hand
/// direction `θ_H`. Then `q1 = s1·φ + o1`, `q2 = s2·θ_E + o2`, `q3 = s3·(θ_E − θ_F) + o3`,
/// `q5 = s5·(θ_F − θ_H) + o5`, and `q4`, `q6` are constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointMap {
    /// Signs of q1, q2, q3, q5.
    pub sign: [f64; 4],
    /// Offsets of q1, q2, q3, q5, radians.
    pub offset_rad: [f64; 4],
    /// Constant q4 and q6, radians.
    pub q4_q6_rad: [f64; 2],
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
            hand_elevation_rad: -FRAC_PI_2,
        }
    }
}

/// The arm as the c-space sees it. All lengths in metres, angles in radians, plane frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    /// Height of the J2 axis (on the J1 axis) in the base frame.
    pub shoulder_z_m: f64,
    /// J2 → J3 length.
    pub upper_arm_m: f64,
    /// J3 → wrist centre length.
    pub forearm_m: f64,
    /// Collision capsules of the upper arm, along J2 → J3.
    pub upper_arm: Vec<AxialCapsule>,
    /// Collision capsules of the forearm, along J3 → wrist centre.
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
    /// fold are forbidden: the IK is ill-conditioned there and joint speeds would explode.
    pub reach_margin_m: f64,
}

impl ArmModel {
    /// A MANUTEC r3 with the original DLR geometry and the link radii this project chose
    /// (the same numbers as `worlds/`' URDF is expected to use; the robot adapter replaces them with
    /// bounds computed from the URDF's own collision shapes).
    pub fn manutec_r3() -> Self {
        Self {
            shoulder_z_m: 0.9,
            upper_arm_m: 0.5,
            forearm_m: 0.73,
            upper_arm: vec![AxialCapsule {
                t0_m: -0.05,
                t1_m: 0.5,
                radius_m: 0.08,
            }],
            forearm: vec![AxialCapsule {
                t0_m: -0.1,
                t1_m: 0.73,
                radius_m: 0.06,
            }],
            wrist_radius_m: 0.07,
            hand: vec![
                HandBody::Capsule {
                    a_m: [0.0, 0.0, 0.0],
                    b_m: [0.0, 0.0, -0.15],
                    radius_m: 0.05,
                },
                HandBody::Cuboid {
                    centre_m: [0.0, 0.0, -0.2],
                    half_m: [0.03, 0.06, 0.05],
                },
            ],
            column: vec![HandBody::Capsule {
                a_m: [0.0, 0.0, 0.55],
                b_m: [0.0, 0.0, 0.9],
                radius_m: 0.12,
            }],
            pedestal_radius_m: 0.2,
            pedestal_top_z_m: 0.55,
            floor_z_m: 0.0,
            joints: JointMap::default(),
            limits_rad: [
                (-2.97, 2.97),
                (-2.01, 2.01),
                (-2.86, 2.86),
                (-2.7, 2.7),
                (-2.0, 2.0),
                (-4.5, 4.5),
            ],
            max_speed_rad_s: [3.0, 1.5, 5.2, 3.1, 3.1, 4.1],
            max_accel_rad_s2: [15.0, 15.0, 15.0, 60.0, 60.0, 60.0],
            reach_margin_m: 0.01,
        }
    }

    /// Adds a load held in the gripper (a box in the plane frame relative to the wrist centre).
    pub fn with_load(mut self, centre_m: [f64; 3], half_m: [f64; 3]) -> Self {
        self.hand.push(HandBody::Cuboid { centre_m, half_m });
        self
    }

    /// A grid that covers everything the arm can reach, at the given resolution.
    pub fn default_grid(&self, dr_m: f64, dz_m: f64, n_phi: u16) -> GridSpec {
        let reach = self.upper_arm_m + self.forearm_m;
        let extra = self.hand_extent_m() + 0.1;
        let n_r = ((reach + extra) / dr_m).ceil() as u16;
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

    /// Elbow-up inverse kinematics of the planar chain: `(θ_E, θ_F)` for a wrist centre at
    /// `(x_m, z_m)` in the plane frame, or `None` if out of reach.
    pub fn planar_ik(&self, x_m: f64, z_m: f64) -> Option<(f64, f64)> {
        let (l1, l2) = (self.upper_arm_m, self.forearm_m);
        let dx = x_m;
        let dz = z_m - self.shoulder_z_m;
        let d = dx.hypot(dz);
        if d > l1 + l2 || d < (l1 - l2).abs() || d == 0.0 {
            return None;
        }
        let alpha = dz.atan2(dx);
        let gamma = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d))
            .clamp(-1.0, 1.0)
            .acos();
        let theta_e = alpha + gamma;
        let ex = l1 * theta_e.cos();
        let ez = self.shoulder_z_m + l1 * theta_e.sin();
        let theta_f = (z_m - ez).atan2(x_m - ex);
        Some((theta_e, theta_f))
    }

    /// Joint values for a wrist centre at azimuth `phi_rad`, plane coordinates `(x_m, z_m)`.
    pub fn joints_for(&self, phi_rad: f64, x_m: f64, z_m: f64) -> Option<[f64; 6]> {
        let (te, tf) = self.planar_ik(x_m, z_m)?;
        let m = &self.joints;
        Some([
            m.sign[0] * phi_rad + m.offset_rad[0],
            m.sign[1] * te + m.offset_rad[1],
            m.sign[2] * (te - tf) + m.offset_rad[2],
            m.q4_q6_rad[0],
            m.sign[3] * (tf - m.hand_elevation_rad) + m.offset_rad[3],
            m.q4_q6_rad[1],
        ])
    }

    /// Planar state `(φ, θ_E, θ_F)` from joint values (inverse of the joint map).
    pub fn planar_from_joints(&self, q: &[f64; 6]) -> (f64, f64, f64) {
        let m = &self.joints;
        let phi = (q[0] - m.offset_rad[0]) / m.sign[0];
        let te = (q[1] - m.offset_rad[1]) / m.sign[1];
        let tf = te - (q[2] - m.offset_rad[2]) / m.sign[2];
        (phi, te, tf)
    }

    /// Shoulder, elbow and wrist centre in the plane frame (x, z) for planar angles.
    pub fn planar_points(&self, theta_e: f64, theta_f: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let s = [0.0, self.shoulder_z_m];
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
    /// Interior elbow supplement `θ_E − θ_F = π − β`.
    pub fold: Interval,
}

impl ArmModel {
    /// Interval bounds of the planar angles while the wrist centre moves over the rectangle
    /// `x ∈ [x0, x1]`, `z ∈ [z0, z1]` (x0 ≥ 0). `Err(Unreachable)` if any point is out of reach.
    ///
    /// The bounds are rigorous: the direction α of S→W over a convex set not containing S is
    /// extreme at vertices; the distance d is bounded by the nearest point and the farthest
    /// vertex; γ(d) and β(d) are monotone in d except at one stationary point, which is included.
    pub(crate) fn cell_bounds(&self, x: Interval, z: Interval) -> Result<CellBounds, StaticReason> {
        let (l1, l2) = (self.upper_arm_m, self.forearm_m);
        let sz = self.shoulder_z_m;
        let corners = [[x.lo, z.lo], [x.hi, z.lo], [x.lo, z.hi], [x.hi, z.hi]];
        let nx = 0.0f64.clamp(x.lo, x.hi);
        let nz = sz.clamp(z.lo, z.hi);
        let d_lo = nx.hypot(nz - sz);
        let d_hi = corners
            .iter()
            .map(|c| c[0].hypot(c[1] - sz))
            .fold(0.0, f64::max);
        if d_hi > l1 + l2 - self.reach_margin_m || d_lo < (l1 - l2).abs() + self.reach_margin_m {
            return Err(StaticReason::Unreachable);
        }
        let mut a_lo = f64::INFINITY;
        let mut a_hi = f64::NEG_INFINITY;
        for c in corners {
            let a = (c[1] - sz).atan2(c[0]);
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
        let theta_e = Interval {
            lo: a_lo + g_lo,
            hi: a_hi + g_hi,
        };
        // β grows with d, so the fold π − β shrinks with d.
        let fold = Interval {
            lo: PI - beta(d_hi),
            hi: PI - beta(d_lo),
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

    /// Whether the joint limits of J2, J3 and J5 hold everywhere in the bounds.
    pub(crate) fn limits_hold(&self, b: &CellBounds) -> bool {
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
        let within = |i: Interval, (lo, hi): (f64, f64)| i.lo >= lo && i.hi <= hi;
        within(q2, self.limits_rad[1])
            && within(q3, self.limits_rad[2])
            && within(q5, self.limits_rad[4])
    }

    /// Conservative bodies covering every link for every wrist centre in the rectangle.
    pub(crate) fn swept_blobs(
        &self,
        x: Interval,
        z: Interval,
        b: &CellBounds,
        pad_m: f64,
    ) -> Vec<Blob> {
        let s = [0.0, self.shoulder_z_m];
        let mut blobs = Vec::new();
        for body in &self.column {
            blobs.push(hand_blob(body, &[[0.0, 0.0]], pad_m, Part::Column));
        }
        let arc = |radius: f64| arc_hull(s, radius, b.theta_e);
        for cap in &self.upper_arm {
            let mut pts = arc(cap.t0_m);
            pts.extend(arc(cap.t1_m));
            blobs.push(Blob {
                pts_xz: pts,
                y_lo: 0.0,
                y_hi: 0.0,
                radius_m: cap.radius_m + pad_m,
                part: Part::UpperArm,
            });
        }
        let elbow = arc(self.upper_arm_m);
        let corners = [[x.lo, z.lo], [x.hi, z.lo], [x.lo, z.hi], [x.hi, z.hi]];
        for cap in &self.forearm {
            let mut pts = Vec::with_capacity(24);
            for t in [cap.t0_m, cap.t1_m] {
                // A point at t along E→W is the affine combination (1−λ)E + λW, so its set is the
                // Minkowski combination of the elbow's and the wrist's hulls.
                let lam = t / self.forearm_m;
                for e in &elbow {
                    for w in &corners {
                        pts.push([
                            (1.0 - lam) * e[0] + lam * w[0],
                            (1.0 - lam) * e[1] + lam * w[1],
                        ]);
                    }
                }
            }
            blobs.push(Blob {
                pts_xz: pts,
                y_lo: 0.0,
                y_hi: 0.0,
                radius_m: cap.radius_m + pad_m,
                part: Part::Forearm,
            });
        }
        blobs.push(Blob {
            pts_xz: corners.to_vec(),
            y_lo: 0.0,
            y_hi: 0.0,
            radius_m: self.wrist_radius_m + pad_m,
            part: Part::Wrist,
        });
        for body in &self.hand {
            blobs.push(hand_blob(body, &corners, pad_m, Part::Hand));
        }
        blobs
    }
}

/// The blob of a rigid hand body translated by every wrist position of `offsets` (their hull).
fn hand_blob(body: &HandBody, offsets: &[[f64; 2]], pad_m: f64, part: Part) -> Blob {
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
        y_lo,
        y_hi,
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
