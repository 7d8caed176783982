//! The robot: a serial 6R arm with a spherical wrist and a two-jaw gripper, assembled from a URDF.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use parry3d_f64::query;

use crate::math::{Iso3, Point3, Shape, Vec3, rot_axis};

pub(crate) mod ik;
mod urdf;

use ik::{ArmGeometry, IkError, KinematicState};
use urdf::{RobotModel, UrdfJointKind};

/// Joint values of the six arm axes, radians.
pub type Joints = [f64; 6];

/// A collision primitive attached to a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collider {
    /// The primitive.
    pub shape: Shape,
    /// Its pose in the link frame.
    pub link_from_shape: Iso3,
}

/// A collision primitive placed in the world for a given arm configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlacedShape {
    /// Index into [`Robot::links`].
    pub link: usize,
    /// The primitive.
    pub shape: Shape,
    /// Its pose in the world.
    pub world_from_shape: Iso3,
}

/// One of the six arm axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Lower position limit, radians.
    pub lower_rad: f64,
    /// Upper position limit, radians.
    pub upper_rad: f64,
    /// Speed limit, rad/s.
    pub max_velocity_rad_s: f64,
    /// Acceleration limit, rad/s² (from the joint-limits file next to the URDF).
    pub max_acceleration_rad_s2: f64,
}

/// A link of the robot (arm links, pedestal, gripper body and jaws, tool frame).
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// URDF link name.
    pub name: String,
    /// Its collision primitives.
    pub colliders: Vec<Collider>,
    /// Index of the parent link, `None` for the root.
    pub parent: Option<usize>,
}

/// The two-jaw gripper.
#[derive(Clone, Debug, PartialEq)]
pub struct Gripper {
    /// Fully open distance between the jaws, metres.
    pub max_width_m: f64,
    /// Indices of the jaw links in [`Robot::links`].
    pub jaw_links: Vec<usize>,
    /// The most force a jaw exerts (the jaw joints' URDF `effort`), newtons: the grip force
    /// limit. Infinite when the URDF gives no positive effort.
    pub max_force_n: f64,
}

/// How a link moves relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Motion {
    Fixed,
    /// Arm axis `index` (0..6) rotating about `axis`.
    Arm {
        index: usize,
        axis: nalgebra::Unit<Vec3>,
    },
    /// A gripper jaw sliding along `axis` by half the gripper width.
    Jaw {
        axis: nalgebra::Unit<Vec3>,
    },
}

#[derive(Clone, Debug)]
struct LinkJoint {
    parent_from_joint: Iso3,
    motion: Motion,
}

/// Errors loading a robot.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The file could not be read.
    #[error("{}: cannot read: {reason}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// The URDF is malformed or describes a robot the workbench cannot use.
    #[error("{}: bad URDF: {reason}", file.display())]
    BadUrdf {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// Acceleration limits per joint, read from `<urdf stem>.joint_limits.json` beside the URDF
/// (URDF itself has no acceleration limits; MoveIt keeps them in a side file the same way).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JointLimitsFile {
    max_acceleration_rad_s2: BTreeMap<String, f64>,
}

/// A 6R arm with a spherical wrist, its gripper and collision geometry.
///
/// Architecture invariant: the robot's base frame is the world frame; J1's axis is the world
/// z axis, and the arm turns rigidly about it (with offsets, its plane lies beside or ahead of
/// the axis; see [`ArmGeometry`]).
#[derive(Clone, Debug)]
pub struct Robot {
    name: String,
    source: PathBuf,
    links: Vec<Link>,
    link_joints: Vec<Option<LinkJoint>>,
    joints: Vec<Joint>,
    gripper: Gripper,
    tool_link: usize,
    wrist_link: usize,
    /// The wrist centre in the frame of the link that carries J5.
    wrist_in_wrist_link: Point3,
    /// The wrist centre in the tool frame (constant, since it lies on J6's axis).
    wrist_in_tool: Point3,
    /// The closed-form geometry, or why the arm has none.
    closed_form: Result<ArmGeometry, String>,
    home: Joints,
    /// Link pairs skipped by the self-collision test (adjacent in the tree).
    self_collision_pairs: Vec<(usize, usize)>,
}

impl Robot {
    /// Loads a robot from a URDF file (and its optional `.joint_limits.json` side file).
    pub fn from_urdf_file(path: &Path) -> Result<Robot, RobotError> {
        let model = urdf::read_file(path)?;
        let limits_path = path.with_extension("joint_limits.json");
        let accelerations = if limits_path.exists() {
            let text = std::fs::read_to_string(&limits_path).map_err(|e| RobotError::Io {
                file: limits_path.clone(),
                reason: e.to_string(),
            })?;
            let limits: JointLimitsFile =
                serde_json::from_str(&text).map_err(|e| RobotError::BadUrdf {
                    file: limits_path.clone(),
                    reason: e.to_string(),
                })?;
            limits.max_acceleration_rad_s2
        } else {
            BTreeMap::new()
        };
        Robot::assemble(model, path, &accelerations)
    }

    /// Loads a robot from URDF text; `path` names the source in errors.
    pub fn from_urdf_str(
        text: &str,
        path: &Path,
        max_acceleration_rad_s2: &BTreeMap<String, f64>,
    ) -> Result<Robot, RobotError> {
        let model = urdf::read_str(text, path)?;
        Robot::assemble(model, path, max_acceleration_rad_s2)
    }

    fn assemble(
        model: RobotModel,
        path: &Path,
        accelerations: &BTreeMap<String, f64>,
    ) -> Result<Robot, RobotError> {
        let bad = |reason: String| RobotError::BadUrdf {
            file: path.to_path_buf(),
            reason,
        };

        // Order the links root first, children in document order, so poses can be computed
        // in one pass.
        let index_of: BTreeMap<&str, usize> = model
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let mut parent_joint: Vec<Option<usize>> = vec![None; model.links.len()];
        for (ji, j) in model.joints.iter().enumerate() {
            let child = *index_of.get(j.child.as_str()).ok_or_else(|| {
                bad(format!(
                    "joint `{}`: unknown child link `{}`",
                    j.name, j.child
                ))
            })?;
            if !index_of.contains_key(j.parent.as_str()) {
                return Err(bad(format!(
                    "joint `{}`: unknown parent link `{}`",
                    j.name, j.parent
                )));
            }
            if parent_joint[child].replace(ji).is_some() {
                return Err(bad(format!("link `{}` has two parent joints", j.child)));
            }
        }
        let roots: Vec<usize> = (0..model.links.len())
            .filter(|i| parent_joint[*i].is_none())
            .collect();
        let [root] = roots[..] else {
            return Err(bad(format!(
                "expected exactly one root link, found {}",
                roots.len()
            )));
        };
        let mut order = vec![root];
        let mut k = 0;
        while k < order.len() {
            let parent_name = &model.links[order[k]].name;
            for j in &model.joints {
                if &j.parent == parent_name {
                    order.push(index_of[j.child.as_str()]);
                }
            }
            k += 1;
            if order.len() > model.links.len() {
                return Err(bad("the kinematic tree has a cycle".into()));
            }
        }
        if order.len() != model.links.len() {
            return Err(bad("some links are not connected to the root".into()));
        }
        let new_index: BTreeMap<usize, usize> = order
            .iter()
            .enumerate()
            .map(|(new, old)| (*old, new))
            .collect();

        let tool_old = *index_of
            .get("tool")
            .ok_or_else(|| bad("no link named `tool` (the tool point between the jaws)".into()))?;
        // Arm joints: the revolute joints on the path from the root to the tool link.
        let mut chain = Vec::new();
        let mut at = tool_old;
        while let Some(ji) = parent_joint[at] {
            chain.push(ji);
            at = index_of[model.joints[ji].parent.as_str()];
        }
        chain.reverse();
        let arm_joints: Vec<usize> = chain
            .iter()
            .copied()
            .filter(|ji| model.joints[*ji].kind == UrdfJointKind::Revolute)
            .collect();
        if arm_joints.len() != 6 {
            return Err(bad(format!(
                "expected 6 revolute joints between the root and `tool`, found {}",
                arm_joints.len()
            )));
        }
        if let Some(j) = chain
            .iter()
            .map(|ji| &model.joints[*ji])
            .find(|j| j.kind == UrdfJointKind::Prismatic)
        {
            return Err(bad(format!(
                "prismatic joint `{}` on the arm chain",
                j.name
            )));
        }

        let mut links = Vec::with_capacity(order.len());
        let mut link_joints = Vec::with_capacity(order.len());
        let mut jaw_links = Vec::new();
        let mut max_width_m = f64::INFINITY;
        let mut max_force_n = f64::INFINITY;
        for &old in &order {
            let l = &model.links[old];
            let parent =
                parent_joint[old].map(|ji| new_index[&index_of[model.joints[ji].parent.as_str()]]);
            links.push(Link {
                name: l.name.clone(),
                colliders: l.colliders.clone(),
                parent,
            });
            link_joints.push(parent_joint[old].map(|ji| {
                let j = &model.joints[ji];
                let axis = nalgebra::Unit::new_normalize(j.axis);
                let motion = match j.kind {
                    UrdfJointKind::Fixed => Motion::Fixed,
                    UrdfJointKind::Revolute => match arm_joints.iter().position(|a| *a == ji) {
                        Some(index) => Motion::Arm { index, axis },
                        None => Motion::Fixed,
                    },
                    UrdfJointKind::Prismatic => Motion::Jaw { axis },
                };
                LinkJoint {
                    parent_from_joint: j.parent_from_joint,
                    motion,
                }
            }));
            if let Some(ji) = parent_joint[old] {
                let j = &model.joints[ji];
                if j.kind == UrdfJointKind::Prismatic {
                    jaw_links.push(links.len() - 1);
                    max_width_m = max_width_m.min(2.0 * j.upper);
                    if j.effort > 0.0 {
                        max_force_n = max_force_n.min(j.effort);
                    }
                }
                if j.kind == UrdfJointKind::Revolute && !arm_joints.contains(&ji) {
                    return Err(bad(format!(
                        "revolute joint `{}` is not on the arm chain; only 6 arm axes are supported",
                        j.name
                    )));
                }
            }
        }
        if jaw_links.len() != 2 {
            return Err(bad(format!(
                "expected a gripper with two prismatic jaws, found {} prismatic joints",
                jaw_links.len()
            )));
        }

        let mut joints = Vec::with_capacity(6);
        for &ji in &arm_joints {
            let j = &model.joints[ji];
            let acc = accelerations.get(&j.name).copied().unwrap_or(f64::INFINITY);
            if !(j.max_velocity.is_finite() && j.max_velocity > 0.0) {
                return Err(bad(format!(
                    "joint `{}`: velocity limit must be a positive finite number",
                    j.name
                )));
            }
            joints.push(Joint {
                name: j.name.clone(),
                lower_rad: j.lower,
                upper_rad: j.upper,
                max_velocity_rad_s: j.max_velocity,
                max_acceleration_rad_s2: acc,
            });
        }
        for name in accelerations.keys() {
            if !joints.iter().any(|j| &j.name == name) {
                return Err(bad(format!(
                    "joint limits file names unknown arm joint `{name}`"
                )));
            }
        }

        let tool_link = new_index[&tool_old];
        let wrist_link = new_index[&index_of[model.joints[arm_joints[4]].child.as_str()]];
        let mut robot = Robot {
            name: model.name,
            source: path.to_path_buf(),
            links,
            link_joints,
            joints,
            gripper: Gripper {
                max_width_m,
                jaw_links,
                max_force_n,
            },
            tool_link,
            wrist_link,
            wrist_in_wrist_link: Point3::origin(),
            wrist_in_tool: Point3::origin(),
            closed_form: Err(String::new()),
            home: [0.0; 6],
            self_collision_pairs: Vec::new(),
        };
        robot.check_spherical_wrist().map_err(bad)?;
        robot.closed_form = ArmGeometry::derive(&robot);
        robot.self_collision_pairs = robot.collision_pairs();
        Ok(robot)
    }

    /// Verifies that the J4–J6 axes meet in one point (the wrist centre) and records it.
    fn check_spherical_wrist(&mut self) -> Result<(), String> {
        let zero = [0.0; 6];
        let frames = self.joint_frames(&zero);
        let (o4, a4) = frames[3];
        let (o5, _) = frames[4];
        let (o6, a6) = frames[5];
        let off_axis = |o: &Point3, a: &Vec3, p: &Point3| (p - o).cross(a).norm();
        if off_axis(&o4, &a4, &o5) > 1e-9 || off_axis(&o6, &a6, &o5) > 1e-9 {
            return Err("the wrist is not spherical: J4 and J6 axes do not pass through J5".into());
        }
        let poses = self.link_poses(&zero, 0.0);
        self.wrist_in_wrist_link = poses[self.wrist_link].inverse() * o5;
        self.wrist_in_tool = poses[self.tool_link].inverse() * o5;
        Ok(())
    }

    /// Non-adjacent link pairs that carry colliders: links more than two joints apart in the
    /// tree. Closer pairs touch by design (a joint housing overlaps both links).
    fn collision_pairs(&self) -> Vec<(usize, usize)> {
        let depth_path = |mut i: usize| {
            let mut path = vec![i];
            while let Some(p) = self.links[i].parent {
                path.push(p);
                i = p;
            }
            path
        };
        let mut pairs = Vec::new();
        for a in 0..self.links.len() {
            for b in a + 1..self.links.len() {
                if self.links[a].colliders.is_empty() || self.links[b].colliders.is_empty() {
                    continue;
                }
                let pa = depth_path(a);
                let pb = depth_path(b);
                let common = pa.iter().position(|x| pb.contains(x)).unwrap_or(pa.len());
                let common_b = pb
                    .iter()
                    .position(|x| Some(x) == pa.get(common))
                    .unwrap_or(pb.len());
                if common + common_b > 2 {
                    pairs.push((a, b));
                }
            }
        }
        pairs
    }

    /// Sets the home pose (from the world file).
    pub(crate) fn set_home(&mut self, home: Joints) {
        self.home = home;
    }

    /// The robot's name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The URDF file this robot came from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// The six arm axes, J1 first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Every link, root first (each link after its parent).
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// The gripper.
    pub fn gripper(&self) -> &Gripper {
        &self.gripper
    }

    /// The home pose.
    pub fn home(&self) -> Joints {
        self.home
    }

    /// Index of the tool link (the tool point between the jaws).
    pub fn tool_link(&self) -> usize {
        self.tool_link
    }

    /// Whether the closed-form inverse kinematics applies (otherwise the numeric solver runs).
    pub fn has_closed_form_ik(&self) -> bool {
        self.closed_form.is_ok()
    }

    /// The arm's kinematic parameters derived from the URDF (offsets, lengths), if the closed
    /// form applies.
    pub fn arm_geometry(&self) -> Option<&ArmGeometry> {
        self.closed_form.as_ref().ok()
    }

    /// Why the closed form does not apply (J1 not vertical, J3 not parallel to J2, …), if it
    /// does not.
    pub fn closed_form_refusal(&self) -> Option<&str> {
        self.closed_form.as_ref().err().map(String::as_str)
    }

    /// The numeric (damped least-squares) wrist-centre IK with the hand fixed as in
    /// [`Robot::ik_wrist`], whether or not a closed form exists: the check of the closed form.
    pub fn ik_wrist_numeric(
        &self,
        wrist_in_world: &Point3,
        state: KinematicState,
    ) -> Result<Joints, IkError> {
        if !(wrist_in_world.x.is_finite()
            && wrist_in_world.y.is_finite()
            && wrist_in_world.z.is_finite())
        {
            return Err(IkError::NonFinite);
        }
        let phi = wrist_in_world.y.atan2(wrist_in_world.x);
        ik::solve_numeric(self, wrist_in_world, &crate::math::hand_down(phi), state)
    }

    /// Forward kinematics: `world_from_link` for every link, in [`Robot::links`] order.
    pub fn link_poses(&self, q: &Joints, gripper_width_m: f64) -> Vec<Iso3> {
        let mut poses: Vec<Iso3> = Vec::with_capacity(self.links.len());
        for (i, lj) in self.link_joints.iter().enumerate() {
            let pose = match (lj, self.links[i].parent) {
                (Some(lj), Some(parent)) => {
                    let motion = match lj.motion {
                        Motion::Fixed => Iso3::identity(),
                        Motion::Arm { index, axis } => Iso3::from_parts(
                            nalgebra::Translation3::identity(),
                            rot_axis(&axis, q[index]),
                        ),
                        Motion::Jaw { axis } => Iso3::from_parts(
                            (axis.into_inner() * (gripper_width_m * 0.5)).into(),
                            nalgebra::UnitQuaternion::identity(),
                        ),
                    };
                    poses[parent] * lj.parent_from_joint * motion
                }
                _ => Iso3::identity(),
            };
            poses.push(pose);
        }
        poses
    }

    /// The kinematic tree prepared for fast, allocation-free forward kinematics (matrix frames,
    /// batched sines and cosines): what a checker that places the arm at every sample of a
    /// motion uses to bound distances; exact queries keep [`Robot::link_poses`].
    pub fn link_chain(&self) -> crate::chain::LinkChain {
        use crate::chain::JointPart;
        crate::chain::LinkChain::new(self.link_joints.iter().enumerate().map(|(i, lj)| {
            match (lj, self.links[i].parent) {
                (Some(lj), Some(parent)) => {
                    let part = match lj.motion {
                        Motion::Fixed => JointPart::Fixed,
                        Motion::Arm { index, axis } => JointPart::Arm {
                            index,
                            axis: [axis.x, axis.y, axis.z],
                        },
                        Motion::Jaw { axis } => JointPart::Jaw {
                            axis: [axis.x, axis.y, axis.z],
                        },
                    };
                    (parent, lj.parent_from_joint, part)
                }
                _ => (0, Iso3::identity(), JointPart::Root),
            }
        }))
    }

    /// A point on and the world direction of each arm axis for configuration `q`.
    pub fn joint_axes(&self, q: &Joints) -> [(Point3, Vec3); 6] {
        self.joint_frames(q)
    }

    /// Origin and world direction of each arm axis for configuration `q`.
    pub(crate) fn joint_frames(&self, q: &Joints) -> [(Point3, Vec3); 6] {
        let poses = self.link_poses(q, 0.0);
        let mut out = [(Point3::origin(), Vec3::z()); 6];
        for (i, lj) in self.link_joints.iter().enumerate() {
            if let (Some(lj), Some(parent)) = (lj, self.links[i].parent)
                && let Motion::Arm { index, axis } = lj.motion
            {
                let world_from_joint = poses[parent] * lj.parent_from_joint;
                out[index] = (
                    world_from_joint * Point3::origin(),
                    world_from_joint * axis.into_inner(),
                );
            }
        }
        out
    }

    /// The wrist centre (the intersection of the J4–J6 axes) in the world.
    pub fn wrist_centre(&self, q: &Joints) -> Point3 {
        self.link_poses(q, 0.0)[self.wrist_link] * self.wrist_in_wrist_link
    }

    /// `world_from_tool`: the tool point between the jaws and the hand orientation.
    pub fn tool_pose(&self, q: &Joints) -> Iso3 {
        self.link_poses(q, 0.0)[self.tool_link]
    }

    /// Where the wrist centre must be for the tool to be at `world_from_tool`.
    pub fn wrist_for_tool(&self, world_from_tool: &Iso3) -> Point3 {
        world_from_tool * self.wrist_in_tool
    }

    /// The wrist centre in the tool frame.
    pub fn wrist_in_tool(&self) -> Point3 {
        self.wrist_in_tool
    }

    /// Checks `q` against the joint limits.
    pub fn check_limits(&self, q: &Joints) -> Result<(), IkError> {
        for (joint, (value, j)) in q.iter().zip(&self.joints).enumerate() {
            if !value.is_finite() || *value < j.lower_rad - 1e-12 || *value > j.upper_rad + 1e-12 {
                return Err(IkError::JointLimit {
                    joint,
                    value_rad: *value,
                    lower_rad: j.lower_rad,
                    upper_rad: j.upper_rad,
                });
            }
        }
        Ok(())
    }

    /// Inverse kinematics for the wrist centre with the hand fixed: gripper pointing down, its
    /// yaw following the azimuth φ of the wrist centre (see [`crate::math::hand_down`]).
    pub fn ik_wrist(
        &self,
        wrist_in_world: &Point3,
        state: KinematicState,
    ) -> Result<Joints, IkError> {
        let phi = wrist_in_world.y.atan2(wrist_in_world.x);
        let world_from_tool_rot = crate::math::hand_down(phi);
        self.ik_wrist_oriented(wrist_in_world, &world_from_tool_rot, state)
    }

    /// Inverse kinematics for a full tool pose.
    pub fn ik_tool(
        &self,
        world_from_tool: &Iso3,
        state: KinematicState,
    ) -> Result<Joints, IkError> {
        let wrist = self.wrist_for_tool(world_from_tool);
        self.ik_wrist_oriented(&wrist, &world_from_tool.rotation, state)
    }

    fn ik_wrist_oriented(
        &self,
        wrist: &Point3,
        world_from_tool_rot: &crate::math::Rot3,
        state: KinematicState,
    ) -> Result<Joints, IkError> {
        if !(wrist.x.is_finite() && wrist.y.is_finite() && wrist.z.is_finite()) {
            return Err(IkError::NonFinite);
        }
        match &self.closed_form {
            Ok(cf) => cf.solve(self, wrist, world_from_tool_rot, state),
            Err(_) => ik::solve_numeric(self, wrist, world_from_tool_rot, state),
        }
    }

    /// Every collision primitive placed in the world for configuration `q`.
    pub fn placed_shapes(&self, q: &Joints, gripper_width_m: f64) -> Vec<PlacedShape> {
        let poses = self.link_poses(q, gripper_width_m);
        let mut out = Vec::new();
        for (i, link) in self.links.iter().enumerate() {
            for c in &link.colliders {
                out.push(PlacedShape {
                    link: i,
                    shape: c.shape,
                    world_from_shape: poses[i] * c.link_from_shape,
                });
            }
        }
        out
    }

    /// The first pair of non-adjacent links in contact, if any.
    pub fn self_collision(&self, q: &Joints, gripper_width_m: f64) -> Option<(usize, usize)> {
        let shapes = self.placed_shapes(q, gripper_width_m);
        let parry: Vec<(usize, Iso3, parry3d_f64::shape::SharedShape)> = shapes
            .iter()
            .map(|s| {
                let (shape_from_parry, p) = s.shape.to_parry();
                (s.link, s.world_from_shape * shape_from_parry, p)
            })
            .collect();
        for &(a, b) in &self.self_collision_pairs {
            for (la, pa, sa) in parry.iter().filter(|s| s.0 == a) {
                for (_, pb, sb) in parry.iter().filter(|s| s.0 == b) {
                    if query::intersection_test(pa, sa.as_ref(), pb, sb.as_ref()).unwrap_or(true) {
                        return Some((*la, b));
                    }
                }
            }
        }
        None
    }

    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }
}
