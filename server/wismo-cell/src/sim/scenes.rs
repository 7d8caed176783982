//! A world's planner scenes brought up to date after an edit of the world: only the objects
//! that changed are mapped again (the incremental path the table's boxes take), and a scene
//! whose tables no longer fit (another robot, another load envelope) is built anew.

use wismo_cspace::{CSpaceConfig, Scene};
use wismo_robot::{Object, World};

use super::{CellError, CellScenes, load_envelope};

impl CellScenes {
    /// The scenes: without a load first, then one per kind of load (parts, tools).
    pub fn scenes(&self) -> impl Iterator<Item = &Scene> {
        std::iter::once(&self.free).chain(&self.loaded)
    }

    /// The scenes of `after`, a changed version of `before` (whose scenes these are): objects
    /// added, removed or changed in pose, shape or mesh are re-mapped, the rest kept. Tables
    /// are rebuilt (loaded from the cache) only for a scene whose robot or load envelope
    /// changed. Also returns how many objects were re-mapped.
    pub fn updated(&self, before: &World, after: &World) -> Result<(CellScenes, usize), CellError> {
        if !same_robot(before, after) {
            let n = after.objects().len();
            return Ok((CellScenes::for_world(after, &self.cspace)?, n));
        }
        let changed = changed_objects(before, after);
        let update = |scene: &Scene, cfg: &CSpaceConfig, fits: bool| -> Result<Scene, CellError> {
            if !fits {
                return Ok(Scene::from_world(after, cfg, false)?.0);
            }
            let mut scene = scene.clone();
            remap(&mut scene, &changed, after);
            Ok(scene)
        };
        let free = update(&self.free, &self.cspace, true)?;
        let mut loaded = Vec::with_capacity(self.loaded.len());
        for (scene, tools) in self.loaded.iter().zip([false, true]) {
            let load = load_envelope(after, tools);
            let cfg = CSpaceConfig {
                load,
                ..self.cspace
            };
            loaded.push(update(scene, &cfg, load == load_envelope(before, tools))?);
        }
        Ok((
            CellScenes {
                world: after.name().to_owned(),
                cspace: self.cspace,
                free,
                loaded,
            },
            changed.len(),
        ))
    }
}

/// Whether two versions of a world have the same robot (so that their scenes' tables fit
/// both).
pub fn same_robot(before: &World, after: &World) -> bool {
    before.robot().source() == after.robot().source()
        && format!("{:?}", before.robot()) == format!("{:?}", after.robot())
}

/// Brings `scene`, a scene of `before`, up to `after`: the [`changed_objects`] removed and
/// added again as `after` has them, each re-mapping its own layer. Returns how many.
pub fn remap_edited(scene: &mut Scene, before: &World, after: &World) -> usize {
    let changed = changed_objects(before, after);
    remap(scene, &changed, after);
    changed.len()
}

fn remap(scene: &mut Scene, changed: &[String], after: &World) {
    for name in changed {
        scene.remove_obstacle(name);
        if let Some(o) = after.object(name) {
            scene.add_world_object(o);
        }
    }
}

/// The objects of either world whose obstacle differs: added, removed, or moved, reshaped or
/// given another mesh.
pub fn changed_objects(before: &World, after: &World) -> Vec<String> {
    let obstacle = |o: &Object| (o.geometry, o.mesh.clone(), o.world_from_object);
    let mut names: Vec<String> = before
        .objects()
        .iter()
        .filter(|o| {
            after
                .object(&o.name)
                .is_none_or(|a| obstacle(a) != obstacle(o))
        })
        .map(|o| o.name.clone())
        .chain(
            after
                .objects()
                .iter()
                .filter(|o| before.object(&o.name).is_none())
                .map(|o| o.name.clone()),
        )
        .collect();
    names.sort_unstable();
    names.dedup();
    names
}
