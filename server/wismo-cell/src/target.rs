//! Targets of actions resolved from the world's typed positions.

use wismo_action::Target;
use wismo_robot::{Iso3, Vec3, World};

/// Resolves a world position to an action target, with an optional offset in metres.
pub fn target(
    world: &World,
    object: &str,
    position: &str,
    offset_m: Vec3,
) -> Result<Target, String> {
    let pose = world.resolve(object, position).map_err(|e| e.to_string())?;
    let moved = Iso3::from_parts((pose.translation.vector + offset_m).into(), pose.rotation);
    let name = if offset_m == Vec3::zeros() {
        format!("{object}.{position}")
    } else {
        format!(
            "{object}.{position} + ({:.3}, {:.3}, {:.3})",
            offset_m.x, offset_m.y, offset_m.z
        )
    };
    Ok(Target {
        name,
        world_from_tool: moved,
    })
}
