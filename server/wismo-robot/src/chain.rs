//! Forward kinematics for checkers that place the arm hundreds of times a motion: every link
//! frame as a rotation matrix and a translation, the fixed parts of each joint premultiplied,
//! no allocation, and the six joint angles' sines and cosines in one SIMD batch.
//!
//! [`Robot::link_poses`](crate::Robot::link_poses) stays the reference (unit quaternions, what
//! every exact query is placed with); the frames here agree with it to rounding (about 1e-15 m
//! on an arm of a few metres), which callers that derive *bounds* from them absorb in a margin.

use wide::f64x4;

use crate::math::{Iso3, Point3};

/// A rigid transform as a row-major 3×3 rotation matrix and a translation, metres:
/// `p_out = rot · p_in + t`. Named by frames like [`Iso3`], e.g. `world_from_link`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidMat {
    /// Rotation, row-major.
    pub rot: [[f64; 3]; 3],
    /// Translation, metres.
    pub t: [f64; 3],
}

impl RigidMat {
    /// The identity.
    pub const IDENTITY: RigidMat = RigidMat {
        rot: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        t: [0.0; 3],
    };

    /// The matrix form of `iso`.
    pub fn from_iso(iso: &Iso3) -> RigidMat {
        let m = iso.rotation.to_rotation_matrix();
        let m = m.matrix();
        let v = iso.translation.vector;
        RigidMat {
            rot: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
            t: [v.x, v.y, v.z],
        }
    }

    /// `self * other` (apply `other` first).
    #[inline]
    pub fn compose(&self, other: &RigidMat) -> RigidMat {
        let a = &self.rot;
        let b = &other.rot;
        let rot = std::array::from_fn(|r| {
            std::array::from_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c])
        });
        RigidMat {
            rot,
            t: self.apply(other.t),
        }
    }

    /// The image of the point `p`.
    #[inline]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let a = &self.rot;
        std::array::from_fn(|r| a[r][0] * p[0] + a[r][1] * p[1] + a[r][2] * p[2] + self.t[r])
    }

    /// The image of `p` as a point.
    #[inline]
    pub fn apply_point(&self, p: &Point3) -> Point3 {
        let [x, y, z] = self.apply([p.x, p.y, p.z]);
        Point3::new(x, y, z)
    }

    /// The inverse transform.
    pub fn inverse(&self) -> RigidMat {
        let a = &self.rot;
        let rot: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| a[c][r]));
        let t = std::array::from_fn(|r| {
            -(rot[r][0] * self.t[0] + rot[r][1] * self.t[1] + rot[r][2] * self.t[2])
        });
        RigidMat { rot, t }
    }
}

/// How a chain link moves relative to its parent, the joint's fixed pose premultiplied.
#[derive(Clone, Copy, Debug)]
enum ChainMotion {
    /// Root: the world frame.
    Root,
    /// Rigidly attached: `parent_from_link` is the fixed pose.
    Fixed,
    /// Arm axis `index`: `parent_from_link.rot = a + cos q · b + sin q · c`, the translation
    /// the fixed one (Rodrigues' formula with the fixed rotation multiplied in).
    Arm {
        index: usize,
        a: [[f64; 3]; 3],
        b: [[f64; 3]; 3],
        c: [[f64; 3]; 3],
    },
    /// A jaw: the fixed pose shifted by half the gripper width along `dir` (parent frame).
    Jaw { dir: [f64; 3] },
}

#[derive(Clone, Copy, Debug)]
struct ChainLink {
    parent: usize,
    fixed: RigidMat,
    motion: ChainMotion,
}

/// The robot's kinematic tree prepared for fast forward kinematics ([`Robot::link_chain`]).
///
/// [`Robot::link_chain`]: crate::Robot::link_chain
#[derive(Clone, Debug)]
pub struct LinkChain {
    links: Vec<ChainLink>,
}

/// One joint of the tree as the robot stores it, for [`LinkChain::new`].
pub(crate) enum JointPart {
    Root,
    Fixed,
    Arm { index: usize, axis: [f64; 3] },
    Jaw { axis: [f64; 3] },
}

impl LinkChain {
    /// The chain of links given parent-first: each with its parent, the joint's fixed pose in
    /// the parent frame and its motion.
    pub(crate) fn new(parts: impl IntoIterator<Item = (usize, Iso3, JointPart)>) -> LinkChain {
        let links = parts
            .into_iter()
            .map(|(parent, parent_from_joint, part)| {
                let fixed = RigidMat::from_iso(&parent_from_joint);
                let p = fixed.rot;
                let mul = |m: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
                    std::array::from_fn(|r| {
                        std::array::from_fn(|c| {
                            p[r][0] * m[0][c] + p[r][1] * m[1][c] + p[r][2] * m[2][c]
                        })
                    })
                };
                let motion = match part {
                    JointPart::Root => ChainMotion::Root,
                    JointPart::Fixed => ChainMotion::Fixed,
                    JointPart::Arm { index, axis: k } => {
                        let kkt: [[f64; 3]; 3] =
                            std::array::from_fn(|r| std::array::from_fn(|c| k[r] * k[c]));
                        let rest: [[f64; 3]; 3] = std::array::from_fn(|r| {
                            std::array::from_fn(|c| f64::from(u8::from(r == c)) - kkt[r][c])
                        });
                        let cross = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
                        ChainMotion::Arm {
                            index,
                            a: mul(kkt),
                            b: mul(rest),
                            c: mul(cross),
                        }
                    }
                    JointPart::Jaw { axis } => ChainMotion::Jaw {
                        dir: std::array::from_fn(|r| {
                            p[r][0] * axis[0] + p[r][1] * axis[1] + p[r][2] * axis[2]
                        }),
                    },
                };
                ChainLink {
                    parent,
                    fixed,
                    motion,
                }
            })
            .collect();
        LinkChain { links }
    }

    /// Number of links (the length of the slice [`LinkChain::world_from_links`] fills).
    pub fn len(&self) -> usize {
        self.links.len()
    }

    /// Whether the robot has no links.
    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }

    /// The parent of link `i` (`None` for the root).
    pub fn parent(&self, i: usize) -> Option<usize> {
        match self.links[i].motion {
            ChainMotion::Root => None,
            _ => Some(self.links[i].parent),
        }
    }

    /// The arm axis (0..6) that turns link `i` relative to its parent, if any.
    pub fn arm_axis(&self, i: usize) -> Option<usize> {
        match self.links[i].motion {
            ChainMotion::Arm { index, .. } => Some(index),
            _ => None,
        }
    }

    /// Whether some arm axis moves link `i` (one lies between it and the root).
    pub fn moved_by_arm(&self, i: usize) -> bool {
        let mut a = i;
        loop {
            if self.arm_axis(a).is_some() {
                return true;
            }
            match self.parent(a) {
                Some(p) => a = p,
                None => return false,
            }
        }
    }

    /// The sines and cosines of the six joint values, computed as one SIMD batch.
    #[inline]
    pub fn sin_cos(q: &[f64; 6]) -> ([f64; 6], [f64; 6]) {
        let (s0, c0) = f64x4::from([q[0], q[1], q[2], q[3]]).sin_cos();
        let (s1, c1) = f64x4::from([q[4], q[5], 0.0, 0.0]).sin_cos();
        let (s0, c0, s1, c1) = (s0.to_array(), c0.to_array(), s1.to_array(), c1.to_array());
        (
            [s0[0], s0[1], s0[2], s0[3], s1[0], s1[1]],
            [c0[0], c0[1], c0[2], c0[3], c1[0], c1[1]],
        )
    }

    /// `world_from_link` for every link at joint values `q` (in [`Robot::links`] order), into
    /// `out` (at least [`LinkChain::len`] long); equal to [`Robot::link_poses`] to rounding.
    ///
    /// [`Robot::links`]: crate::Robot::links
    /// [`Robot::link_poses`]: crate::Robot::link_poses
    pub fn world_from_links(&self, q: &[f64; 6], gripper_width_m: f64, out: &mut [RigidMat]) {
        let (sin, cos) = Self::sin_cos(q);
        let half_width = 0.5 * gripper_width_m;
        for (i, l) in self.links.iter().enumerate() {
            let local = match l.motion {
                ChainMotion::Root => {
                    out[i] = RigidMat::IDENTITY;
                    continue;
                }
                ChainMotion::Fixed => l.fixed,
                ChainMotion::Arm { index, a, b, c } => {
                    let (s, co) = (sin[index], cos[index]);
                    RigidMat {
                        rot: std::array::from_fn(|r| {
                            std::array::from_fn(|k| a[r][k] + co * b[r][k] + s * c[r][k])
                        }),
                        t: l.fixed.t,
                    }
                }
                ChainMotion::Jaw { dir } => RigidMat {
                    rot: l.fixed.rot,
                    t: std::array::from_fn(|r| l.fixed.t[r] + half_width * dir[r]),
                },
            };
            out[i] = out[l.parent].compose(&local);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Robot;

    fn robots() -> Vec<Robot> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/robots");
        ["manutec_r3.urdf", "kuka_kr6_r900.urdf", "puma_560.urdf"]
            .iter()
            .map(|f| Robot::from_urdf_file(&dir.join(f)).expect("robot loads"))
            .collect()
    }

    /// The chain's frames equal the reference forward kinematics to rounding, for every link
    /// of every shipped arm, at random configurations and gripper openings.
    #[test]
    fn frames_equal_the_reference_forward_kinematics() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for robot in robots() {
            let chain = robot.link_chain();
            let mut out = vec![RigidMat::IDENTITY; chain.len()];
            for _ in 0..500 {
                let q: [f64; 6] = std::array::from_fn(|_| (rnd() - 0.5) * 14.0);
                let width = rnd() * robot.gripper().max_width_m;
                chain.world_from_links(&q, width, &mut out);
                for (i, pose) in robot.link_poses(&q, width).iter().enumerate() {
                    let m = RigidMat::from_iso(pose);
                    for r in 0..3 {
                        assert!((m.t[r] - out[i].t[r]).abs() < 1e-12, "{}", robot.name());
                        for c in 0..3 {
                            assert!((m.rot[r][c] - out[i].rot[r][c]).abs() < 1e-12);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn inverse_and_compose_undo_each_other() {
        let iso = Iso3::new(
            nalgebra::Vector3::new(0.3, -0.2, 1.1),
            nalgebra::Vector3::new(0.4, 1.2, -0.7),
        );
        let m = RigidMat::from_iso(&iso);
        let id = m.compose(&m.inverse());
        for r in 0..3 {
            assert!(id.t[r].abs() < 1e-15);
            for c in 0..3 {
                assert!((id.rot[r][c] - f64::from(u8::from(r == c))).abs() < 1e-15);
            }
        }
    }
}
