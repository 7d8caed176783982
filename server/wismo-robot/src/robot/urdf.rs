//! The one module that sees `urdf_rs` types: it turns a URDF document into our [`RobotModel`]
//! description, which [`crate::Robot`] then checks and compiles.

use std::path::Path;

use super::{Collider, RobotError};
use crate::math::{Iso3, Shape, Vec3, iso_from_xyz_rpy};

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
    /// The URDF's `effort` limit (force for a prismatic joint, torque for a revolute one).
    pub effort: f64,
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
    // The XML reader recurses once per level of nesting, is quadratic in the attributes of a
    // tag (RUSTSEC-2026-0194, quick-xml before 0.41, which urdf-rs requires), and says neither
    // where an element is left open nor which closing tag does not match: check the tags first.
    if text.len() > MAX_URDF_BYTES {
        return Err(bad(format!(
            "{} bytes; a URDF may have at most {MAX_URDF_BYTES}",
            text.len()
        )));
    }
    check_tags(text).map_err(bad)?;
    let urdf = urdf_rs::read_from_string(text).map_err(|e| bad(e.to_string()))?;

    let mut links = Vec::with_capacity(urdf.links.len());
    for link in &urdf.links {
        let mut colliders = Vec::new();
        for c in &link.collision {
            // A mesh is represented by its bounding box in the collision frame, at this pose.
            let mut mesh_box = None;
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
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let (shape, shape_from_box) = link_mesh(path, filename, scale.as_ref())
                        .map_err(|e| bad(format!("link `{}`: {e}", link.name)))?;
                    mesh_box = Some(shape_from_box);
                    shape
                }
            };
            if !shape.is_valid() {
                return Err(bad(format!(
                    "link `{}`: collision geometry needs positive sizes of at most {} m",
                    link.name,
                    crate::math::MAX_LENGTH_M
                )));
            }
            let link_from_shape = origin(&c.origin)
                .map_err(|e| bad(format!("link `{}`: collision origin {e}", link.name)))?
                * mesh_box.unwrap_or_else(Iso3::identity);
            colliders.push(Collider {
                shape,
                link_from_shape,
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
        // The norm, not just the components, must be finite: `1e300 0 0` normalises to NaN.
        if kind != UrdfJointKind::Fixed && !(axis.norm().is_finite() && axis.norm() > 1e-9) {
            return Err(bad(format!(
                "joint `{}`: axis must be a non-zero vector of finite length",
                j.name
            )));
        }
        if kind != UrdfJointKind::Fixed
            && !(j.limit.lower.is_finite()
                && j.limit.upper.is_finite()
                && j.limit.lower <= j.limit.upper)
        {
            return Err(bad(format!(
                "joint `{}`: limits must be finite, the lower limit {} at most the upper limit {}",
                j.name, j.limit.lower, j.limit.upper
            )));
        }
        let parent_from_joint =
            origin(&j.origin).map_err(|e| bad(format!("joint `{}`: origin {e}", j.name)))?;
        joints.push(UrdfJoint {
            name: j.name.clone(),
            kind,
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            parent_from_joint,
            axis: if kind == UrdfJointKind::Fixed {
                Vec3::z()
            } else {
                axis.normalize()
            },
            lower: j.limit.lower,
            upper: j.limit.upper,
            max_velocity: j.limit.velocity,
            effort: j.limit.effort,
        });
    }
    Ok(RobotModel {
        name: urdf.name,
        links,
        joints,
    })
}

/// A link's collision mesh as a box: the mesh file (relative to the URDF's folder, or a
/// `file://` path) read with the URDF's scale, and its bounding box in the collision frame,
/// which contains the link's solid (so the c-space and the exact check stay conservative; arm
/// links are near-convex, so little is lost). Returns the box and its pose in that frame.
fn link_mesh(
    urdf_path: &Path,
    filename: &str,
    scale: Option<&urdf_rs::Vec3>,
) -> Result<(Shape, Iso3), String> {
    if filename.starts_with("package://") {
        return Err(format!(
            "mesh `{filename}`: `package://` names need a ROS package path; name the mesh \
             relative to the URDF file (or as `file://` and an absolute path)"
        ));
    }
    let file = match filename.strip_prefix("file://") {
        Some(abs) => std::path::PathBuf::from(abs),
        None => urdf_path
            .parent()
            .map_or_else(|| Path::new(filename).to_path_buf(), |d| d.join(filename)),
    };
    let mut options = crate::mesh::MeshOptions::default();
    if let Some(s) = scale {
        options.scale = Vec3::new(s[0], s[1], s[2]);
    }
    let mesh = crate::mesh::Mesh::import_file(&file, &options).map_err(|e| e.to_string())?;
    let (lo, hi) = mesh.aabb_m();
    let half = (hi - lo) * 0.5;
    let centre = nalgebra::center(&lo, &hi);
    // A flat mesh (a plate) still gets a box of some thickness.
    let half_extents_m = half.map(|h| h.max(1e-4));
    Ok((
        Shape::Box { half_extents_m },
        Iso3::translation(centre.x, centre.y, centre.z),
    ))
}

/// How deep URDF elements may nest; a URDF needs five levels (robot, link, collision,
/// geometry, box).
const MAX_XML_DEPTH: usize = 64;

/// The most attributes a URDF tag may have; URDF's own tags have at most four.
const MAX_XML_ATTRIBUTES: usize = 64;

/// The largest URDF text, bytes (a six-axis arm with primitive shapes takes a few kilobytes).
const MAX_URDF_BYTES: usize = 4 << 20;

/// Checks that elements nest at most [`MAX_XML_DEPTH`] deep, that tags have at most
/// [`MAX_XML_ATTRIBUTES`] attributes and that every element is closed by its own closing tag;
/// the error starts with the line. A scan of tags only, skipping comments, CDATA, declarations
/// and quoted attribute values: everything else about the document is the XML reader's
/// business.
fn check_tags(text: &str) -> Result<(), String> {
    let line_at = |i: usize| text[..i].matches('\n').count() + 1;
    // The open elements: name and where the opening tag starts.
    let mut open: Vec<(&str, usize)> = Vec::new();
    let mut i = 0;
    while let Some(off) = text[i..].find('<') {
        let start = i + off;
        let rest = &text[start..];
        let skip_to = |end: &str| rest.find(end).map_or(text.len(), |e| start + e + end.len());
        if rest.starts_with("<!--") {
            i = skip_to("-->");
        } else if rest.starts_with("<![CDATA[") {
            i = skip_to("]]>");
        } else if rest.starts_with("<?") {
            i = skip_to("?>");
        } else if rest.starts_with("<!") {
            i = skip_to(">");
        } else if let Some(tag) = rest.strip_prefix("</") {
            let name = tag_name(tag);
            match open.pop() {
                Some((opened, _)) if opened == name => {}
                Some((opened, at)) => {
                    return Err(format!(
                        "line {}: `</{name}>` closes `<{opened}>` of line {}",
                        line_at(start),
                        line_at(at)
                    ));
                }
                None => {
                    return Err(format!(
                        "line {}: `</{name}>` closes no element",
                        line_at(start)
                    ));
                }
            }
            i = skip_to(">");
        } else {
            // An opening tag: find its end outside quoted values, counting the attributes.
            let mut quote = None;
            let mut end = None;
            let mut attributes = 0;
            for (k, c) in rest.char_indices().skip(1) {
                match (quote, c) {
                    (Some(q), c) if c == q => quote = None,
                    (Some(_), _) => {}
                    (None, '"' | '\'') => quote = Some(c),
                    (None, '=') => attributes += 1,
                    (None, '>') => {
                        end = Some(k);
                        break;
                    }
                    _ => {}
                }
            }
            if attributes > MAX_XML_ATTRIBUTES {
                return Err(format!(
                    "line {}: a tag with more than {MAX_XML_ATTRIBUTES} attributes",
                    line_at(start)
                ));
            }
            let Some(end) = end else {
                return Err(format!(
                    "line {}: a tag is not closed by `>`",
                    line_at(start)
                ));
            };
            if !rest[..end].ends_with('/') {
                open.push((tag_name(&rest[1..end]), start));
                if open.len() > MAX_XML_DEPTH {
                    return Err(format!(
                        "line {}: elements nested more than {MAX_XML_DEPTH} deep",
                        line_at(start)
                    ));
                }
            }
            i = start + end + 1;
        }
    }
    match open.last() {
        Some((name, at)) => Err(format!("line {}: `<{name}>` is not closed", line_at(*at))),
        None => Ok(()),
    }
}

/// The element name at the start of a tag's text (after `<` or `</`).
fn tag_name(tag: &str) -> &str {
    tag.split(|c: char| c.is_whitespace() || c == '/' || c == '>')
        .next()
        .unwrap_or("")
}

/// An origin's pose; the error completes "origin …".
fn origin(pose: &urdf_rs::Pose) -> Result<Iso3, String> {
    let xyz = [pose.xyz[0], pose.xyz[1], pose.xyz[2]];
    let rpy = [pose.rpy[0], pose.rpy[1], pose.rpy[2]];
    if !xyz.iter().all(|x| crate::math::is_length(*x)) || !rpy.iter().all(|a| a.is_finite()) {
        return Err(format!(
            "must have finite xyz within {} m and finite rpy, found xyz {xyz:?} rpy {rpy:?}",
            crate::math::MAX_LENGTH_M
        ));
    }
    Ok(iso_from_xyz_rpy(xyz, rpy))
}
