//! A world's planner scenes after an edit: derived from the old ones by re-mapping only the
//! objects that changed, they forbid exactly the c-space cells and hold exactly the exact
//! obstacles of scenes built from scratch for the edited world — for moved, added, removed and
//! reshaped objects, and for a new part that widens the load envelope (tables rebuilt).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use serde_json::{Value, json};
use wismo_cell::{CellScenes, changed_objects};
use wismo_cspace::CSpaceConfig;
use wismo_robot::World;

fn space_lab() -> (Value, std::path::PathBuf) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/space-lab/world.json");
    let text = std::fs::read_to_string(&file).unwrap();
    (serde_json::from_str(&text).unwrap(), file)
}

fn world(doc: &Value, file: &Path) -> World {
    World::from_str(&doc.to_string(), file).unwrap()
}

fn object<'a>(doc: &'a mut Value, name: &str) -> &'a mut Value {
    doc["objects"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|o| o["name"] == name)
        .unwrap()
}

fn assert_same(updated: &CellScenes, fresh: &CellScenes, what: &str) {
    for (k, (a, b)) in updated.scenes().zip(fresh.scenes()).enumerate() {
        assert!(
            a.map().forbidden() == b.map().forbidden(),
            "{what}: scene {k}'s forbidden cells differ"
        );
        let names = |s: &wismo_cspace::Scene| {
            let mut v: Vec<String> = s
                .exact_obstacles()
                .iter()
                .map(|o| format!("{} {:?}", o.name, o.world_from_shape))
                .collect();
            v.sort();
            v
        };
        assert_eq!(
            names(a),
            names(b),
            "{what}: scene {k}'s exact obstacles differ"
        );
    }
    assert_eq!(updated.scenes().count(), fresh.scenes().count());
}

#[test]
fn edited_worlds_scenes_remap_only_what_changed_and_equal_fresh_ones() {
    let cfg = CSpaceConfig::default();
    let (doc, file) = space_lab();
    let before = world(&doc, &file);
    let scenes = CellScenes::for_world(&before, &cfg).unwrap();

    // Moved, added and removed objects.
    let mut edited = doc.clone();
    object(&mut edited, "probe_4")["placement"]["offset_m"] = json!([-0.15, -0.25, 0.72]);
    edited["objects"].as_array_mut().unwrap().push(json!({
        "name": "crate_9", "class": "fixture", "fixed": true,
        "geometry": {"box": {"size_m": [0.2, 0.2, 0.3]}},
        "placement": {"type": "world", "position_m": [0.3, 0.7, 0.0]}
    }));
    let after = world(&edited, &file);
    let changed = changed_objects(&before, &after);
    assert_eq!(changed, ["crate_9", "probe_4"], "only what changed");
    let (updated, remapped) = scenes.updated(&before, &after).unwrap();
    assert_eq!(remapped, 2);
    assert_same(
        &updated,
        &CellScenes::for_world(&after, &cfg).unwrap(),
        "moved and added",
    );

    // Removed and reshaped; then a part larger than any other widens the load envelope.
    let mut edited2 = edited.clone();
    edited2["objects"]
        .as_array_mut()
        .unwrap()
        .retain(|o| o["name"] != "crate_9");
    object(&mut edited2, "camera_mast")["geometry"] = json!({"box": {"size_m": [0.1, 0.1, 0.9]}});
    let after2 = world(&edited2, &file);
    let (updated2, remapped2) = updated.updated(&after, &after2).unwrap();
    assert_eq!(remapped2, 2, "{:?}", changed_objects(&after, &after2));
    assert_same(
        &updated2,
        &CellScenes::for_world(&after2, &cfg).unwrap(),
        "removed and reshaped",
    );

    let mut edited3 = edited2.clone();
    let mut big = object(&mut edited3, "probe_4").clone();
    big["name"] = json!("big_part");
    big["geometry"] = json!({"cylinder": {"radius_m": 0.06, "height_m": 0.3}});
    big["placement"]["offset_m"] = json!([0.15, 0.3, 0.72]);
    edited3["objects"].as_array_mut().unwrap().push(big);
    let after3 = world(&edited3, &file);
    let (updated3, _) = updated2.updated(&after2, &after3).unwrap();
    assert_same(
        &updated3,
        &CellScenes::for_world(&after3, &cfg).unwrap(),
        "a wider load",
    );
}
