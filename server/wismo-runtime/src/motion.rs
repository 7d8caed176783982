//! Planning one gross motion in the loaded world with the c-space planner (`POST /api/plan`,
//! `wismo plan`) against the server's one shared scene ([`SharedScene`]), showing the latest
//! plan in the viewer off the request path ([`PlanView`]), whose request and answer are wire types
//! ([`crate::wire::PlanRequestDto`], also printed by `wismo plan --json`).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use wismo_cell::{SharedTable, TableBox};
use wismo_cspace::{
    BoxObstacle, CSpaceConfig, CellPath, MotionPlan, Planner, PlannerKind, Scene, SceneError,
    Waypoint, exact_check,
};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, World};
use wismo_viz::{CSpaceViz, VizCommand, VizHandle};

use crate::AppError;
use crate::wire::{
    EndMotionDto, ExactCheckDto, ExactHitDto, PlanEndDto, PlanRequestDto, PlanResponseDto,
    PlanTimingsDto, SceneInfoDto, TrajectoryDto,
};

/// Why a plan request failed.
#[derive(Debug, thiserror::Error)]
pub enum PlanFailure {
    /// The request cannot be understood (bad position, unknown planner).
    #[error("{0}")]
    BadInput(String),
    /// The planner found no motion (forbidden start or goal, unreachable).
    #[error("{0}")]
    NoMotion(String),
    /// Every planner found nothing between two free ends: what closed the way.
    #[error("{}", .0.message)]
    Refused(Box<wismo_cspace::Refusal>),
    /// The c-space could not be set up.
    #[error(transparent)]
    Internal(anyhow::Error),
}

impl From<PlanFailure> for AppError {
    fn from(f: PlanFailure) -> AppError {
        match f {
            PlanFailure::BadInput(m) | PlanFailure::NoMotion(m) => AppError::BadRequest(m),
            PlanFailure::Refused(r) => {
                let mut detail = serde_json::Map::new();
                detail.insert("closed_by".into(), serde_json::json!(r.closed_by));
                detail.insert(
                    "cells".into(),
                    serde_json::json!(
                        r.cells
                            .iter()
                            .map(|c| [c.r, c.phi, c.z])
                            .collect::<Vec<_>>()
                    ),
                );
                AppError::BadRequestWith {
                    message: r.message,
                    detail,
                }
            }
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
        PlannerKind::ExactLattice => "exact-lattice",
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

/// The prefix of a table box's layer in the shared scene (`table:<box>`), apart from the
/// world's objects and from a cell's radar tracks (`radar:<track>`).
pub const TABLE_LAYER_PREFIX: &str = "table:";

/// The world's one c-space scene, shared by every `POST /api/plan` (and `wismo plan`): built
/// once (OCMEM table from the cache, static mask, one layer per object with geometry), then
/// changed one obstacle at a time as boxes are put on the table, moved and taken away.
///
/// Planning reads an immutable snapshot (`Arc<Scene>`), taken under a short lock, so requests
/// plan concurrently and never wait for an update; an update changes the scene in place when
/// no request holds the snapshot and otherwise copies it first (copy-on-write: the table is
/// shared, the map's layers are copied), so a plan always sees one consistent scene.
///
/// The scene holds the world's objects where the model puts them plus the table's boxes.
/// Objects a session picks up and puts down, and its radar reports, belong to that session's
/// own cell, whose scenes follow what its arm does.
pub struct SharedScene {
    world: Arc<World>,
    table: SharedTable,
    /// Serialises builds (the first request, or the warm-up at server start).
    building: Mutex<()>,
    slot: Mutex<Slot>,
    builds: AtomicU64,
    /// Planner scratch (MINPOT's fields, ~10 MB on the default grid), reused across requests.
    planners: Mutex<Vec<Planner>>,
}

#[derive(Default)]
struct Slot {
    scene: Option<Arc<Scene>>,
    /// The table boxes the scene holds, by box name.
    boxes: BTreeMap<String, TableBox>,
    /// Changes applied since the build.
    version: u64,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // Every critical section below replaces whole values; a panic elsewhere cannot leave one
    // half-written, so a poisoned lock still guards consistent data.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl SharedScene {
    /// The scene of `world` with the boxes of `table`; built on first use.
    pub fn new(world: Arc<World>, table: SharedTable) -> SharedScene {
        SharedScene {
            world,
            table,
            building: Mutex::new(()),
            slot: Mutex::new(Slot::default()),
            builds: AtomicU64::new(0),
            planners: Mutex::new(Vec::new()),
        }
    }

    /// The scene of `world`, an edited version of `before`'s world, with the boxes of
    /// `table`: if `before` has built its scene, this one starts from it with only the objects
    /// that changed re-mapped ([`wismo_cell::remap_edited`]); else it is built on first use.
    pub fn after_edit(before: &SharedScene, world: Arc<World>, table: SharedTable) -> SharedScene {
        let next = SharedScene::new(world, table);
        let old = lock(&before.slot);
        let same_robot = wismo_cell::same_robot(&before.world, &next.world);
        if let (Some(scene), true) = (&old.scene, same_robot) {
            let mut scene = (**scene).clone();
            wismo_cell::remap_edited(&mut scene, &before.world, &next.world);
            let mut slot = lock(&next.slot);
            slot.scene = Some(Arc::new(scene));
            slot.boxes = old.boxes.clone();
            Self::sync_slot(&mut slot, &next.table);
        }
        drop(old);
        next
    }

    /// The scene of `world` alone, with an empty table of its own (the CLI, benchmarks).
    pub fn for_world(world: Arc<World>) -> SharedScene {
        let table = SharedTable::new(world.objects().iter().map(|o| o.name.clone()));
        SharedScene::new(world, table)
    }

    /// The current snapshot, building the scene if this is the first use.
    pub fn snapshot(&self) -> Result<Arc<Scene>, PlanFailure> {
        if let Some(scene) = &lock(&self.slot).scene {
            return Ok(scene.clone());
        }
        let _building = lock(&self.building);
        if let Some(scene) = &lock(&self.slot).scene {
            return Ok(scene.clone());
        }
        // Built without holding the slot: box changes meanwhile go to the table only, and the
        // sync below brings them in.
        self.builds.fetch_add(1, Ordering::Relaxed);
        let (mut scene, _info) = Scene::from_world(&self.world, &CSpaceConfig::default(), false)
            .map_err(|e| PlanFailure::Internal(anyhow::Error::new(e)))?;
        scene.gripper_width_m = self.world.robot().gripper().max_width_m;
        let mut slot = lock(&self.slot);
        slot.scene = Some(Arc::new(scene));
        Self::sync_slot(&mut slot, &self.table);
        slot.version = 0;
        slot.scene.clone().ok_or_else(|| {
            PlanFailure::Internal(anyhow::anyhow!("the scene vanished while being installed"))
        })
    }

    /// Brings the scene's table boxes in line with the table (after a REST change): each box
    /// added, moved or taken away re-maps its own layer only. Nothing to do before the build.
    pub fn sync_table(&self) {
        let mut slot = lock(&self.slot);
        Self::sync_slot(&mut slot, &self.table);
    }

    fn sync_slot(slot: &mut Slot, table: &SharedTable) {
        let Slot {
            scene: Some(scene),
            boxes,
            version,
        } = slot
        else {
            return;
        };
        let now: BTreeMap<String, TableBox> = table
            .boxes()
            .into_iter()
            .map(|b| (b.name.clone(), b))
            .collect();
        let gone: Vec<String> = boxes
            .keys()
            .filter(|name| !now.contains_key(*name))
            .cloned()
            .collect();
        for name in gone {
            Arc::make_mut(scene).remove_obstacle(&format!("{TABLE_LAYER_PREFIX}{name}"));
            boxes.remove(&name);
            *version += 1;
        }
        for (name, b) in now {
            let layer = format!("{TABLE_LAYER_PREFIX}{name}");
            match boxes.get(&name) {
                Some(old) if *old == b => continue,
                Some(old) if old.size_m == b.size_m => {
                    let c = b.centre_m;
                    Arc::make_mut(scene).move_obstacle(&layer, Iso3::translation(c.x, c.y, c.z));
                }
                _ => {
                    let c = b.centre_m;
                    Arc::make_mut(scene).add_box(
                        &layer,
                        BoxObstacle {
                            world_from_box: Iso3::translation(c.x, c.y, c.z),
                            half_extents_m: b.size_m * 0.5,
                        },
                    );
                }
            }
            boxes.insert(name, b);
            *version += 1;
        }
    }

    /// Scenes built so far (1 after the first use: requests never build one).
    pub fn builds(&self) -> u64 {
        self.builds.load(Ordering::Relaxed)
    }

    /// What the scene is now; `None` before it is built.
    pub fn info(&self) -> Option<SceneInfoDto> {
        let slot = lock(&self.slot);
        let scene = slot.scene.as_ref()?;
        Some(SceneInfoDto {
            builds: self.builds(),
            version: slot.version,
            obstacles: scene
                .obstacle_names()
                .into_iter()
                .map(str::to_owned)
                .collect(),
        })
    }

    /// Plans `req` against the current snapshot with pooled planner scratch.
    pub fn plan(
        &self,
        req: &PlanRequestDto,
    ) -> Result<(PlanResponseDto, Arc<Scene>, MotionPlan), PlanFailure> {
        let kind = parse_planner(req.planner.as_deref())?;
        let from = resolve_end(&self.world, &req.from)?;
        let to = resolve_end(&self.world, &req.to)?;
        let width_m = match req.gripper_width_m {
            Some(w) if !(w.is_finite() && w >= 0.0) => {
                return Err(PlanFailure::BadInput(format!(
                    "at `gripper_width_m`: {w} is not a width in metres"
                )));
            }
            Some(w) => w,
            None => self.world.robot().gripper().max_width_m,
        };
        let t0 = Instant::now();
        let scene = self.snapshot()?;
        let scene_ms = t0.elapsed().as_secs_f64() * 1e3;
        let from_dto = end_dto(&req.from, &from, &scene)?;
        let to_dto = end_dto(&req.to, &to, &scene)?;
        let mut planner = lock(&self.planners).pop().unwrap_or_default();
        let planned = scene.plan_tool_with(&mut planner, &from, &to, kind);
        lock(&self.planners).push(planner);
        let mut plan = planned.map_err(|e| match e {
            SceneError::Plan(p) => PlanFailure::NoMotion(p.to_string()),
            SceneError::Motion(m) => PlanFailure::NoMotion(m.to_string()),
            SceneError::OutsideGrid { .. }
            | SceneError::InCollision { .. }
            | SceneError::OutOfReach { .. }
            | SceneError::NoEscape { .. } => PlanFailure::NoMotion(e.to_string()),
            SceneError::Refused(r) => PlanFailure::Refused(r),
            other => PlanFailure::Internal(anyhow::Error::new(other)),
        })?;
        // The shared scene checks with the gripper fully open; another opening is checked again
        // with that width (the check depends on the jaws, the plan does not).
        if (width_m - scene.gripper_width_m).abs() > 1e-12 {
            let t = Instant::now();
            plan.exact = exact_check(
                scene.robot(),
                width_m,
                scene.exact_obstacles(),
                &plan.trajectory,
                EXACT_MAX_STEP_RAD,
            );
            plan.timings.exact_s = t.elapsed().as_secs_f64();
        }
        let mut dto = response(&self.world, &scene, kind, from_dto, to_dto, &plan, scene_ms);
        dto.scene = self.info();
        Ok((dto, scene, plan))
    }
}

/// At most this often the viewer gets a new planned motion (the newest one; those planned
/// in between are not shown): drawing the c-space costs more than planning it.
pub const VIEW_EVERY: Duration = Duration::from_millis(100);

/// Shows the latest planned motion's c-space, MINPOT field and path in the viewer, on a thread
/// of its own, so that a request answers as soon as its motion is planned and checked.
pub struct PlanView {
    shared: Arc<(Mutex<ViewSlot>, Condvar)>,
}

#[derive(Default)]
struct ViewSlot {
    pending: Option<Pending>,
    closed: bool,
}

struct Pending {
    scene: Arc<Scene>,
    kind: PlannerKind,
    path: CellPath,
    waypoints: Vec<Waypoint>,
    label: String,
}

impl PlanView {
    /// Starts the view thread, which sends to `viz`; a handle without any sink gets nothing.
    pub fn spawn(viz: VizHandle) -> PlanView {
        let shared = Arc::new((Mutex::new(ViewSlot::default()), Condvar::new()));
        let sinks = viz.grpc_url().is_some() || viz.recording_path().is_some();
        if sinks {
            let theirs = shared.clone();
            let started = std::thread::Builder::new()
                .name("plan-view".into())
                .spawn(move || view_thread(&theirs, &viz));
            if let Err(e) = started {
                tracing::warn!("no viewer for planned motions: {e}");
            }
        }
        PlanView { shared }
    }

    /// Queues a planned motion for the viewer, replacing one not yet shown.
    pub fn show(&self, scene: Arc<Scene>, plan: &MotionPlan, label: String) {
        let (slot, wake) = &*self.shared;
        lock(slot).pending = Some(Pending {
            scene,
            kind: plan.planner,
            path: plan.path.clone(),
            waypoints: plan.waypoints.clone(),
            label,
        });
        wake.notify_one();
    }
}

impl Drop for PlanView {
    fn drop(&mut self) {
        let (slot, wake) = &*self.shared;
        lock(slot).closed = true;
        wake.notify_one();
    }
}

fn view_thread(shared: &(Mutex<ViewSlot>, Condvar), viz: &VizHandle) {
    let (slot, wake) = shared;
    let mut planner = Planner::new();
    loop {
        let pending = {
            let mut s = lock(slot);
            loop {
                if s.closed {
                    return;
                }
                if let Some(p) = s.pending.take() {
                    break p;
                }
                s = wake.wait(s).unwrap_or_else(PoisonError::into_inner);
            }
        };
        let t = Instant::now();
        // The field the viewer shows is the planner scratch's: plan the same cells again (the
        // planner is deterministic, so it is the request's field) rather than hold a request's
        // scratch until the drawing is done.
        if let (Some(&start), Some(&goal)) = (pending.path.cells.first(), pending.path.cells.last())
        {
            let _ = planner.plan(pending.kind, pending.scene.map(), start, goal);
        }
        let snapshot = CSpaceViz::new(
            pending.scene.map(),
            &planner,
            Some(&pending.path),
            &pending.waypoints,
            &pending.label,
        );
        viz.send(VizCommand::LogCSpace(Arc::new(snapshot)));
        drop(pending);
        if let Some(rest) = VIEW_EVERY.checked_sub(t.elapsed()) {
            std::thread::sleep(rest);
        }
    }
}

/// The joint step of the exact check's samples, radians (the scene's own).
const EXACT_MAX_STEP_RAD: f64 = 0.02;

fn end_dto(spec: &str, tool: &Iso3, scene: &Scene) -> Result<PlanEndDto, PlanFailure> {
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
}

/// Plans one motion in `world` as modelled, with a scene of its own (`wismo plan`: one
/// process, one motion).
pub fn plan_in_world(
    world: &World,
    req: &PlanRequestDto,
) -> Result<(PlanResponseDto, Arc<Scene>, MotionPlan), PlanFailure> {
    SharedScene::for_world(Arc::new(world.clone())).plan(req)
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
        answered_by: plan.answered_by(),
        fallbacks: plan.attempts.iter().map(ToString::to_string).collect(),
        escape: plan.escape.as_ref().map(EndMotionDto::from_end),
        approach: plan.approach.as_ref().map(EndMotionDto::from_end),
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
        scene: None,
    }
}
