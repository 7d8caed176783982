//! The cell editor's arm: each world being edited has an editing cell of its own (the arm at
//! home at first), jogged as at a teach pendant through the action level
//! ([`wismo_cell::Action::Jog`], so any controller behind the action level jogs the same way),
//! and its tool pose taken as a typed position of an object or class — the second step of the
//! paper's knowledge transfer, obtaining the positions.
//!
//! A cell follows its stored world: after an edit (or undo) it is built again from the new
//! document, keeping the pose it was jogged to unless the arm would now touch something
//! there. Jogging and capturing follow the worlds store's editor rule: anyone while nobody
//! controls the world's editing, else only its controller.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use serde_json::{Value, json};
use wismo_cell::{Action, ActionLevel, ActionState, FailureCause, Jog, Target};
use wismo_robot::math::{hand_down, hand_yaw, rot_z};
use wismo_robot::{Iso3, Point3, Vec3, World};

use crate::error::AppError;
use crate::session::{OtherWorld, RecordedCell, Sessions};
use crate::wire::{ArmDto, CaptureDto, JogDto, ToolPoseDto};
use crate::worlds::{StoredWorld, WorldStore, WorldsError};

/// Editing cells kept at most (the one used longest ago goes first).
const MAX_EDITING_CELLS: usize = 8;
/// The largest tool step of one jog, millimetres (a pendant's jog is a small motion).
const MAX_TOOL_STEP_MM: f64 = 200.0;
/// The largest joint step of one jog, degrees.
const MAX_JOINT_STEP_DEG: f64 = 90.0;
/// The largest turn about z of one tool jog, degrees.
const MAX_YAW_STEP_DEG: f64 = 180.0;
/// How far the hand may tilt from pointing down and still count as down, degrees.
const HAND_DOWN_TOLERANCE_DEG: f64 = 0.5;

/// One world's editing cell.
struct EditingCell {
    /// The stored world's change count the cell was built at.
    changes: u64,
    world: Arc<World>,
    cell: RecordedCell,
    /// Its live recording's id.
    recording_id: String,
    /// Why the arm went home when the cell was last rebuilt, until the next jog.
    note: Option<String>,
}

/// A world's editing cell, built on first use; one request at a time uses it.
type Slot = Arc<Mutex<Option<EditingCell>>>;

/// The editing cells of a server's worlds.
#[derive(Default)]
pub struct EditingArms {
    /// By world, the one used longest ago first.
    cells: Mutex<Vec<(String, Slot)>>,
    /// Numbers the editing cells' live recordings.
    next: AtomicU64,
}

/// What an editing cell works in: the server's sessions (scenes and the live stream), the
/// worlds store, and the server's own world's name.
pub struct Cells<'a> {
    /// The sessions, which build cells.
    pub sessions: &'a Sessions,
    /// The worlds.
    pub worlds: &'a WorldStore,
    /// The server's own world (not in the store when `--world` names a folder).
    pub home: &'a str,
}

impl EditingArms {
    /// Where the arm of `world`'s editing cell stands.
    pub fn arm(&self, at: &Cells<'_>, world: &str) -> Result<ArmDto, AppError> {
        self.with_cell(at, world, |c| Ok(arm_dto(c, at.worlds.editor(world))))
    }

    /// Jogs the arm of `world`'s editing cell as `operator`; a refusal is a 422 naming the
    /// field and the cause, the arm where it was.
    pub fn jog(
        &self,
        at: &Cells<'_>,
        world: &str,
        operator: &str,
        req: &JogDto,
    ) -> Result<ArmDto, AppError> {
        at.worlds.check_editor(world, Some(operator))?;
        self.with_cell(at, world, |c| {
            let (action, field) = jog_of(c, req)?;
            let batch = c.cell.execute(&action);
            c.note = None;
            if let ActionState::Blocked { reason } | ActionState::Failed { reason } = &batch.state {
                let cause = batch
                    .failure
                    .as_ref()
                    .map_or(FailureCause::Other, |f| f.cause);
                let mut detail = serde_json::Map::new();
                detail.insert("field".into(), field.into());
                detail.insert("cause".into(), cause.name().into());
                return Err(AppError::UnprocessableWith {
                    message: format!("the arm does not move: {reason}"),
                    detail,
                });
            }
            Ok(arm_dto(c, at.worlds.editor(world)))
        })
    }

    /// Stores the tool pose of `world`'s editing cell as a typed position, through the
    /// worlds store (validated, undoable), as `operator`.
    pub fn capture(
        &self,
        at: &Cells<'_>,
        world: &str,
        operator: &str,
        req: &CaptureDto,
    ) -> Result<StoredWorld, AppError> {
        at.worlds.check_editor(world, Some(operator))?;
        let (section, item, position) = self.with_cell(at, world, |c| position_of(c, req))?;
        let change = format!("capture {section}/{item}/positions/{}", req.position);
        let name = req.position.clone();
        let stored = at.worlds.edit(world, Some(operator), &change, move |d| {
            let entry = d[section]
                .as_array_mut()
                .and_then(|list| list.iter_mut().find(|e| e["name"] == item.as_str()))
                .and_then(Value::as_object_mut)
                .ok_or_else(|| WorldsError::NotFound(format!("no {section} entry `{item}`")))?;
            let positions = entry
                .entry("positions")
                .or_insert_with(|| Value::Object(serde_json::Map::new()));
            match positions.as_object_mut() {
                Some(p) => {
                    p.insert(name, position);
                    Ok(())
                }
                None => Err(WorldsError::Invalid {
                    field: format!("{section}/{item}/positions"),
                    reason: "`positions` is not an object".into(),
                }),
            }
        })?;
        Ok(stored)
    }

    /// The joints and jaw opening of `world`'s editing cell, and its live recording's id, if
    /// the cell editor has one (nothing is built).
    pub fn pose(&self, world: &str) -> Option<(wismo_robot::Joints, f64, String)> {
        let slot = self.lock().iter().find(|(n, _)| n == world)?.1.clone();
        let guard = slot.lock().unwrap_or_else(PoisonError::into_inner);
        let c = guard.as_ref()?;
        Some((
            c.cell.inner().joints(),
            c.cell.inner().gripper_width_m(),
            c.recording_id.clone(),
        ))
    }

    /// Brings `world`'s editing cell up to date with the stored world now (after an edit), if
    /// it has one, so that the viewer shows the change at once.
    pub fn refresh(&self, at: &Cells<'_>, world: &str) {
        let exists = self.lock().iter().any(|(n, _)| n == world);
        if exists && let Err(e) = self.with_cell(at, world, |_| Ok(())) {
            tracing::warn!("editing cell of `{world}`: {e}");
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(String, Slot)>> {
        // Short sections that cannot leave the list half changed.
        self.cells.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Runs `f` on `world`'s editing cell, built (or rebuilt after a change of the stored
    /// world) first.
    fn with_cell<T>(
        &self,
        at: &Cells<'_>,
        world: &str,
        f: impl FnOnce(&mut EditingCell) -> Result<T, AppError>,
    ) -> Result<T, AppError> {
        let (changes, other) = if world == at.home {
            (0, None)
        } else {
            let stored = at.worlds.read(world)?;
            (stored.changes, Some(stored.changes))
        };
        let slot = {
            let mut cells = self.lock();
            let i = match cells.iter().position(|(n, _)| n == world) {
                Some(i) => i,
                None => {
                    if cells.len() >= MAX_EDITING_CELLS {
                        cells.remove(0);
                    }
                    cells.push((world.to_owned(), Arc::default()));
                    cells.len() - 1
                }
            };
            // Most recently used last.
            let entry = cells.remove(i);
            let slot = entry.1.clone();
            cells.push(entry);
            slot
        };
        // One request at a time per cell; a panic in one leaves at worst a stale pose.
        let mut guard = slot.lock().unwrap_or_else(PoisonError::into_inner);
        if guard.as_ref().is_none_or(|c| c.changes != changes) {
            let arm = guard.as_ref().map(|c| {
                let cell = c.cell.inner();
                (cell.joints(), cell.gripper_width_m() > 0.0)
            });
            let other = match other {
                None => None,
                Some(changes) => Some(OtherWorld {
                    world: at.worlds.load(world)?,
                    changes,
                }),
            };
            let n = self.next.fetch_add(1, Ordering::Relaxed) + 1;
            let label = format!("editor-{world}-{n}");
            let (cell, model, note) = at.sessions.editing_cell(other, &label, arm)?;
            if let Some(old) = guard.take()
                && let Err(e) = old
                    .cell
                    .viz()
                    .finish_blocking(std::time::Duration::from_secs(2))
            {
                tracing::warn!("editing cell of `{world}`: ending its recording: {e}");
            }
            *guard = Some(EditingCell {
                changes,
                world: model,
                cell,
                recording_id: label,
                note: note.map(|n| format!("the arm went home: {n}")),
            });
        }
        match guard.as_mut() {
            Some(c) => f(c),
            None => Err(AppError::internal(
                "editing cell missing after it was built",
            )),
        }
    }
}

/// The action a jog request asks for, and the field a refusal concerns.
fn jog_of(c: &EditingCell, req: &JogDto) -> Result<(Action, &'static str), AppError> {
    let bad = |field: &str, message: String| AppError::BadField {
        field: field.into(),
        message,
    };
    let given = [
        req.joint.is_some() || req.step_deg.is_some(),
        req.tool.is_some() || req.frame.is_some(),
        req.home.is_some(),
        req.gripper.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err(bad(
            "joint",
            "give exactly one of `joint` with `step_deg` (a joint jog), `tool` with an \
             optional `frame` (a tool jog), `home` and `gripper` (`open` or `close`)"
                .into(),
        ));
    }
    if let Some(g) = &req.gripper {
        return match g.as_str() {
            "open" => Ok((Action::OpenGripper, "gripper")),
            "close" => Ok((Action::CloseGripper, "gripper")),
            other => Err(bad(
                "gripper",
                format!("`gripper` is `open` or `close`, not `{other}`"),
            )),
        };
    }
    if let Some(home) = req.home {
        if !home {
            return Err(bad("home", "`home` can only be true".into()));
        }
        return Ok((
            Action::Jog(Jog::Joints {
                name: "home".into(),
                joints: c.world.home_joints(),
            }),
            "home",
        ));
    }
    if given[0] {
        let joint = req
            .joint
            .ok_or_else(|| bad("joint", "a joint jog needs `joint` (0 = J1)".into()))?;
        let step = req
            .step_deg
            .ok_or_else(|| bad("step_deg", "a joint jog needs `step_deg`, degrees".into()))?;
        let joints = c.cell.inner().robot().joints().len();
        if joint >= joints {
            return Err(bad(
                "joint",
                format!(
                    "the arm has joints 0 (J1) to {} (J{joints}); {joint} is none of them",
                    joints - 1
                ),
            ));
        }
        if !step.is_finite() || step == 0.0 || step.abs() > MAX_JOINT_STEP_DEG {
            return Err(bad(
                "step_deg",
                format!(
                    "a joint step must be a non-zero angle of at most {MAX_JOINT_STEP_DEG}°; \
                     it is {step}°"
                ),
            ));
        }
        return Ok((
            Action::Jog(Jog::Joint {
                joint,
                step_rad: step.to_radians(),
            }),
            "step_deg",
        ));
    }
    let step = req.tool.as_ref().map_or_else(Default::default, |t| {
        [t.dx_mm, t.dy_mm, t.dz_mm, t.dyaw_deg]
    });
    for (i, (v, name)) in step
        .iter()
        .zip(["dx_mm", "dy_mm", "dz_mm", "dyaw_deg"])
        .enumerate()
    {
        let limit = if i == 3 {
            MAX_YAW_STEP_DEG
        } else {
            MAX_TOOL_STEP_MM
        };
        if !v.is_finite() || v.abs() > limit {
            let unit = if i == 3 { "°" } else { " mm" };
            return Err(bad(
                &format!("tool.{name}"),
                format!("a tool step is at most {limit}{unit} each way; {name} is {v}{unit}"),
            ));
        }
    }
    let frame = req.frame.as_deref().unwrap_or("world");
    let frame_yaw = if frame == "world" {
        0.0
    } else {
        let o = c.world.object(frame).ok_or_else(|| {
            bad(
                "frame",
                format!(
                    "`{frame}` is neither `world` nor an object of world `{}`",
                    c.world.name()
                ),
            )
        })?;
        o.world_from_object.rotation.euler_angles().2
    };
    let tool = c.cell.inner().robot().tool_pose(&c.cell.inner().joints());
    let shift = rot_z(frame_yaw) * Vec3::new(step[0], step[1], step[2]) / 1000.0;
    let yaw = hand_yaw(&tool) + step[3].to_radians();
    let target = Iso3::from_parts((tool.translation.vector + shift).into(), hand_down(yaw));
    let name = format!(
        "jog ({:+.1}, {:+.1}, {:+.1}) mm {:+.1}° in {}",
        step[0],
        step[1],
        step[2],
        step[3],
        if frame == "world" {
            "the world".to_owned()
        } else {
            format!("`{frame}`'s frame")
        }
    );
    Ok((
        Action::Jog(Jog::Tool {
            target: Target {
                name,
                world_from_tool: target,
            },
        }),
        "tool",
    ))
}

/// The section, entry and document value of a capture.
fn position_of(
    c: &EditingCell,
    req: &CaptureDto,
) -> Result<(&'static str, String, Value), AppError> {
    let bad = |field: &str, message: String| AppError::BadField {
        field: field.into(),
        message,
    };
    crate::worlds::check_name(&req.position).map_err(|_| {
        bad(
            "position",
            format!(
                "`{}` is not a position name (1–64 of a-z, 0-9, `_`, `-`)",
                req.position
            ),
        )
    })?;
    let world = &c.world;
    let (section, item) = match (&req.object, &req.class) {
        (Some(o), None) => {
            if world.object(o).is_none() {
                return Err(bad(
                    "object",
                    format!("world `{}` has no object `{o}`", world.name()),
                ));
            }
            ("objects", o.clone())
        }
        (None, Some(k)) => {
            if world.class(k).is_none() {
                return Err(bad(
                    "class",
                    format!("world `{}` has no class `{k}`", world.name()),
                ));
            }
            ("classes", k.clone())
        }
        _ => {
            return Err(bad(
                "object",
                "give exactly one of `object` and `class`".into(),
            ));
        }
    };
    let tool = c.cell.inner().robot().tool_pose(&c.cell.inner().joints());
    if !is_hand_down(&tool) {
        return Err(bad(
            "position",
            "the hand does not point straight down, and a typed position is a pose with the \
             hand down: make a tool jog (it turns the hand down) and capture again"
                .into(),
        ));
    }
    let yaw = hand_yaw(&tool);
    let p = tool.translation.vector;
    let value = match req.frame.as_deref().unwrap_or("object") {
        "world" => json!({
            "type": "world",
            "position_m": [metres(p.x), metres(p.y), metres(p.z)],
            "yaw_deg": degrees(yaw),
        }),
        "object" => {
            let anchor = match (&req.object, &req.relative_to) {
                (Some(o), None) => o.clone(),
                (None, Some(r)) => {
                    if world.object(r).is_none() {
                        return Err(bad(
                            "relative_to",
                            format!("world `{}` has no object `{r}`", world.name()),
                        ));
                    }
                    if !world.is_a(r, &item) {
                        return Err(bad(
                            "relative_to",
                            format!("`{r}` is not of class `{item}`"),
                        ));
                    }
                    r.clone()
                }
                (Some(_), Some(_)) => {
                    return Err(bad("relative_to", "`relative_to` is for a class's position; an object's is taken in its own frame".into()));
                }
                (None, None) => {
                    return Err(bad(
                        "relative_to",
                        format!(
                            "a class's position relative to its object needs `relative_to`: the object of class `{item}` the arm was jogged to"
                        ),
                    ));
                }
            };
            let frame = world
                .object(&anchor)
                .map(|o| o.world_from_object)
                .ok_or_else(|| bad("relative_to", format!("no object `{anchor}`")))?;
            let local: Point3 = frame.inverse() * Point3::from(p);
            let anchor_yaw = frame.rotation.euler_angles().2;
            json!({
                "type": "object",
                "offset_m": [metres(local.x), metres(local.y), metres(local.z)],
                "yaw_deg": degrees(wismo_robot::math::wrap_angle(yaw - anchor_yaw)),
            })
        }
        other => {
            return Err(bad(
                "frame",
                format!("`frame` is `object` or `world`, not `{other}`"),
            ));
        }
    };
    Ok((section, item, value))
}

fn arm_dto(c: &EditingCell, editor: Option<String>) -> ArmDto {
    let cell = c.cell.inner();
    let robot = cell.robot();
    let q = cell.joints();
    let tool = robot.tool_pose(&q);
    let p = tool.translation.vector;
    ArmDto {
        world: c.world.name().to_owned(),
        joint_names: robot.joints().iter().map(|j| j.name.clone()).collect(),
        joints_deg: q.iter().map(|v| round(v.to_degrees(), 3)).collect(),
        limits_deg: robot
            .joints()
            .iter()
            .map(|j| {
                [
                    round(j.lower_rad.to_degrees(), 3),
                    round(j.upper_rad.to_degrees(), 3),
                ]
            })
            .collect(),
        tool: ToolPoseDto {
            x_mm: round(p.x * 1000.0, 2),
            y_mm: round(p.y * 1000.0, 2),
            z_mm: round(p.z * 1000.0, 2),
            yaw_deg: degrees(hand_yaw(&tool)),
        },
        hand_down: is_hand_down(&tool),
        gripper_width_mm: round(cell.gripper_width_m() * 1000.0, 2),
        editor,
        note: c.note.clone(),
    }
}

fn is_hand_down(t: &Iso3) -> bool {
    let z = t.rotation * Vec3::z();
    z.angle(&-Vec3::z()) <= HAND_DOWN_TOLERANCE_DEG.to_radians()
}

/// `v` to `decimals` places (and never −0).
fn round(v: f64, decimals: i32) -> f64 {
    let f = 10f64.powi(decimals);
    let r = (v * f).round() / f;
    if r == 0.0 { 0.0 } else { r }
}

/// Metres as a document stores a captured length: to the hundredth of a millimetre.
fn metres(v: f64) -> f64 {
    round(v, 5)
}

/// An angle, degrees to the hundredth, in (−180, 180].
fn degrees(rad: f64) -> f64 {
    let d = round(wismo_robot::math::wrap_angle(rad).to_degrees(), 2);
    if d <= -180.0 { d + 360.0 } else { d }
}
