//! The world file's JSON as serde reads it (`deny_unknown_fields` everywhere): the format and
//! nothing else; `convert` turns it into the domain types.

use super::*;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WorldFile {
    pub(super) name: String,
    #[serde(default)]
    pub(super) description: String,
    pub(super) robot: RobotFile,
    pub(super) classes: Vec<ClassFile>,
    pub(super) objects: Vec<ObjectFile>,
    #[serde(default)]
    pub(super) initial_state: BTreeMap<String, BTreeMap<String, ValueFile>>,
    #[serde(default)]
    pub(super) plans: Vec<PlanFile>,
    #[serde(default)]
    pub(super) radar: Option<RadarFile>,
}

/// The optional radar section: `{"surveys": "table", "survey_height_m": 0.6, "scan_period_s":
/// 0.04, "noise_m": 0.005, "seed": 1}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RadarFile {
    pub(super) surveys: String,
    pub(super) survey_height_m: f64,
    pub(super) scan_period_s: f64,
    pub(super) noise_m: f64,
    #[serde(default)]
    pub(super) seed: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RobotFile {
    pub(super) urdf: String,
    pub(super) home_joints_rad: [f64; 6],
    /// Kinematic branches the c-space serves (`"front-up-noflip"`, …, or `"all"`); absent:
    /// the default branch only.
    #[serde(default)]
    pub(super) branches: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ClassFile {
    pub(super) name: String,
    #[serde(default)]
    pub(super) parent: Option<String>,
    #[serde(default)]
    pub(super) attributes: BTreeMap<String, ValueFile>,
    #[serde(default)]
    pub(super) positions: BTreeMap<String, PositionFile>,
    #[serde(default)]
    pub(super) slots: Option<Vec<PositionFile>>,
    #[serde(default)]
    pub(super) stack_offset_m: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ObjectFile {
    pub(super) name: String,
    pub(super) class: String,
    #[serde(default)]
    pub(super) geometry: Option<GeometryFile>,
    pub(super) placement: PlacementFile,
    #[serde(default)]
    pub(super) mass_kg: Option<f64>,
    #[serde(default)]
    pub(super) fixed: bool,
    #[serde(default)]
    pub(super) attributes: BTreeMap<String, ValueFile>,
    #[serde(default)]
    pub(super) positions: BTreeMap<String, PositionFile>,
    #[serde(default)]
    pub(super) slots: Option<Vec<PositionFile>>,
    #[serde(default)]
    pub(super) stack_offset_m: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub(super) enum GeometryFile {
    Box {
        size_m: [f64; 3],
    },
    Cylinder {
        radius_m: f64,
        height_m: f64,
    },
    /// `{"mesh": {"file": "parts/bracket.stl", "scale": 0.001, "offset_m": [0, 0, 0]}}`: an STL
    /// or OBJ file relative to the world file, its coordinates times `scale` plus `offset_m`
    /// in the object frame.
    Mesh(MeshFile),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MeshFile {
    pub(super) file: String,
    #[serde(default = "unit_scale")]
    pub(super) scale: f64,
    #[serde(default)]
    pub(super) offset_m: [f64; 3],
}

pub(super) fn unit_scale() -> f64 {
    1.0
}

/// Where an object stands: in the world, or as a part of another object.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "snake_case")]
pub(super) enum PlacementFile {
    World {
        position_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    PartOf {
        parent: String,
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "snake_case")]
pub(super) enum PositionFile {
    Object {
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    World {
        position_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    Relative {
        object: String,
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    ToolCorrection {
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
}

#[derive(Deserialize)]
#[serde(untagged)]
pub(super) enum ValueFile {
    Bool(bool),
    Number(f64),
    Symbol(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PlanFile {
    pub(super) name: String,
    #[serde(default)]
    pub(super) description: String,
    pub(super) operations: Vec<OperationFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct OperationFile {
    pub(super) operator: String,
    pub(super) gripped: String,
    pub(super) target: String,
}

/// What is wrong with a placement or position whose numbers are not usable.
pub(super) fn coordinates_problem() -> String {
    format!("coordinates must be finite numbers within ±{MAX_LENGTH_M} m and the yaw finite")
}
