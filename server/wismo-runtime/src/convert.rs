//! Loading a world and turning it into what the viewer shows.

use std::path::Path;
use std::sync::Arc;

use wismo_robot::{Collider, Geometry, Iso3, Shape, World};
use wismo_viz::{ObjectScene, WorldScene};

/// Loads a world folder or file. The error names the file, the JSON path and the reason.
pub fn load_world(path: &Path) -> anyhow::Result<World> {
    Ok(World::load(path)?)
}

/// The collision primitive of an object's geometry, in the object frame (whose origin is the
/// centre of the bottom face).
pub(crate) fn collider_of(geometry: &Geometry) -> Collider {
    let (shape, height_m) = match *geometry {
        Geometry::Box { size_m } => (
            Shape::Box {
                half_extents_m: size_m * 0.5,
            },
            size_m.z,
        ),
        Geometry::Cylinder { radius_m, height_m } => (
            Shape::Cylinder {
                radius_m,
                half_length_m: height_m * 0.5,
            },
            height_m,
        ),
    };
    Collider {
        shape,
        link_from_shape: Iso3::translation(0.0, 0.0, height_m * 0.5),
    }
}

/// The viewer's scene of a world: its robot, its objects, a floor that covers them.
pub(crate) fn scene_from_world(world: &World) -> WorldScene {
    let objects: Vec<ObjectScene> = world
        .objects()
        .iter()
        .map(|o| ObjectScene {
            name: o.name.clone(),
            class: o.class.clone(),
            world_from_object: o.world_from_object,
            shapes: o.geometry.iter().map(collider_of).collect(),
            mesh: o.mesh.clone(),
        })
        .collect();
    // The floor reaches half a metre past the farthest object, and at least 1.5 m.
    let reach = |axis: usize| {
        world
            .objects()
            .iter()
            .map(|o| o.world_from_object.translation.vector[axis].abs())
            .fold(1.0_f64, f64::max)
            + 0.5
    };
    WorldScene {
        name: world.name().to_owned(),
        robot: Arc::new(world.robot().clone()),
        objects,
        floor_half_extents_m: [reach(0), reach(1)],
    }
}
