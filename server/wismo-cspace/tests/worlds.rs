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
