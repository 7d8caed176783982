//! The shared state behind every request: the world, its one c-space scene, the one rule
//! library, the one session runtime, the shared table, the recordings store and the viewer —
//! one per server, nothing process-wide.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use wismo_robot::Robot;
use wismo_viz::{ViewerAssets, VizCommand, VizHandle};

use crate::error::AppError;
use crate::library::RuleLibrary;
use crate::session::{ArmPose, Sessions};
use crate::store::Store;
use crate::wire::{RobotStateDto, VizDto, WorldDto};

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
    /// The server run's id.
    pub session: String,
    /// The rule library.
    pub library: RuleLibrary,
    /// The recordings folder.
    pub store: Store,
    /// The shipped worlds' folder (`worlds/`, with `robots/`).
    pub shipped_worlds: PathBuf,
    /// The user's worlds folder (`--worlds`), if there is one.
    pub user_worlds: Option<PathBuf>,
    /// Where the OCMEM tables of the worlds the server loads are cached
    /// ([`Layout::tables_dir`](crate::paths::Layout::tables_dir)); `None`: each world's own
    /// `cache/` folder.
    pub tables_dir: Option<PathBuf>,
}

/// Recordings being re-created from their logs, by log name: `None` while running, else why
/// it failed.
pub type Replays = Mutex<std::collections::BTreeMap<String, Option<String>>>;

/// Cheap to clone; one per server.
#[derive(Clone)]
pub struct AppState {
    inner: Arc<Inner>,
}

struct Inner {
    world: Arc<wismo_robot::World>,
    /// Computed once: the world model does not change while serving.
    world_dto: WorldDto,
    /// Held only for short, synchronous sections (never across an `.await`); the latest
    /// session's cell writes it at every control step.
    arm: Arc<Mutex<ArmPose>>,
    viz: VizHandle,
    viz_dto: VizDto,
    viewer: Option<ViewerAssets>,
    web_dir: PathBuf,
    library: Arc<RuleLibrary>,
    store: Arc<Store>,
    /// The shipped worlds and the user's.
    worlds: Arc<crate::worlds::WorldStore>,
    /// The cell editor's arms, one per world being edited.
    editing: crate::jog::EditingArms,
    /// The plan scenes of worlds other than the server's.
    other_scenes: crate::cells::OtherScenes,
    sessions: Arc<Sessions>,
    /// The boxes users put into the cell; every session's cell is attached to it.
    table: wismo_cell::SharedTable,
    /// Recordings being re-created.
    replays: Replays,
    /// Substrategy graphs of instruction logs, by log name and size (logs only grow).
    graphs: Mutex<crate::replay::GraphCache>,
    /// The world's c-space scene, shared by every `POST /api/plan`.
    scene: Arc<crate::motion::SharedScene>,
    /// The viewer's latest planned motion.
    plan_view: crate::motion::PlanView,
    /// Bounds concurrent single-motion planning requests.
    planning: tokio::sync::Semaphore,
    /// `POST /api/plan` requests waiting for a permit.
    plans_waiting: std::sync::atomic::AtomicUsize,
}

/// At most this many `POST /api/plan` requests plan at once (the CPU work; the others wait).
pub const MAX_CONCURRENT_PLANS: usize = 2;
/// At most this many `POST /api/plan` requests wait for a permit; more are told to come back.
pub const MAX_WAITING_PLANS: usize = 64;

impl AppState {
    /// Builds the state with the arm at home, and logs the world to the viewer.
    pub fn new(parts: AppParts) -> AppState {
        let AppParts {
            world,
            viz,
            viewer,
            web_dir,
            session,
            library,
            store,
            shipped_worlds,
            user_worlds,
            tables_dir,
        } = parts;
        let robot = world.robot();
        let arm = ArmPose {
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
            session: session.clone(),
            viewer_url: viz
                .grpc_url()
                .map(|url| format!("/viewer/{}", ViewerAssets::index_url_for(url))),
            grpc_url: viz.grpc_url().map(str::to_owned),
            recording: viz
                .recording_path()
                .and_then(|p| p.file_name())
                .map(|n| n.to_string_lossy().into_owned()),
            rerun_version: wismo_viz::rerun_version(),
            recording_id: Some(session.clone()),
        };
        let world_dto = WorldDto::from_world(&world);
        let world = Arc::new(world);
        let table = wismo_cell::SharedTable::new(world.objects().iter().map(|o| o.name.clone()));
        let plan_view = crate::motion::PlanView::spawn(viz.clone());
        let arm = Arc::new(Mutex::new(arm));
        let library = Arc::new(library);
        let store = Arc::new(store);
        let sessions = Arc::new(Sessions::new(
            world.clone(),
            viz.clone(),
            table.clone(),
            arm.clone(),
            library.clone(),
            store.clone(),
            session,
        ));
        let scene = Arc::new(crate::motion::SharedScene::new(
            world.clone(),
            table.clone(),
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
                library,
                store,
                worlds: Arc::new(crate::worlds::WorldStore::new(
                    shipped_worlds,
                    user_worlds,
                    tables_dir,
                )),
                editing: crate::jog::EditingArms::default(),
                other_scenes: crate::cells::OtherScenes::default(),
                sessions,
                table,
                replays: Replays::default(),
                graphs: Mutex::default(),
                scene,
                plan_view,
                planning: tokio::sync::Semaphore::new(MAX_CONCURRENT_PLANS),
                plans_waiting: std::sync::atomic::AtomicUsize::new(0),
            }),
        }
    }

    /// The shipped worlds and the user's.
    pub fn worlds(&self) -> &Arc<crate::worlds::WorldStore> {
        &self.inner.worlds
    }

    /// The cell editor's arms.
    pub fn editing(&self) -> &crate::jog::EditingArms {
        &self.inner.editing
    }

    /// The live cell of `world` (`None`, or the server's own name: the server's): its model,
    /// its table of boxes (shared with its sessions) and its plan scene. A world of no name
    /// known to the store, or one that does not load, is a 400 on `field`.
    pub fn live_cell(
        &self,
        world: Option<&str>,
        field: &str,
    ) -> Result<crate::cells::LiveCell, AppError> {
        let name = match world {
            Some(w) if w != self.world().name() => w,
            _ => {
                return Ok(crate::cells::LiveCell {
                    world: self.world_arc(),
                    table: self.table(),
                    scene: self.scene().clone(),
                    home: true,
                });
            }
        };
        let bad = |message: String| AppError::BadField {
            field: field.to_owned(),
            message,
        };
        let stored = self.worlds().read(name).map_err(|e| bad(e.to_string()))?;
        let model = self.worlds().load(name).map_err(|e| bad(e.to_string()))?;
        let (world, table) = self
            .sessions()
            .world_table(Some(crate::session::OtherWorld {
                world: model,
                changes: stored.changes,
            }));
        let scene = self
            .inner
            .other_scenes
            .scene(name, stored.changes, &world, &table);
        Ok(crate::cells::LiveCell {
            world,
            table,
            scene,
            home: false,
        })
    }

    /// What the cell editor's arms work in.
    pub fn editing_cells(&self) -> crate::jog::Cells<'_> {
        crate::jog::Cells {
            sessions: &self.inner.sessions,
            worlds: &self.inner.worlds,
            home: self.inner.world.name(),
        }
    }

    /// The loaded world.
    pub fn world(&self) -> &wismo_robot::World {
        &self.inner.world
    }

    /// The loaded world, shared.
    pub fn world_arc(&self) -> Arc<wismo_robot::World> {
        self.inner.world.clone()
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
    pub fn arm(&self) -> ArmPose {
        // A panic while holding this lock cannot leave an `ArmPose` half-written (it is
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

    /// The sessions.
    pub fn sessions(&self) -> &Arc<Sessions> {
        &self.inner.sessions
    }

    /// The rule library.
    pub fn library(&self) -> &Arc<RuleLibrary> {
        &self.inner.library
    }

    /// The recordings folder.
    pub fn store(&self) -> &Arc<Store> {
        &self.inner.store
    }

    /// The boxes users put into the cell.
    pub fn table(&self) -> wismo_cell::SharedTable {
        self.inner.table.clone()
    }

    /// The folder served at `/`.
    pub fn web_dir(&self) -> &std::path::Path {
        &self.inner.web_dir
    }

    /// Recordings being re-created.
    pub fn replays(&self) -> &Replays {
        &self.inner.replays
    }

    /// The substrategy graphs computed so far.
    pub fn graphs(&self) -> &Mutex<crate::replay::GraphCache> {
        &self.inner.graphs
    }

    /// The single-motion planning bound.
    pub fn planning(&self) -> &tokio::sync::Semaphore {
        &self.inner.planning
    }

    /// Requests waiting for a planning permit.
    pub fn plans_waiting(&self) -> &std::sync::atomic::AtomicUsize {
        &self.inner.plans_waiting
    }

    /// Builds the shared c-space scene and the sessions' cell scenes on a thread of its own
    /// (at server start: tables from the cache take a fraction of a second), so that the first
    /// request and the first session find them; whatever arrives earlier waits for the same
    /// build. Without it they are built on first use.
    pub fn warm_up(&self) {
        let scene = self.inner.scene.clone();
        let sessions = self.inner.sessions.clone();
        let started = std::thread::Builder::new()
            .name("scene".into())
            .spawn(move || {
                if let Err(e) = scene.snapshot() {
                    tracing::warn!("c-space scene: {e}");
                }
                if let Err(e) = sessions.warm() {
                    tracing::warn!("the cells' c-space scenes: {e}");
                }
            });
        if let Err(e) = started {
            tracing::warn!("c-space scenes built on first use: {e}");
        }
    }

    /// The world's c-space scene.
    pub fn scene(&self) -> &Arc<crate::motion::SharedScene> {
        &self.inner.scene
    }

    /// The viewer's latest planned motion.
    pub fn plan_view(&self) -> &crate::motion::PlanView {
        &self.inner.plan_view
    }

    /// Sets how fast new sessions' cells run (`None`: as fast as the CPU allows).
    pub fn set_pace(&self, pace: Option<f64>) {
        self.inner.sessions.set_pace(pace);
    }

    /// Sessions in the server's world drive the robot controller at `url` (the driver
    /// protocol) instead of the simulator; `None`: the simulator.
    pub fn set_controller(&self, url: Option<String>) {
        self.inner.sessions.set_controller(url);
    }
}
