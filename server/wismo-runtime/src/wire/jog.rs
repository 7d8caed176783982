//! The cell editor's arm on the wire: where it stands, a jog, a capture of the tool pose as a
//! typed position. Lengths in millimetres and angles in degrees, as a pendant shows them.

use serde::{Deserialize, Serialize};

/// `GET /api/worlds/{name}/arm` and every jog's answer: the arm of the world's editing cell.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ArmDto {
    /// The world.
    pub world: String,
    /// The joints' names, J1 first.
    pub joint_names: Vec<String>,
    /// Joint values, degrees.
    pub joints_deg: Vec<f64>,
    /// Each joint's range, `[lower, upper]` degrees.
    pub limits_deg: Vec<[f64; 2]>,
    /// The tool point in the world.
    pub tool: ToolPoseDto,
    /// Whether the hand points straight down (within 0.5°): what a capture stores.
    pub hand_down: bool,
    /// Distance between the jaws, millimetres.
    pub gripper_width_mm: f64,
    /// Who controls the world's editing (and so its arm), if anyone.
    pub editor: Option<String>,
    /// Why the arm is at home rather than where it was jogged to, when an edit of the world
    /// put something where it stood.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A tool pose as a pendant shows it.
#[derive(Clone, Copy, Debug, Serialize, utoipa::ToSchema)]
pub struct ToolPoseDto {
    /// Millimetres, world frame.
    pub x_mm: f64,
    /// Millimetres, world frame.
    pub y_mm: f64,
    /// Millimetres, world frame.
    pub z_mm: f64,
    /// The hand's yaw about the world's z axis, degrees (−180, 180].
    pub yaw_deg: f64,
}

/// `POST /api/worlds/{name}/jog`: exactly one of `joint` (with `step_deg`), `tool` (with
/// `frame`), `home` and `gripper`.
#[derive(Debug, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct JogDto {
    /// Turn this joint (0 = J1) by `step_deg`.
    #[serde(default)]
    pub joint: Option<usize>,
    /// The joint step, degrees (signed).
    #[serde(default)]
    pub step_deg: Option<f64>,
    /// Move the tool by these steps, the hand kept pointing down.
    #[serde(default)]
    pub tool: Option<ToolStepDto>,
    /// The frame of the tool steps: `world` (the default) or an object's name (its axes).
    #[serde(default)]
    pub frame: Option<String>,
    /// Back to the world's home joints.
    #[serde(default)]
    pub home: Option<bool>,
    /// `open` or `close` the jaws (open them before jogging down around a part to grip it).
    #[serde(default)]
    pub gripper: Option<String>,
}

/// A tool jog's steps; any left out is 0.
#[derive(Debug, Default, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ToolStepDto {
    /// Along the frame's x axis, millimetres.
    #[serde(default)]
    pub dx_mm: f64,
    /// Along the frame's y axis, millimetres.
    #[serde(default)]
    pub dy_mm: f64,
    /// Along z (up), millimetres.
    #[serde(default)]
    pub dz_mm: f64,
    /// About z, degrees.
    #[serde(default)]
    pub dyaw_deg: f64,
}

/// `POST /api/worlds/{name}/capture`: the tool pose taken as a typed position of an object or
/// a class.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CaptureDto {
    /// The position's name (`pre`, `grip`, `place`, …).
    pub position: String,
    /// The object that gets it (exactly one of `object` and `class`).
    #[serde(default)]
    pub object: Option<String>,
    /// The class that gets it (its objects inherit it).
    #[serde(default)]
    pub class: Option<String>,
    /// `object` (the default: an offset in the object's frame) or `world` (world
    /// coordinates).
    #[serde(default)]
    pub frame: Option<String>,
    /// For a class and `frame` = `object`: the object of that class whose frame the offset is
    /// taken in (the one the arm was jogged to).
    #[serde(default)]
    pub relative_to: Option<String>,
}
