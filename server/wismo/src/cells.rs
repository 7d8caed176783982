//! The live cell of any world, as the routes with `?world=` (or a plan's `"world"`) see it: its
//! model, the table of boxes users put into it (shared with the sessions that run in it) and
//! the c-space scene single-motion plans use. The server's own world is the default; another
//! is loaded from the worlds store and follows its edits (its scene derived from the old one,
//! re-mapping only the objects that changed).

use std::sync::{Arc, Mutex, PoisonError};

use wismo_cell::SharedTable;
use wismo_robot::World;

use crate::error::AppError;
use crate::motion::SharedScene;
use crate::state::AppState;

/// Worlds other than the server's whose plan scenes are kept at most.
const MAX_SCENES: usize = 8;

/// One world's live cell.
pub struct LiveCell {
    /// The model.
    pub world: Arc<World>,
    /// The boxes users put into it.
    pub table: SharedTable,
    /// Its scene for `POST /api/plan`.
    pub scene: Arc<SharedScene>,
    /// Whether it is the server's own world (whose live view and arm state the page shows).
    pub home: bool,
}

/// The plan scenes of worlds other than the server's, by name and the stored change count
/// they follow.
#[derive(Default)]
pub struct OtherScenes {
    scenes: Mutex<Vec<(String, u64, Arc<SharedScene>)>>,
}

/// The live cell of `world` (`None`, or the server's own name: the server's). A world of no
/// name known to the store, or one that does not load, is a 400 on `field`.
pub fn live_cell(state: &AppState, world: Option<&str>, field: &str) -> Result<LiveCell, AppError> {
    let name = match world {
        Some(w) if w != state.world().name() => w,
        _ => {
            return Ok(LiveCell {
                world: state.world_arc(),
                table: state.table(),
                scene: state.scene().clone(),
                home: true,
            });
        }
    };
    let bad = |message: String| AppError::BadField {
        field: field.to_owned(),
        message,
    };
    let stored = state.worlds().read(name).map_err(|e| bad(e.to_string()))?;
    let model = state.worlds().load(name).map_err(|e| bad(e.to_string()))?;
    let (world, table) = state
        .sessions()
        .world_table(Some(crate::session::OtherWorld {
            world: model,
            changes: stored.changes,
        }));
    let mut scenes = state
        .other_scenes()
        .scenes
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    let scene = match scenes.iter().position(|(n, _, _)| n == name) {
        Some(i) if scenes[i].1 == stored.changes => scenes[i].2.clone(),
        found => {
            let scene = Arc::new(match found {
                Some(i) => {
                    let (_, _, old) = scenes.remove(i);
                    SharedScene::after_edit(&old, world.clone(), table.clone())
                }
                None => SharedScene::new(world.clone(), table.clone()),
            });
            if scenes.len() >= MAX_SCENES {
                scenes.remove(0);
            }
            scenes.push((name.to_owned(), stored.changes, scene.clone()));
            scene
        }
    };
    Ok(LiveCell {
        world,
        table,
        scene,
        home: false,
    })
}
