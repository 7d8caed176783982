//! What the viewer shows of the cell, and how it is laid out in Rerun's entity tree.
//!
//! Entity tree (Z up, metres):
//! - `world/floor`: the floor plate.
//! - `world/robot/<link>`: one entity per link; its `Transform3D` is `world_from_link` on the
//!   `sim_time` timeline, logged again for every arm state. Collision shapes are children
//!   `world/robot/<link>/collision/<i>` with a static `link_from_shape` transform.
//! - `robot/joints_rad` (six series) and `robot/gripper_width_m`: scalar plots.
//! - `world/objects/<name>`: one entity per modelled object with `world_from_object`; its shapes
//!   are children `…/shape/<i>`, or for a CAD part its triangle mesh `…/mesh` (a `Mesh3D`);
//!   its name is `…/label`, a point above its top in a dark label (light text reads on it
//!   whatever the object's colour), raised where it would cover a neighbour's label.
//!
//! Flat link entities (all relative to `world`) keep the layout independent of the URDF tree;
//! the kinematics stays in the robot crate.

use std::sync::Arc;

use rerun::RecordingStream;

use crate::VizError;
use crate::recording::Recording;
use wismo_robot::math::{Iso3, f32x3, quat_xyzw_f32};
use wismo_robot::{Collider, Joints, Mesh, Robot, Shape, SharedMesh};

/// One modelled object of the work cell, as the viewer draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectScene {
    /// Instance name (`freezer`, `probe_1`).
    pub name: String,
    /// Its class (picks the colour, so all instances of a class look alike).
    pub class: String,
    /// `world_from_object`.
    pub world_from_object: Iso3,
    /// Geometry in the object frame.
    pub shapes: Vec<Collider>,
    /// The CAD mesh of a mesh object (`Object::mesh`), object frame: drawn instead of `shapes`
    /// (which are then only its bounding box).
    pub mesh: Option<SharedMesh>,
}

/// Everything static about the cell: the robot model (links, collision shapes, kinematics) and
/// the objects.
#[derive(Clone, Debug)]
pub struct WorldScene {
    /// World name.
    pub name: String,
    /// The robot; its forward kinematics places the links for every arm state.
    pub robot: Arc<Robot>,
    /// Modelled objects.
    pub objects: Vec<ObjectScene>,
    /// Half extents of the floor plate in x and y, metres (drawn just below z = 0).
    pub floor_half_extents_m: [f64; 2],
}

const ROBOT_COLOR: [u8; 4] = [235, 140, 52, 255];
const GRIPPER_COLOR: [u8; 4] = [150, 150, 160, 255];
/// Object names are drawn on this (dark) colour, readable whatever the object's colour.
const LABEL_COLOR: [u8; 4] = [30, 32, 38, 255];
const FLOOR_COLOR: [u8; 4] = [90, 90, 100, 255];
/// Object colours, picked by class name.
const PALETTE: [[u8; 4]; 6] = [
    [66, 135, 245, 255],
    [72, 199, 116, 255],
    [222, 78, 95, 255],
    [164, 104, 230, 255],
    [240, 200, 60, 255],
    [64, 196, 206, 255],
];

type Result<T> = std::result::Result<T, VizError>;

fn transform(pose: &Iso3) -> rerun::Transform3D {
    rerun::Transform3D::from_translation_rotation(
        f32x3(&pose.translation.vector),
        rerun::Quaternion::from_xyzw(quat_xyzw_f32(&pose.rotation)),
    )
}

/// Axes convention of the cell and of the c-space, logged once per recording.
pub(crate) fn log_setup(rec: &mut Recording) -> Result<()> {
    rec.each(|r| {
        r.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        // The c-space's axes are (r, φ, z): z up as in the cell.
        r.log_static("cspace", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
    })?;
    Ok(())
}

/// The static scene, with the arm in its home pose (gripper open) at time 0.
pub(crate) fn log_world(rec: &mut Recording, world: &WorldScene) -> Result<()> {
    let [fx, fy] = world.floor_half_extents_m;
    let robot = &world.robot;
    let jaws = &robot.gripper().jaw_links;
    let home = robot.link_poses(&robot.home(), robot.gripper().max_width_m);
    let labels = label_heights(&world.objects);
    // The home pose and the objects' poses go on the timeline's start rather than as static
    // data, so that later arm states and moved objects (logged on `sim_time`) can move them.
    rec.at(0.0);
    rec.each(|r| {
        r.log_static(
            "world/floor",
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [[0.0, 0.0, -0.005]],
                [[fx as f32, fy as f32, 0.005]],
            )
            .with_colors([FLOOR_COLOR])
            .with_fill_mode(rerun::FillMode::Solid),
        )?;
        for (index, link) in robot.links().iter().enumerate() {
            let path = link_path(&link.name);
            let color = if jaws.contains(&index) {
                GRIPPER_COLOR
            } else {
                ROBOT_COLOR
            };
            for (i, collider) in link.colliders.iter().enumerate() {
                let shape_path = format!("{path}/collision/{i}");
                log_shape(r, &shape_path, collider, color, None)?;
            }
        }
        for (object, label_z) in world.objects.iter().zip(&labels) {
            let path = format!("world/objects/{}", object.name);
            let color = class_color(&object.class);
            r.log_static(
                format!("{path}/label"),
                &rerun::Points3D::new([[0.0, 0.0, *label_z as f32]])
                    .with_radii([0.004])
                    .with_colors([LABEL_COLOR])
                    .with_labels([object.name.as_str()]),
            )?;
            if let Some(mesh) = &object.mesh {
                r.log_static(format!("{path}/mesh"), &mesh3d(mesh, color))?;
                continue;
            }
            for (i, collider) in object.shapes.iter().enumerate() {
                log_shape(r, &format!("{path}/shape/{i}"), collider, color, None)?;
            }
        }
        Ok(())
    })?;
    // The poses are what the cell looks like now: the live stream's keyframes send them again.
    for (link, world_from_link) in robot.links().iter().zip(&home) {
        rec.log_state(&link_path(&link.name), &transform(world_from_link))?;
    }
    for object in &world.objects {
        let path = format!("world/objects/{}", object.name);
        rec.log_state(&path, &transform(&object.world_from_object))?;
    }
    rec.robot = Some(Arc::clone(robot));
    Ok(())
}

/// Labels stand this far above an object's top, metres.
const LABEL_ABOVE_M: f64 = 0.03;
/// Two labels closer than this horizontally (metres, at the objects' start poses) are
/// stacked: the later one is raised by [`LABEL_STEP_M`] until it clears the others.
const LABEL_NEAR_M: f64 = 0.25;
/// See [`LABEL_NEAR_M`].
const LABEL_STEP_M: f64 = 0.1;

/// The height of each object's label above its origin (object frame): above its top, raised
/// where a nearby object's label stands at about the same height, so names do not overlap.
fn label_heights(objects: &[ObjectScene]) -> Vec<f64> {
    let mut placed: Vec<(wismo_robot::Vec3, f64)> = Vec::new();
    let mut out = Vec::with_capacity(objects.len());
    for o in objects {
        let origin = o.world_from_object.translation.vector;
        let mut z = top_of(o) + LABEL_ABOVE_M;
        // Each step clears at least one label, so this ends.
        while let Some((_, other)) = placed.iter().find(|(p, w)| {
            (p.xy() - origin.xy()).norm() < LABEL_NEAR_M
                && (w - (origin.z + z)).abs() < LABEL_STEP_M * 0.9
        }) {
            z = other - origin.z + LABEL_STEP_M;
        }
        placed.push((origin, origin.z + z));
        out.push(z);
    }
    out
}

/// The highest point of an object in its own frame (its shapes' or mesh's top), metres.
fn top_of(o: &ObjectScene) -> f64 {
    if let Some(mesh) = &o.mesh {
        return mesh.vertices_m().iter().map(|v| v.z).fold(0.0, f64::max);
    }
    o.shapes
        .iter()
        .map(|c| {
            let reach = match c.shape {
                Shape::Box { half_extents_m } => half_extents_m.norm(),
                Shape::Cylinder {
                    radius_m,
                    half_length_m,
                } => radius_m.hypot(half_length_m),
                Shape::Capsule {
                    radius_m,
                    half_length_m,
                } => radius_m + half_length_m,
                Shape::Sphere { radius_m } => radius_m,
            };
            // Upright shapes reach their half height exactly; a turned one at most `reach`.
            let upright = match c.shape {
                Shape::Box { half_extents_m } => half_extents_m.z,
                Shape::Cylinder { half_length_m, .. } => half_length_m,
                Shape::Capsule {
                    radius_m,
                    half_length_m,
                } => radius_m + half_length_m,
                Shape::Sphere { radius_m } => radius_m,
            };
            let turned = c.link_from_shape.rotation.angle() > 1e-6;
            c.link_from_shape.translation.vector.z + if turned { reach } else { upright }
        })
        .fold(0.0, f64::max)
}

/// The arm at `joints` with the gripper `gripper_width_m` open, at `sim_time_secs`.
pub(crate) fn log_arm_state(
    rec: &mut Recording,
    sim_time_secs: f64,
    joints: &Joints,
    gripper_width_m: f64,
) -> Result<()> {
    let Some(robot) = rec.robot.clone() else {
        return Err(VizError::NoWorld);
    };
    rec.at(sim_time_secs);
    let poses = robot.link_poses(joints, gripper_width_m);
    for (link, world_from_link) in robot.links().iter().zip(&poses) {
        rec.log_state(&link_path(&link.name), &transform(world_from_link))?;
    }
    rec.each(|r| {
        r.log(
            "robot/gripper_width_m",
            &rerun::Scalars::single(gripper_width_m),
        )?;
        // One plot with six series, so the 3-D view keeps most of the viewer.
        r.log("robot/joints_rad", &rerun::Scalars::new(*joints))
    })?;
    Ok(())
}

/// The entity of a robot link.
fn link_path(link: &str) -> String {
    format!("world/robot/{link}")
}

fn class_color(class: &str) -> [u8; 4] {
    // FNV-1a: a stable hash, so the colours do not change between runs.
    let mut h: u32 = 0x811c_9dc5;
    for b in class.bytes() {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    PALETTE[h as usize % PALETTE.len()]
}

/// A mesh as Rerun draws it: its triangles with area-weighted vertex normals (smooth shading
/// of tessellated curves; CAD edges stay visible where the vertices are not shared).
fn mesh3d(mesh: &Mesh, color: [u8; 4]) -> rerun::Mesh3D {
    let vertices = mesh.vertices_m();
    let mut normals = vec![wismo_robot::Vec3::zeros(); vertices.len()];
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        // The cross product's length is twice the area: larger triangles weigh more.
        let n = (b - a).cross(&(c - a));
        for i in t {
            normals[*i as usize] += n;
        }
    }
    let [r, g, b, a] = color;
    rerun::Mesh3D::new(vertices.iter().map(wismo_robot::math::point_f32x3))
        .with_triangle_indices(mesh.triangles().iter().copied())
        .with_vertex_normals(
            normals
                .iter()
                .map(|n| f32x3(&n.try_normalize(0.0).unwrap_or_else(wismo_robot::Vec3::z))),
        )
        .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(r, g, b, a))
}

fn log_shape(
    rec: &RecordingStream,
    path: &str,
    collider: &Collider,
    color: [u8; 4],
    label: Option<&str>,
) -> std::result::Result<(), rerun::RecordingStreamError> {
    rec.log_static(path, &transform(&collider.link_from_shape))?;
    let labels: Vec<&str> = label.into_iter().collect();
    match collider.shape {
        Shape::Box { half_extents_m } => rec.log_static(
            path,
            &rerun::Boxes3D::from_half_sizes([f32x3(&half_extents_m)])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_labels(labels),
        )?,
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => rec.log_static(
            path,
            // Rerun's cylinders are centred on the origin along z, like ours.
            &rerun::Cylinders3D::from_lengths_and_radii(
                [2.0 * half_length_m as f32],
                [radius_m as f32],
            )
            .with_colors([color])
            .with_fill_mode(rerun::FillMode::Solid)
            .with_labels(labels),
        )?,
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => rec.log_static(
            path,
            // Rerun's capsules start at the origin and extend along +z; ours are centred.
            &rerun::Capsules3D::from_lengths_and_radii(
                [2.0 * half_length_m as f32],
                [radius_m as f32],
            )
            .with_translations([[0.0, 0.0, -(half_length_m as f32)]])
            .with_colors([color])
            .with_fill_mode(rerun::FillMode::Solid)
            .with_labels(labels),
        )?,
        Shape::Sphere { radius_m } => rec.log_static(
            path,
            &rerun::Ellipsoids3D::from_radii([radius_m as f32])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_labels(labels),
        )?,
    }
    Ok(())
}
