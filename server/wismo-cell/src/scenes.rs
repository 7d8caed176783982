//! The planner's scenes of a world as modelled — without a load and one per kind of load —
//! built once per world and cloned into every cell, and brought up to date after an edit of
//! the world: only the objects that changed are mapped again (the incremental path the
//! table's boxes take), and a scene whose tables no longer fit (another robot, another load
//! envelope) is built anew.

use wismo_cspace::{CSpaceConfig, Load, Scene};
use wismo_robot::{Geometry, Object, Vec3, World};

use crate::config::CellError;

/// The planner's scenes of a cell in a world as modelled: without a load, and one per kind of
/// load (parts, tools). Built once, they can start many cells as clones
/// ([`SimulatedCell::with_scenes`](crate::SimulatedCell::with_scenes)): the OCMEM tables are
/// shared, the layers copied.
#[derive(Clone)]
pub struct CellScenes {
    pub(crate) world: String,
    pub(crate) cspace: CSpaceConfig,
    pub(crate) free: Scene,
    pub(crate) loaded: Vec<Scene>,
}

impl CellScenes {
    /// Builds the scenes of `world` with `cspace` (tables loaded from the world's cache, or
    /// built and stored there).
    pub fn for_world(world: &World, cspace: &CSpaceConfig) -> Result<CellScenes, CellError> {
        let (free, _) = Scene::from_world(world, cspace, false)?;
        let mut loaded = Vec::new();
        for tools in [false, true] {
            let loaded_cfg = CSpaceConfig {
                load: load_envelope(world, tools),
                ..*cspace
            };
            loaded.push(Scene::from_world(world, &loaded_cfg, false)?.0);
        }
        Ok(CellScenes {
            world: world.name().to_owned(),
            cspace: *cspace,
            free,
            loaded,
        })
    }

    /// Whether these are the scenes of `world` with `cspace`.
    pub(crate) fn fits(&self, world: &World, cspace: &CSpaceConfig) -> bool {
        self.world == world.name() && self.cspace == *cspace
    }
}

/// The envelope of the movable objects of one load kind when held at their grip position: a
/// box in the tool frame (tool z points down), so one loaded c-space serves every such load.
fn load_envelope(world: &World, tools: bool) -> Option<Load> {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for o in world
        .objects()
        .iter()
        .filter(|o| !o.fixed && world.is_a(&o.name, "tool") == tools)
    {
        let Some(g) = o.geometry else { continue };
        let Some(grip) = world
            .positions_of(&o.name)
            .get("grip")
            .map(|p| p.offset_m.z)
        else {
            continue;
        };
        let radius = match g {
            Geometry::Box { size_m } => 0.5 * size_m.x.hypot(size_m.y),
            Geometry::Cylinder { radius_m, .. } => radius_m,
        };
        // In the tool frame z points down: the object's bottom is `grip` below the tool point.
        lo = lo.inf(&Vec3::new(-radius, -radius, grip - g.height_m()));
        hi = hi.sup(&Vec3::new(radius, radius, grip));
    }
    (lo.x.is_finite()).then(|| Load {
        centre_in_tool_m: (lo + hi) * 0.5,
        half_extents_m: (hi - lo) * 0.5,
    })
}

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
