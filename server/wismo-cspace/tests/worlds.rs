//! The shipped worlds: every pair of pre-positions plans (both planners) into a trajectory that
//! passes the exact check against the world's own objects.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use wismo_cspace::{CSpaceConfig, PlannerKind, Scene};

fn check_world(name: &str) -> (usize, usize) {
    let world = common::shipped_world(name);
    let (mut scene, info) =
        Scene::from_world(&world, &CSpaceConfig::default(), false).expect("scene");
    assert!(info.stats.file_bytes > 0);
    let (mut planned, mut refused) = (0, 0);
    for (a, b, ta, tb) in common::pre_pairs(&world, common::cases(8)) {
        for kind in [PlannerKind::Minpot, PlannerKind::Optimal] {
            match scene.plan_tool(&ta, &tb, kind) {
                Ok(plan) => {
                    assert!(
                        plan.exact.is_free(),
                        "{name}: {a}.pre → {b}.pre ({kind:?}) collides: {:?}",
                        plan.exact.hits
                    );
                    planned += 1;
                }
                Err(e) => {
                    // A refusal must say why; it must never be a silent wrong answer.
                    assert!(!e.to_string().is_empty());
                    eprintln!("{name}: {a}.pre → {b}.pre ({kind:?}): {e}");
                    refused += 1;
                }
            }
        }
    }
    (planned, refused)
}

#[test]
fn space_lab_pre_positions_plan_collision_free() {
    let (planned, refused) = check_world("space-lab");
    assert!(
        planned > 0 && refused * 4 <= planned,
        "planned {planned}, refused {refused}"
    );
}

#[test]
fn assembly_pre_positions_plan_collision_free() {
    let (planned, refused) = check_world("assembly");
    assert!(
        planned > 0 && refused * 4 <= planned,
        "planned {planned}, refused {refused}"
    );
}

/// A world's tables go to the folder the application gave the world (the server: the user's
/// cache folder) and are found there again; the world's own folder is not written.
#[test]
fn a_worlds_tables_go_to_its_tables_folder() {
    let mut world = common::shipped_world("space-lab");
    let tables = tempfile::tempdir().expect("temporary folder");
    world.set_tables_dir(tables.path().to_path_buf());
    assert_eq!(world.tables_dir(), tables.path());
    let cfg = CSpaceConfig::default();
    let (table, first) = Scene::table_for_world(&world, &cfg, false, false).expect("table");
    assert!(!first.loaded, "a fresh folder has no table to load");
    let file = wismo_cspace::OcmemTable::cache_path(tables.path(), table.key());
    assert!(file.is_file(), "{} was not written", file.display());
    let written: Vec<_> = std::fs::read_dir(tables.path())
        .expect("reads the folder")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(written, [file.file_name().expect("a file name").to_owned()]);
    let (_, again) = Scene::table_for_world(&world, &cfg, false, false).expect("table");
    assert!(
        again.loaded,
        "the table is loaded from the folder it was stored in"
    );
}
