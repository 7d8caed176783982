//! The live cell of any world, as the routes with `?world=` (or a plan's `"world"`) see it: its
//! model, the table of boxes users put into it (shared with the sessions that run in it) and
//! the c-space scene single-motion plans use. The server's own world is the default; another
//! is loaded from the worlds store and follows its edits (its scene derived from the old one,
//! re-mapping only the objects that changed). `AppState::live_cell` composes one.

use std::sync::{Arc, Mutex, PoisonError};

use wismo_cell::SharedTable;
use wismo_robot::World;

use crate::motion::SharedScene;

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

impl OtherScenes {
    /// The plan scene of world `name` at the store's change count `changes`, its model `world`
    /// with the boxes of `table`: the one kept for it, or a new one — derived from the one
    /// kept for an earlier version ([`SharedScene::after_edit`]), else built on first use.
    pub fn scene(
        &self,
        name: &str,
        changes: u64,
        world: &Arc<World>,
        table: &SharedTable,
    ) -> Arc<SharedScene> {
        let mut scenes = self.scenes.lock().unwrap_or_else(PoisonError::into_inner);
        match scenes.iter().position(|(n, _, _)| n == name) {
            Some(i) if scenes[i].1 == changes => scenes[i].2.clone(),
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
                scenes.push((name.to_owned(), changes, scene.clone()));
                scene
            }
        }
    }
}
