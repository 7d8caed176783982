//! The shared state behind every request.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use wismo_robot::{Joints, Robot};
use wismo_viz::{ViewerAssets, VizCommand, VizHandle};

use crate::dto::{RobotStateDto, VizDto, WorldDto};

/// The simulated arm's current configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// The six arm joint angles, radians.
    pub joints: Joints,
    /// Gripper opening, metres.
    pub gripper_width_m: f64,
}

/// What [`AppState::new`] needs.
pub struct AppParts {
    /// The loaded world.
    pub world: wismo_robot::World,
    /// The visualisation thread (or [`VizHandle::disabled`]).
    pub viz: VizHandle,
    /// The embedded viewer's files, if served.
    pub viewer: Option<ViewerAssets>,
    /// The folder served at `/`.
    pub web_dir: PathBuf,
    /// The session id.
    pub session: String,
    /// The rule base plan sessions execute with.
    pub rules: Arc<wismo_knowledge::RuleBase>,
}

/// Cheap to clone; one per server.
#[derive(Clone)]
pub struct AppState {
    inner: Arc<Inner>,
}

struct Inner {
    world: wismo_robot::World,
    /// Computed once: the world does not change in this walking skeleton.
    world_dto: WorldDto,
    /// Held only for short, synchronous sections (never across an `.await`); the latest
    /// session's cell writes it at every control step.
    arm: Arc<Mutex<ArmState>>,
    viz: VizHandle,
    viz_dto: VizDto,
    viewer: Option<ViewerAssets>,
    web_dir: PathBuf,
    sessions: Arc<crate::plans::Sessions>,
    teach: Arc<crate::teach_api::Teach>,
    /// The boxes users put into the cell; every session's cell is attached to it.
    table: wismo_cell::SharedTable,
}

impl AppState {
    /// Builds the state with the arm at home, and logs the world to the viewer.
    pub fn new(parts: AppParts) -> AppState {
        let AppParts {
            world,
            viz,
            viewer,
            web_dir,
            session,
            rules,
        } = parts;
        let robot = world.robot();
        let arm = ArmState {
            joints: robot.home(),
            gripper_width_m: robot.gripper().max_width_m,
        };
        viz.send(VizCommand::LogWorld(Arc::new(
            crate::convert::scene_from_world(&world),
        )));
        viz.send(VizCommand::LogArmState {
            sim_time_secs: 0.0,
            joints: arm.joints,
            gripper_width_m: arm.gripper_width_m,
        });
        let viz_dto = VizDto {
            session,
            viewer_url: viz
                .grpc_url()
                .map(|url| format!("/viewer/{}", ViewerAssets::index_url_for(url))),
            grpc_url: viz.grpc_url().map(str::to_owned),
            recording: viz.recording_path().map(|p| p.display().to_string()),
            rerun_version: wismo_viz::rerun_version(),
        };
        let world_dto = WorldDto::from_world(&world);
        // Instruction logs go beside the session recording.
        let recordings = viz
            .recording_path()
            .and_then(|p| p.parent().map(std::path::Path::to_path_buf))
            .unwrap_or_else(crate::paths::recordings_dir);
        let teach = Arc::new(crate::teach_api::Teach::new(
            Arc::new(world.clone()),
            viz.clone(),
            recordings,
        ));
        let table = wismo_cell::SharedTable::new(world.objects().iter().map(|o| o.name.clone()));
        let arm = Arc::new(Mutex::new(arm));
        let sessions = Arc::new(crate::plans::Sessions::new(
            Arc::new(world.clone()),
            rules,
            viz.clone(),
            table.clone(),
            arm.clone(),
        ));
        AppState {
            inner: Arc::new(Inner {
                world,
                world_dto,
                arm,
                viz,
                viz_dto,
                viewer,
                web_dir,
                sessions,
                teach,
                table,
            }),
        }
    }

    /// The loaded world.
    pub fn world(&self) -> &wismo_robot::World {
        &self.inner.world
    }

    /// The robot of the loaded world.
    pub fn robot(&self) -> &Robot {
        self.inner.world.robot()
    }

    /// The world as the API reports it.
    pub fn world_dto(&self) -> &WorldDto {
        &self.inner.world_dto
    }

    /// The arm's current configuration.
    pub fn arm(&self) -> ArmState {
        // A panic while holding this lock cannot leave an `ArmState` half-written (it is
        // `Copy` and replaced whole), so a poisoned lock is still good.
        *self
            .inner
            .arm
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// The arm's state on the wire.
    pub fn robot_state_dto(&self) -> RobotStateDto {
        let arm = self.arm();
        RobotStateDto::from_state(self.robot(), &arm.joints, arm.gripper_width_m)
    }

    /// The visualisation thread.
    pub fn viz(&self) -> &VizHandle {
        &self.inner.viz
    }

    /// How the page embeds the viewer.
    pub fn viz_dto(&self) -> &VizDto {
        &self.inner.viz_dto
    }

    /// The embedded viewer's files.
    pub fn viewer(&self) -> Option<ViewerAssets> {
        self.inner.viewer
    }

    /// The plan sessions.
    pub fn sessions(&self) -> Arc<crate::plans::Sessions> {
        self.inner.sessions.clone()
    }

    /// The instruction (teach-in) sessions.
    pub fn teach(&self) -> Arc<crate::teach_api::Teach> {
        self.inner.teach.clone()
    }

    /// The boxes users put into the cell.
    pub fn table(&self) -> wismo_cell::SharedTable {
        self.inner.table.clone()
    }

    /// The folder served at `/`.
    pub fn web_dir(&self) -> &std::path::Path {
        &self.inner.web_dir
    }
}
