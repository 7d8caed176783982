//! The checks of an assembled world that need its geometry and its robot: what parses and
//! resolves may still not be a cell the arm can work in.
//!
//! - **Objects inside objects.** Two solids may touch (a probe standing on its rack) but not
//!   interpenetrate, unless one is placed `part_of` the other, directly or through its chain
//!   (a peg in its hole, a probe in its rack). The depth is parry's exact contact between
//!   their collision shapes; a mesh's shape contains its solid and, for a concave mesh, exceeds
//!   it by at most its cover's excess ([`solid_excess_m`]), so that much more is allowed there
//!   and a refusal is always one of the solids themselves.
//! - **Objects in the robot's base.** The links no arm axis moves (the pedestal) stand where
//!   they stand at every pose: an object may not interpenetrate them.
//! - **Container slots.** Every declared slot lies on the container's footprint (its box or
//!   cylinder seen from above, to [`SLOT_TOLERANCE_M`]) and no two slots are the same place.
//! - **Reach** (a warning, not a refusal: an operator may still move the object or the robot):
//!   every typed position and every slot resolves to a tool pose that the arm reaches with the
//!   hand down, within its joint limits, on one of the world's kinematic branches.

use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;

use super::{Geometry, Iso3, Layout, Object, PositionKind, Problem, Vec3, World};
use crate::ExactKind;

/// How deep two solids may interpenetrate before they count as one inside the other, metres:
/// contact within a millimetre is two objects standing on each other, as modelled by hand.
pub const PENETRATION_TOLERANCE_M: f64 = 0.001;

/// How far a slot's place may lie beyond its container's footprint, and how close two slots'
/// places may come before they are the same place, metres.
pub const SLOT_TOLERANCE_M: f64 = 0.001;

/// One object's solid for the checks: its collision shape in the world and how much more
/// than the solid that shape may be.
struct Solid {
    /// Index in [`World::objects`].
    index: usize,
    world_from_shape: Iso3,
    shape: SharedShape,
    excess_m: f64,
}

/// How far an object's collision shape may reach beyond its solid, metres: 0 for primitives
/// and convex meshes (the shape is the solid), a cover box's diagonal for a concave mesh (the
/// cover's voxels exceed the solid by less than one voxel; see [`crate::Mesh::cover`]).
fn solid_excess_m(o: &Object) -> f64 {
    match &o.mesh {
        Some(m) if m.exact_kind() == ExactKind::CoverBoxes => m.voxel_m() * 3f64.sqrt(),
        _ => 0.0,
    }
}

fn solids(world: &World) -> Vec<Solid> {
    world
        .objects
        .iter()
        .enumerate()
        .filter_map(|(index, o)| {
            let (object_from_shape, shape) = o.collision_shape()?;
            Some(Solid {
                index,
                world_from_shape: o.world_from_object * object_from_shape,
                shape,
                excess_m: solid_excess_m(o),
            })
        })
        .collect()
}

/// How deep two placed shapes interpenetrate, metres (0 when they are apart or touch). A pair
/// parry cannot measure is measured through their bounding boxes, which contain them.
fn penetration_m(a: (&Iso3, &SharedShape), b: (&Iso3, &SharedShape)) -> f64 {
    match query::contact(a.0, a.1.as_ref(), b.0, b.1.as_ref(), 0.0) {
        Ok(Some(c)) => (-c.dist).max(0.0),
        Ok(None) => 0.0,
        Err(_) => {
            let (ba, bb) = (a.1.compute_aabb(a.0), b.1.compute_aabb(b.0));
            (0..3)
                .map(|k| (ba.maxs[k].min(bb.maxs[k]) - ba.mins[k].max(bb.mins[k])).max(0.0))
                .fold(f64::INFINITY, f64::min)
        }
    }
}

/// The objects `object` is a part of, nearest first (its `part_of` chain).
fn part_chain<'w>(world: &'w World, object: &'w Object) -> Vec<&'w str> {
    let mut out = Vec::new();
    let mut at = object.part_of.as_deref();
    while let Some(name) = at {
        if out.contains(&name) || out.len() > world.objects.len() {
            break;
        }
        out.push(name);
        at = world.object(name).and_then(|o| o.part_of.as_deref());
    }
    out
}

/// Refuses two objects that interpenetrate, unless one is a part of the other. The problem is
/// at the later object's placement (the one an edit most likely added or moved).
pub(super) fn overlaps(world: &World) -> Vec<Problem> {
    let solids = solids(world);
    let mut found = Vec::new();
    for (k, b) in solids.iter().enumerate() {
        let ob = &world.objects[b.index];
        let chain_b = part_chain(world, ob);
        let box_b = b.shape.compute_aabb(&b.world_from_shape);
        for a in &solids[..k] {
            let oa = &world.objects[a.index];
            if chain_b.contains(&oa.name.as_str())
                || part_chain(world, oa).contains(&ob.name.as_str())
            {
                continue;
            }
            let allowed_m = PENETRATION_TOLERANCE_M + a.excess_m + b.excess_m;
            if !a.shape.compute_aabb(&a.world_from_shape).intersects(&box_b) {
                continue;
            }
            let depth_m = penetration_m(
                (&a.world_from_shape, &a.shape),
                (&b.world_from_shape, &b.shape),
            );
            if depth_m > allowed_m {
                found.push(Problem {
                    json_path: format!("objects[{}].placement", b.index),
                    reason: format!(
                        "`{}` and `{}` interpenetrate by {:.1} mm (more than {:.1} mm): one stands \
                         inside the other; move one, or place `{}` as `part_of` `{}` if it \
                         belongs in it",
                        ob.name,
                        oa.name,
                        depth_m * 1e3,
                        allowed_m * 1e3,
                        ob.name,
                        oa.name
                    ),
                });
            }
        }
    }
    found
}

/// Refuses an object that interpenetrates a link no arm axis moves (the robot's base), at the
/// home pose (where those links are at every pose).
pub(super) fn base(world: &World) -> Vec<Problem> {
    let robot = &world.robot;
    let chain = robot.link_chain();
    let fixed: Vec<(String, Iso3, SharedShape)> = robot
        .placed_shapes(&robot.home(), 0.0)
        .into_iter()
        .filter(|p| !chain.moved_by_arm(p.link))
        .map(|p| {
            let (shape_from_parry, parry) = p.shape.to_parry();
            (
                robot.links()[p.link].name.clone(),
                p.world_from_shape * shape_from_parry,
                parry,
            )
        })
        .collect();
    let mut found = Vec::new();
    for s in solids(world) {
        let o = &world.objects[s.index];
        let allowed_m = PENETRATION_TOLERANCE_M + s.excess_m;
        let deepest = fixed
            .iter()
            .map(|(link, pose, shape)| {
                let depth = penetration_m((&s.world_from_shape, &s.shape), (pose, shape));
                (depth, link)
            })
            .filter(|(depth, _)| *depth > allowed_m)
            .max_by(|x, y| x.0.total_cmp(&y.0));
        if let Some((depth_m, link)) = deepest {
            found.push(Problem {
                json_path: format!("objects[{}].placement", s.index),
                reason: format!(
                    "`{}` intersects the robot's base (link `{link}`, which no joint moves) by \
                     {:.1} mm: place it clear of the robot",
                    o.name,
                    depth_m * 1e3
                ),
            });
        }
    }
    found
}

/// The JSON path of slot `k` of a container's layout, declared by `from`.
fn slot_path(world: &World, from: &str, k: usize) -> String {
    super::containers::path_of(world, from, &format!(".slots[{k}]"))
}

/// How far `p` (in the object frame) lies horizontally beyond the footprint of `g`, metres
/// (0 on or inside it), and the footprint in words.
fn beyond_footprint_m(g: &Geometry, p: &Vec3) -> (f64, String) {
    match *g {
        Geometry::Box { size_m } => (
            (p.x.abs() - size_m.x * 0.5)
                .max(p.y.abs() - size_m.y * 0.5)
                .max(0.0),
            format!("its box of {:.3} × {:.3} m", size_m.x, size_m.y),
        ),
        Geometry::Cylinder { radius_m, .. } => (
            (p.x.hypot(p.y) - radius_m).max(0.0),
            format!("its cylinder of radius {radius_m:.3} m"),
        ),
    }
}

/// Refuses a slot outside its container's footprint, and two slots at the same place. A slot
/// inherited from a class is reported once, at the class, for the first object it does not fit.
pub(super) fn slots(world: &World) -> Vec<Problem> {
    let mut found = Vec::new();
    for (i, o) in world.objects.iter().enumerate() {
        let Some(c) = world.container(&o.name) else {
            continue;
        };
        let (Some(Layout::Slots(specs)), Some(from)) = (&c.layout, &c.layout_from) else {
            continue;
        };
        let at = |k: usize| {
            if o.layout.is_some() {
                format!("objects[{i}].slots[{k}]")
            } else {
                slot_path(world, from, k)
            }
        };
        let object_from_world = o.world_from_object.inverse();
        let mut places: Vec<Vec3> = Vec::with_capacity(specs.len());
        for k in 0..specs.len() {
            let Ok(pose) = world.resolve_slot(&o.name, "place", k) else {
                // An unresolved place is the layout check's to report.
                break;
            };
            let p = (object_from_world * pose).translation.vector;
            if let Some(g) = &o.geometry {
                let (beyond_m, footprint) = beyond_footprint_m(g, &p);
                if beyond_m > SLOT_TOLERANCE_M {
                    super::containers::add(
                        &mut found,
                        at(k),
                        format!(
                            "slot {} of `{}` is at ({:.3}, {:.3}) m in its frame, {:.1} mm beyond \
                             {footprint} seen from above: a slot is a place on or in the \
                             container",
                            k + 1,
                            o.name,
                            p.x,
                            p.y,
                            beyond_m * 1e3
                        ),
                    );
                }
            }
            if let Some(j) = places
                .iter()
                .position(|q| (q - p).norm() <= SLOT_TOLERANCE_M)
            {
                super::containers::add(
                    &mut found,
                    at(k),
                    format!(
                        "slot {} of `{}` is the place of slot {} (within {:.0} mm): two objects \
                         would be set down at the same place",
                        k + 1,
                        o.name,
                        j + 1,
                        SLOT_TOLERANCE_M * 1e3
                    ),
                );
            }
            places.push(p);
        }
    }
    found
}

/// Why the arm cannot take the tool to `world_from_tool` on any of the world's branches (the
/// first branch's reason), or `None` if it can.
fn unreachable(world: &World, world_from_tool: &Iso3) -> Option<String> {
    let mut first = None;
    for b in world.branches() {
        match world.robot.ik_tool(world_from_tool, *b) {
            Ok(_) => return None,
            Err(e) => {
                first.get_or_insert_with(|| format!("{e} (branch {b})"));
            }
        }
    }
    first
}

/// Warns of every typed position and slot the arm cannot reach with the hand down: the
/// warning is at the JSON path that declares it and names the object, the position and why.
pub(super) fn reach(world: &World) -> Vec<Problem> {
    let mut found = Vec::new();
    let position_path = |o_index: usize, o: &Object, name: &str, from: &str| {
        if from == o.name {
            format!("objects[{o_index}].positions.{name}")
        } else {
            super::containers::path_of(world, from, &format!(".positions.{name}"))
        }
    };
    for (i, o) in world.objects.iter().enumerate() {
        for (name, spec) in world.positions_of(&o.name) {
            if spec.kind == PositionKind::ToolCorrection {
                continue;
            }
            let Ok(pose) = world.resolve(&o.name, &name) else {
                continue;
            };
            if let Some(why) = unreachable(world, &pose) {
                let p = pose.translation.vector;
                found.push(Problem {
                    json_path: position_path(i, o, &name, &spec.defined_by),
                    reason: format!(
                        "`{}.{name}` at ({:.3}, {:.3}, {:.3}) m is out of the arm's reach with \
                         the hand down: {why}",
                        o.name, p.x, p.y, p.z
                    ),
                });
            }
        }
        let Some(c) = world.container(&o.name) else {
            continue;
        };
        let (Some(Layout::Slots(specs)), Some(from)) = (&c.layout, &c.layout_from) else {
            continue;
        };
        for k in 0..specs.len().min(c.places()) {
            let Ok(pose) = world.resolve_slot(&o.name, "place", k) else {
                continue;
            };
            if let Some(why) = unreachable(world, &pose) {
                let p = pose.translation.vector;
                let at = if o.layout.is_some() {
                    format!("objects[{i}].slots[{k}]")
                } else {
                    slot_path(world, from, k)
                };
                found.push(Problem {
                    json_path: at,
                    reason: format!(
                        "slot {} of `{}` at ({:.3}, {:.3}, {:.3}) m is out of the arm's reach with \
                         the hand down: {why}",
                        k + 1,
                        o.name,
                        p.x,
                        p.y,
                        p.z
                    ),
                });
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use std::path::{Path, PathBuf};

    use serde_json::{Value as Json, json};

    use super::*;
    use crate::{World, WorldError};

    fn worlds_root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds")
    }

    /// A cell for the MANUTEC r3 (pedestal: a cylinder of radius 0.20 m up to 0.45 m): a table
    /// in front of it, a bin with two slots on it, a part on the table.
    fn cell() -> Json {
        let urdf = worlds_root().join("robots/manutec_r3.urdf");
        json!({
            "name": "cell",
            "robot": {"urdf": urdf.display().to_string(),
                      "home_joints_rad": [0.0, -0.3437, 1.7365, 0.0, 1.7488, 0.0]},
            "classes": [
                {"name": "object"},
                {"name": "table", "parent": "object"},
                {"name": "part", "parent": "object",
                 "positions": {"pre": {"type": "object", "offset_m": [0, 0, 0.2]},
                               "grip": {"type": "object", "offset_m": [0, 0, 0.03]}}},
                {"name": "bin", "parent": "object",
                 "positions": {"pre": {"type": "object", "offset_m": [0, 0, 0.3]},
                               "place": {"type": "object", "offset_m": [-0.06, 0, 0.1]}},
                 "slots": [{"type": "object", "offset_m": [-0.06, 0, 0.1]},
                           {"type": "object", "offset_m": [0.06, 0, 0.1]}]}
            ],
            "objects": [
                {"name": "table", "class": "table", "fixed": true,
                 "geometry": {"box": {"size_m": [0.6, 1.0, 0.7]}},
                 "placement": {"type": "world", "position_m": [0.85, 0, 0]}},
                {"name": "bin_1", "class": "bin", "fixed": true,
                 "geometry": {"box": {"size_m": [0.2, 0.1, 0.06]}},
                 "placement": {"type": "part_of", "parent": "table", "offset_m": [-0.1, 0.3, 0.7]}},
                {"name": "part_1", "class": "part",
                 "geometry": {"cylinder": {"radius_m": 0.02, "height_m": 0.06}},
                 "placement": {"type": "world", "position_m": [0.75, -0.2, 0.7]}}
            ]
        })
    }

    fn load(doc: &Json) -> Result<World, WorldError> {
        World::from_str(&doc.to_string(), Path::new("/nonexistent/cell/world.json"))
    }

    /// The first problem of a refused document: its JSON path and reason.
    fn refused(doc: &Json) -> (String, String) {
        let e = load(doc).expect_err("refused");
        (
            e.problems[0].json_path.clone(),
            e.problems[0].reason.clone(),
        )
    }

    #[test]
    fn the_cell_and_every_shipped_world_load_with_no_error_and_no_reach_warning() {
        let w = load(&cell()).unwrap_or_else(|e| panic!("{e}"));
        assert!(w.warnings().is_empty(), "{:?}", w.warnings());
        for name in World::list(&worlds_root()) {
            let w = World::load(&worlds_root().join(&name)).unwrap_or_else(|e| panic!("{e}"));
            assert!(w.warnings().is_empty(), "{name}: {:?}", w.warnings());
        }
    }

    #[test]
    fn an_object_inside_another_is_refused_naming_both() {
        let mut doc = cell();
        // A box sunk 5 cm into the table top.
        doc["objects"].as_array_mut().unwrap().push(json!({
            "name": "crate_1", "class": "object",
            "geometry": {"box": {"size_m": [0.1, 0.1, 0.1]}},
            "placement": {"type": "world", "position_m": [0.9, 0.0, 0.65]}
        }));
        let (field, reason) = refused(&doc);
        assert_eq!(field, "objects[3].placement");
        assert!(
            reason.contains("`crate_1` and `table` interpenetrate by 50.0 mm"),
            "{reason}"
        );
        // Standing on it (touching) is fine; so is half a millimetre of overlap.
        doc["objects"][3]["placement"]["position_m"] = json!([0.9, 0.0, 0.7]);
        load(&doc).unwrap_or_else(|e| panic!("{e}"));
        doc["objects"][3]["placement"]["position_m"] = json!([0.9, 0.0, 0.6995]);
        load(&doc).unwrap_or_else(|e| panic!("{e}"));
        // Two objects side by side that overlap, neither part of the other: both named.
        doc["objects"][3]["placement"]["position_m"] = json!([0.76, -0.2, 0.7]);
        let (field, reason) = refused(&doc);
        assert_eq!(field, "objects[3].placement");
        assert!(reason.contains("`crate_1` and `part_1`"), "{reason}");
    }

    #[test]
    fn a_part_of_an_object_may_stand_in_it_directly_or_through_its_chain() {
        let mut doc = cell();
        let objects = doc["objects"].as_array_mut().unwrap();
        // A peg sunk into the bin (a part of the bin, which is a part of the table): it
        // interpenetrates both, and may.
        objects.push(json!({
            "name": "peg_1", "class": "part",
            "geometry": {"cylinder": {"radius_m": 0.01, "height_m": 0.1}},
            "placement": {"type": "part_of", "parent": "bin_1", "offset_m": [0.0, 0.0, -0.02]}
        }));
        load(&doc).unwrap_or_else(|e| panic!("{e}"));
        // Placed in the world at the same spot, it is inside the bin and the table.
        let peg = doc["objects"][3]["placement"].clone();
        doc["objects"][3]["placement"] = json!({"type": "world", "position_m": [0.75, 0.3, 0.68]});
        let (field, reason) = refused(&doc);
        assert_eq!(field, "objects[3].placement");
        assert!(reason.contains("`peg_1` and `table`"), "{reason}");
        doc["objects"][3]["placement"] = peg;
        load(&doc).unwrap();
    }

    #[test]
    fn an_object_in_the_robots_base_is_refused() {
        let mut doc = cell();
        doc["objects"].as_array_mut().unwrap().push(json!({
            "name": "crate_1", "class": "object",
            "geometry": {"box": {"size_m": [0.2, 0.2, 0.2]}},
            "placement": {"type": "world", "position_m": [0.25, 0.0, 0.0]}
        }));
        let (field, reason) = refused(&doc);
        assert_eq!(field, "objects[3].placement");
        assert!(
            reason.contains("`crate_1` intersects the robot's base (link `base_link`"),
            "{reason}"
        );
        // Clear of the pedestal (radius 0.20 m): accepted.
        doc["objects"][3]["placement"]["position_m"] = json!([0.31, 0.0, 0.0]);
        load(&doc).unwrap_or_else(|e| panic!("{e}"));
    }

    #[test]
    fn a_slot_beyond_its_containers_footprint_is_refused_at_the_slot() {
        // Declared by the class: the problem is at the class's slot.
        let mut doc = cell();
        doc["classes"][3]["slots"][1]["offset_m"] = json!([0.16, 0, 0.1]);
        let (field, reason) = refused(&doc);
        assert_eq!(field, "classes[3].slots[1]");
        assert!(
            reason.contains("slot 2 of `bin_1` is at (0.160, 0.000) m in its frame, 60.0 mm beyond its box of 0.200 × 0.100 m"),
            "{reason}"
        );
        // Declared by the object (overriding the class): at the object's.
        let mut doc = cell();
        doc["objects"][1]["slots"] = json!([
            {"type": "object", "offset_m": [0.0, 0.0, 0.1]},
            {"type": "relative", "object": "table", "offset_m": [0.0, 0.0, 0.8]}
        ]);
        let (field, reason) = refused(&doc);
        assert_eq!(field, "objects[1].slots[1]");
        assert!(reason.contains("slot 2 of `bin_1`"), "{reason}");
        // A cylinder's footprint is its disc.
        let mut doc = cell();
        doc["objects"][1]["geometry"] = json!({"cylinder": {"radius_m": 0.05, "height_m": 0.06}});
        let (field, reason) = refused(&doc);
        assert_eq!(field, "classes[3].slots[0]");
        assert!(
            reason.contains("10.0 mm beyond its cylinder of radius 0.050 m"),
            "{reason}"
        );
    }

    #[test]
    fn two_slots_at_the_same_place_are_refused_at_the_second() {
        let mut doc = cell();
        doc["classes"][3]["slots"][1]["offset_m"] = json!([-0.0605, 0, 0.1]);
        let (field, reason) = refused(&doc);
        assert_eq!(field, "classes[3].slots[1]");
        assert!(
            reason.contains("slot 2 of `bin_1` is the place of slot 1"),
            "{reason}"
        );
        // 2 mm apart they are two places.
        doc["classes"][3]["slots"][1]["offset_m"] = json!([-0.058, 0, 0.1]);
        load(&doc).unwrap_or_else(|e| panic!("{e}"));
    }

    #[test]
    fn a_position_out_of_reach_is_accepted_with_a_warning_that_names_it_and_why() {
        let mut doc = cell();
        // 2.5 m up: beyond the arm (1.23 m from the shoulder to the wrist centre).
        doc["objects"][2]["positions"] =
            json!({"pre": {"type": "object", "offset_m": [0, 0, 2.5]}});
        let w = load(&doc).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w.warnings().len(), 1, "{:?}", w.warnings());
        let warning = &w.warnings()[0];
        assert_eq!(warning.json_path, "objects[2].positions.pre");
        assert!(
            warning.reason.contains("`part_1.pre` at (0.750, -0.200, 3.200) m is out of the arm's reach with the hand down: out of reach"),
            "{}",
            warning.reason
        );
        // The position is kept as written.
        assert_eq!(w.object("part_1").unwrap().positions["pre"].offset_m.z, 2.5);
        // Inherited from the class: the warning is at the class's position, and names the object.
        let mut doc = cell();
        doc["classes"][2]["positions"]["grip"]["offset_m"] = json!([2.0, 0, 0.03]);
        let w = load(&doc).unwrap_or_else(|e| panic!("{e}"));
        let paths: Vec<&str> = w.warnings().iter().map(|p| p.json_path.as_str()).collect();
        assert_eq!(paths, ["classes[2].positions.grip"], "{:?}", w.warnings());
        assert!(w.warnings()[0].reason.contains("`part_1.grip`"));
        // A slot out of reach (above its bin, so on its footprint): at the slot.
        let mut doc = cell();
        doc["objects"][1]["slots"] = json!([
            {"type": "object", "offset_m": [-0.06, 0.0, 0.1]},
            {"type": "object", "offset_m": [0.06, 0.0, 2.5]}
        ]);
        let w = load(&doc).unwrap_or_else(|e| panic!("{e}"));
        let slot: Vec<&Problem> = w
            .warnings()
            .iter()
            .filter(|p| p.json_path == "objects[1].slots[1]")
            .collect();
        assert_eq!(slot.len(), 1, "{:?}", w.warnings());
        assert!(
            slot[0].reason.contains("slot 2 of `bin_1` at"),
            "{}",
            slot[0].reason
        );
    }

    #[test]
    fn a_mesh_object_is_checked_by_its_collision_shape_less_its_covers_excess() {
        let dir = tempfile::tempdir().unwrap();
        // A ring (concave: its shape is its cover's boxes) standing on the table.
        let (v, t) = crate::torus_triangles(0.06, 0.015, 48, 16);
        std::fs::create_dir_all(dir.path().join("parts")).unwrap();
        std::fs::write(dir.path().join("parts/ring.stl"), crate::binary_stl(&v, &t)).unwrap();
        let mut doc = cell();
        doc["objects"].as_array_mut().unwrap().push(json!({
            "name": "ring_1", "class": "object",
            "geometry": {"mesh": {"file": "parts/ring.stl", "offset_m": [0, 0, 0.015]}},
            "placement": {"type": "world", "position_m": [0.9, 0.1, 0.7]}
        }));
        let file = dir.path().join("world.json");
        let w = World::from_str(&doc.to_string(), &file).unwrap_or_else(|e| panic!("{e}"));
        let ring = w.object("ring_1").unwrap();
        assert_eq!(
            ring.mesh.as_ref().unwrap().exact_kind(),
            ExactKind::CoverBoxes
        );
        // Sunk 2 cm into the table: refused.
        doc["objects"][3]["placement"]["position_m"] = json!([0.9, 0.1, 0.68]);
        let e = World::from_str(&doc.to_string(), &file).expect_err("sunk");
        assert_eq!(e.problems[0].json_path, "objects[3].placement", "{e}");
        assert!(e.problems[0].reason.contains("`ring_1` and `table`"), "{e}");
    }
}
