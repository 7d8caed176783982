//! `POST /api/plan`'s request and answer: one gross motion planned in the c-space, with its
//! trajectory, exact check and timings (also printed by `wismo plan --json`).

use serde::{Deserialize, Serialize};

/// A plan request. `from` and `to` are `x,y,z` (the tool point in the world frame, metres,
/// gripper pointing down) or `<object>.<position>` (e.g. `probe_1.pre`, `freezer.pre`).
#[derive(Clone, Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanRequestDto {
    /// Start.
    pub from: String,
    /// Goal.
    pub to: String,
    /// `minpot` (default), `minpot-refined` or `optimal`.
    #[serde(default)]
    pub planner: Option<String>,
    /// Gripper opening for the exact check, metres (default: fully open).
    #[serde(default)]
    pub gripper_width_m: Option<f64>,
    /// Time allowed for planning, milliseconds (default 5 000, at most 30 000); a plan not
    /// found by then is answered 503.
    #[serde(default)]
    pub time_limit_ms: Option<u64>,
    /// The world to plan in: one of `GET /api/worlds` (default the server's), with the boxes
    /// users put into its cell.
    #[serde(default)]
    pub world: Option<String>,
}

/// One end of the motion as resolved.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PlanEndDto {
    /// As given.
    pub spec: String,
    /// Tool point, world frame, metres.
    pub tool_m: [f64; 3],
    /// Wrist centre, world frame, metres.
    pub wrist_m: [f64; 3],
    /// Its c-space cell `[r, phi, z]`.
    pub cell: [u16; 3],
}

/// The exact check of the planned trajectory.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ExactCheckDto {
    /// No contact at any tested configuration, and the motion between them proven free.
    pub collision_free: bool,
    /// Configurations tested.
    pub configurations: usize,
    /// Least distance between the arm and any obstacle, metres.
    pub min_clearance_m: f64,
    /// Contacts found (`link` touches `obstacle`).
    pub hits: Vec<ExactHitDto>,
}

/// A contact.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ExactHitDto {
    /// Robot link.
    pub link: String,
    /// Obstacle.
    pub obstacle: String,
    /// Trajectory sample index (fractional).
    pub at_sample: f64,
}

/// Timings, milliseconds.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PlanTimingsDto {
    /// Getting the shared scene: its build on the server's first use (OCMEM table from the
    /// cache, static mask, the obstacles' layers), a snapshot's lock afterwards.
    pub scene_ms: f64,
    /// Grid search.
    pub search_ms: f64,
    /// Waypoint smoothing.
    pub smooth_ms: f64,
    /// IK and time parameterisation.
    pub trajectory_ms: f64,
    /// Exact check.
    pub exact_check_ms: f64,
}

/// An exactly checked wrist motion out of a start (or into a goal) that is free but lies in a
/// conservatively forbidden c-space cell.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct EndMotionDto {
    /// The exact start or goal, wrist centre, world frame, metres.
    pub exact_wrist_m: [f64; 3],
    /// The end of the motion inside a free cell, wrist centre, world frame, metres.
    pub cell_wrist_m: [f64; 3],
    /// Wrist positions between the two, in the order the arm passes them (empty: straight).
    pub via_m: Vec<[f64; 3]>,
    /// Length, metres.
    pub length_m: f64,
    /// Least clearance along it from the exact check, metres.
    pub min_clearance_m: f64,
    /// Why the exact end's cell is forbidden, in words.
    pub why_forbidden: String,
}

impl EndMotionDto {
    /// The wire form of an end motion.
    pub fn from_end(e: &wismo_cspace::EndMotion) -> Self {
        Self {
            exact_wrist_m: e.exact_wrist_m,
            cell_wrist_m: e.cell_wrist_m,
            via_m: e.via_m.clone(),
            length_m: e.length_m,
            min_clearance_m: e.min_clearance_m,
            why_forbidden: e.forbidden.to_string(),
        }
    }
}

/// The joint trajectory.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct TrajectoryDto {
    /// Duration, seconds.
    pub duration_s: f64,
    /// Sample times, seconds.
    pub t_s: Vec<f64>,
    /// Joint values per sample, radians.
    pub q_rad: Vec<[f64; 6]>,
    /// Largest joint speed / its limit.
    pub max_speed_ratio: f64,
    /// Largest joint acceleration / its limit.
    pub max_accel_ratio: f64,
}

/// A planned motion.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PlanResponseDto {
    /// World name.
    pub world: String,
    /// Planner asked for (`minpot`, `minpot-refined`, `optimal`).
    pub planner: String,
    /// The planner that answered and its grid, in words (`MINPOT on the 5 cm × 5 cm × 2°
    /// grid`; after a fallback the optimal planner, perhaps on the finer grid, or `the lattice
    /// search in the exact geometry`, whose answer has no `cells`).
    pub answered_by: String,
    /// Why each planner tried before that one found nothing, in words (empty: the one asked
    /// for answered on the branch's own grid).
    pub fallbacks: Vec<String>,
    /// The escape from a start that is exactly free but in a forbidden cell: the path's first
    /// waypoints; `cells` begin where it ends.
    pub escape: Option<EndMotionDto>,
    /// The approach into a goal that is exactly free but in a forbidden cell: the path's last
    /// waypoints; `cells` end where it begins.
    pub approach: Option<EndMotionDto>,
    /// Start.
    pub from: PlanEndDto,
    /// Goal.
    pub to: PlanEndDto,
    /// The c-space cell path, `[r, phi, z]` each.
    pub cells: Vec<[u16; 3]>,
    /// Length of the cell path between cell centres, metres.
    pub length_m: f64,
    /// Smoothed wrist-centre waypoints, world frame, metres.
    pub waypoints_m: Vec<[f64; 3]>,
    /// Length of the smoothed wrist path, metres.
    pub waypoint_length_m: f64,
    /// Cells labelled while planning.
    pub expanded: usize,
    /// The trajectory.
    pub trajectory: TrajectoryDto,
    /// The exact check.
    pub exact_check: ExactCheckDto,
    /// Timings.
    pub timings: PlanTimingsDto,
    /// The shared scene planned against (absent only if it could not be read).
    pub scene: Option<SceneInfoDto>,
}

/// What the shared scene is now (for answers and tests).
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SceneInfoDto {
    /// Scenes built by this server: 1 once built (a failed build may be retried).
    pub builds: u64,
    /// Obstacle changes applied since it was built.
    pub version: u64,
    /// Its obstacles (objects, and table boxes as `table:<box>`), sorted.
    pub obstacles: Vec<String>,
}
