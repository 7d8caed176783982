//! The one module that sees `urdf_rs` types: it turns a URDF document into our [`RobotModel`]
//! description, which [`crate::Robot`] then checks and compiles.

use std::path::Path;

use crate::math::{Iso3, Vec3, iso_from_xyz_rpy};
use crate::{Collider, RobotError, Shape};

/// A joint as the URDF states it, before the robot is assembled.
#[derive(Clone, Debug)]
pub(crate) struct UrdfJoint {
    pub name: String,
    pub kind: UrdfJointKind,
    pub parent: String,
    pub child: String,
    pub parent_from_joint: Iso3,
    pub axis: Vec3,
    pub lower: f64,
    pub upper: f64,
    pub max_velocity: f64,
}

/// The joint types the workbench supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum UrdfJointKind {
    Revolute,
    Prismatic,
    Fixed,
}

/// A link as the URDF states it.
#[derive(Clone, Debug)]
pub(crate) struct UrdfLink {
    pub name: String,
    pub colliders: Vec<Collider>,
}

/// The whole URDF document in our terms.
#[derive(Clone, Debug)]
pub(crate) struct RobotModel {
    pub name: String,
    pub links: Vec<UrdfLink>,
    pub joints: Vec<UrdfJoint>,
}

/// Reads and converts a URDF file.
pub(crate) fn read_file(path: &Path) -> Result<RobotModel, RobotError> {
    let text = std::fs::read_to_string(path).map_err(|e| RobotError::Io {
        file: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    read_str(&text, path)
}

/// Converts URDF text; `path` only names the source in errors.
pub(crate) fn read_str(text: &str, path: &Path) -> Result<RobotModel, RobotError> {
    let bad = |reason: String| RobotError::BadUrdf {
        file: path.to_path_buf(),
        reason,
    };
    let urdf = urdf_rs::read_from_string(text).map_err(|e| bad(e.to_string()))?;

    let mut links = Vec::with_capacity(urdf.links.len());
    for link in &urdf.links {
        let mut colliders = Vec::new();
        for c in &link.collision {
            let shape = match &c.geometry {
                urdf_rs::Geometry::Box { size } => Shape::Box {
                    half_extents_m: Vec3::new(size[0], size[1], size[2]) * 0.5,
                },
                urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                    radius_m: *radius,
                    half_length_m: length * 0.5,
                },
                urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                    radius_m: *radius,
                    half_length_m: length * 0.5,
                },
                urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius_m: *radius },
                urdf_rs::Geometry::Mesh { filename, .. } => {
                    return Err(bad(format!(
                        "link `{}`: mesh collision geometry (`{filename}`) is not supported; \
                         use box, cylinder, capsule or sphere",
                        link.name
                    )));
                }
            };
            if !shape.is_valid() {
                return Err(bad(format!(
                    "link `{}`: collision geometry has a non-positive or non-finite size",
                    link.name
                )));
            }
            colliders.push(Collider {
                shape,
                link_from_shape: origin(&c.origin),
            });
        }
        links.push(UrdfLink {
            name: link.name.clone(),
            colliders,
        });
    }

    let mut joints = Vec::with_capacity(urdf.joints.len());
    for j in &urdf.joints {
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute => UrdfJointKind::Revolute,
            urdf_rs::JointType::Prismatic => UrdfJointKind::Prismatic,
            urdf_rs::JointType::Fixed => UrdfJointKind::Fixed,
            ref other => {
                return Err(bad(format!(
                    "joint `{}`: type {other:?} is not supported (revolute, prismatic, fixed)",
                    j.name
                )));
            }
        };
        let axis = Vec3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        if kind != UrdfJointKind::Fixed
            && !(axis.norm() > 1e-9 && axis.iter().all(|a| a.is_finite()))
        {
            return Err(bad(format!(
                "joint `{}`: axis must be a non-zero vector",
                j.name
            )));
        }
        if kind != UrdfJointKind::Fixed
            && (j.limit.lower.is_nan() || j.limit.upper.is_nan() || j.limit.lower > j.limit.upper)
        {
            return Err(bad(format!(
                "joint `{}`: lower limit {} is above upper limit {}",
                j.name, j.limit.lower, j.limit.upper
            )));
        }
        joints.push(UrdfJoint {
            name: j.name.clone(),
            kind,
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            parent_from_joint: origin(&j.origin),
            axis: if kind == UrdfJointKind::Fixed {
                Vec3::z()
            } else {
                axis.normalize()
            },
            lower: j.limit.lower,
            upper: j.limit.upper,
            max_velocity: j.limit.velocity,
        });
    }
    Ok(RobotModel {
        name: urdf.name,
        links,
        joints,
    })
}

fn origin(pose: &urdf_rs::Pose) -> Iso3 {
    iso_from_xyz_rpy(
        [pose.xyz[0], pose.xyz[1], pose.xyz[2]],
        [pose.rpy[0], pose.rpy[1], pose.rpy[2]],
    )
}
