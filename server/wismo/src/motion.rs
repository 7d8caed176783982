//! Planning one gross motion in the loaded world with the c-space planner (`POST /api/plan`,
//! `wismo plan`), and the wire types of that request and its answer (also printed by `wismo
//! plan --json`).

use std::time::Instant;

use serde::{Deserialize, Serialize};
use wismo_cspace::{CSpaceConfig, CellPath, MotionPlan, PlannerKind, Scene, SceneError};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, World};

use crate::AppError;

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
    /// Loading (or building) the OCMEM table and mapping the world's obstacles.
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
    /// Planner used.
    pub planner: String,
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
}

/// Why a plan request failed.
#[derive(Debug, thiserror::Error)]
pub enum PlanFailure {
    /// The request cannot be understood (bad position, unknown planner).
    #[error("{0}")]
    BadInput(String),
    /// The planner found no motion (forbidden start or goal, unreachable).
    #[error("{0}")]
    NoMotion(String),
    /// The c-space could not be set up.
    #[error(transparent)]
    Internal(anyhow::Error),
}

impl From<PlanFailure> for AppError {
    fn from(f: PlanFailure) -> AppError {
        match f {
            PlanFailure::BadInput(m) | PlanFailure::NoMotion(m) => AppError::BadRequest(m),
            PlanFailure::Internal(e) => AppError::Internal(e),
        }
    }
}

/// Parses a planner name.
pub fn parse_planner(name: Option<&str>) -> Result<PlannerKind, PlanFailure> {
    match name.unwrap_or("minpot") {
        "minpot" => Ok(PlannerKind::Minpot),
        "minpot-refined" => Ok(PlannerKind::MinpotRefined),
        "optimal" => Ok(PlannerKind::Optimal),
        other => Err(PlanFailure::BadInput(format!(
            "unknown planner `{other}` (expected minpot, minpot-refined or optimal)"
        ))),
    }
}

fn planner_name(kind: PlannerKind) -> &'static str {
    match kind {
        PlannerKind::Minpot => "minpot",
        PlannerKind::MinpotRefined => "minpot-refined",
        PlannerKind::Optimal => "optimal",
    }
}

/// Resolves `x,y,z` or `<object>.<position>` to a tool pose (gripper pointing down).
pub fn resolve_end(world: &World, spec: &str) -> Result<Iso3, PlanFailure> {
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() == 3 {
        let mut xyz = [0.0f64; 3];
        for (v, p) in xyz.iter_mut().zip(&parts) {
            *v = p.parse().map_err(|_| {
                PlanFailure::BadInput(format!("`{spec}`: `{p}` is not a number of metres"))
            })?;
            if !v.is_finite() {
                return Err(PlanFailure::BadInput(format!(
                    "`{spec}`: coordinates must be finite"
                )));
            }
        }
        let phi = xyz[1].atan2(xyz[0]);
        return Ok(Iso3::from_parts(xyz.into(), hand_down(phi)));
    }
    let (object, position) = spec.split_once('.').ok_or_else(|| {
        PlanFailure::BadInput(format!(
            "`{spec}`: expected `x,y,z` or `<object>.<position>`"
        ))
    })?;
    world
        .resolve(object, position)
        .map_err(|e| PlanFailure::BadInput(e.to_string()))
}

/// Builds the world's c-space scene (table from `worlds/<world>/cache/`, every object as an
/// obstacle) and plans; shared by `POST /api/plan` and `wismo plan`.
pub fn plan_in_world(
    world: &World,
    req: &PlanRequestDto,
) -> Result<(PlanResponseDto, Scene, MotionPlan), PlanFailure> {
    let kind = parse_planner(req.planner.as_deref())?;
    let from = resolve_end(world, &req.from)?;
    let to = resolve_end(world, &req.to)?;
    let t0 = Instant::now();
    let (mut scene, _info) = Scene::from_world(world, &CSpaceConfig::default(), false)
        .map_err(|e| PlanFailure::Internal(anyhow::Error::new(e)))?;
    let scene_ms = t0.elapsed().as_secs_f64() * 1e3;
    scene.gripper_width_m = req
        .gripper_width_m
        .unwrap_or(world.robot().gripper().max_width_m);
    let end = |spec: &str, tool: &Iso3, scene: &Scene| -> Result<PlanEndDto, PlanFailure> {
        let w = scene.robot().wrist_for_tool(tool);
        let cell = scene.cell_of(&w).ok_or_else(|| {
            PlanFailure::NoMotion(format!(
                "`{spec}`: the wrist centre is outside the c-space grid"
            ))
        })?;
        let t = tool.translation.vector;
        Ok(PlanEndDto {
            spec: spec.to_owned(),
            tool_m: [t.x, t.y, t.z],
            wrist_m: [w.x, w.y, w.z],
            cell: [cell.r, cell.phi, cell.z],
        })
    };
    let from_dto = end(&req.from, &from, &scene)?;
    let to_dto = end(&req.to, &to, &scene)?;
    let plan = scene.plan_tool(&from, &to, kind).map_err(|e| match e {
        SceneError::Plan(p) => PlanFailure::NoMotion(p.to_string()),
        SceneError::Motion(m) => PlanFailure::NoMotion(m.to_string()),
        SceneError::OutsideGrid { .. } => PlanFailure::NoMotion(e.to_string()),
        other => PlanFailure::Internal(anyhow::Error::new(other)),
    })?;
    let dto = response(world, &scene, kind, from_dto, to_dto, &plan, scene_ms);
    Ok((dto, scene, plan))
}

fn cells_dto(path: &CellPath) -> Vec<[u16; 3]> {
    path.cells.iter().map(|c| [c.r, c.phi, c.z]).collect()
}

fn response(
    world: &World,
    scene: &Scene,
    kind: PlannerKind,
    from: PlanEndDto,
    to: PlanEndDto,
    plan: &MotionPlan,
    scene_ms: f64,
) -> PlanResponseDto {
    let arm = scene.arm();
    let (v, a) = plan
        .trajectory
        .limit_ratios(&arm.max_speed_rad_s, &arm.max_accel_rad_s2);
    let ms = |s: f64| s * 1e3;
    PlanResponseDto {
        world: world.name().to_owned(),
        planner: planner_name(kind).to_owned(),
        from,
        to,
        cells: cells_dto(&plan.path),
        length_m: plan.path.length_m,
        waypoints_m: plan.waypoints.iter().map(|w| w.wrist.to_xyz()).collect(),
        waypoint_length_m: plan.waypoint_length_m,
        expanded: plan.path.expanded,
        trajectory: TrajectoryDto {
            duration_s: plan.trajectory.duration_s(),
            t_s: plan.trajectory.t_s.clone(),
            q_rad: plan.trajectory.q_rad.clone(),
            max_speed_ratio: v,
            max_accel_ratio: a,
        },
        exact_check: ExactCheckDto {
            collision_free: plan.exact.is_free(),
            configurations: plan.exact.configurations,
            min_clearance_m: plan.exact.min_clearance_m,
            hits: plan
                .exact
                .hits
                .iter()
                .map(|h| ExactHitDto {
                    link: h.link.clone(),
                    obstacle: h.obstacle.clone(),
                    at_sample: h.at_sample,
                })
                .collect(),
        },
        timings: PlanTimingsDto {
            scene_ms,
            search_ms: ms(plan.timings.search_s),
            smooth_ms: ms(plan.timings.smooth_s),
            trajectory_ms: ms(plan.timings.trajectory_s),
            exact_check_ms: ms(plan.timings.exact_s),
        },
    }
}
