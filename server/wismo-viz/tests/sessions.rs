//! One recording per session: each session's `.rrd` is decoded and checked for its own
//! recording, the world, every arm sample, every gross motion's c-space at its start, the
//! blueprint, and few large chunks.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Duration;

use common::*;
use rerun::blueprint::components::PanelState;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::external::re_sdk_types::blueprint::archetypes::{PanelBlueprint, TimePanelBlueprint};
use rerun::log::LogMsg;
use wismo_viz::{
    CSpaceKind, FileBatching, SessionRecording, Viz, VizCommand, VizConfig, obstacle_entity,
    review_blueprint_rbl,
};

fn server(dir: &std::path::Path) -> wismo_viz::VizHandle {
    Viz::spawn(VizConfig {
        application_id: "wismo-test".to_owned(),
        recording_name: "server".to_owned(),
        grpc: None,
        recording_path: Some(dir.join("server.rrd")),
    })
    .unwrap()
}

fn session(id: &str, dir: &std::path::Path) -> SessionRecording {
    SessionRecording {
        recording_id: id.to_owned(),
        name: format!("session {id}"),
        recording_path: Some(dir.join(format!("{id}.rrd"))),
        batching: FileBatching::Compact,
        world: None,
    }
}

fn scalar_values(d: &Decoded, entity: &str) -> Vec<(i64, Vec<f64>)> {
    let component = rerun::Scalars::descriptor_scalars().component;
    let mut rows: Vec<(i64, Vec<f64>)> = d
        .of(entity)
        .flat_map(|c| {
            c.iter_component_indices("sim_time".into(), component)
                .map(|(t, _)| t.as_i64())
                .zip(
                    c.iter_component::<rerun::components::Scalar>(component)
                        .map(|s| s.iter().map(|v| v.0.0).collect::<Vec<f64>>()),
                )
                .collect::<Vec<_>>()
        })
        .collect();
    rows.sort_by_key(|(t, _)| *t);
    rows
}

fn strips_at(d: &Decoded, entity: &str, t_ns: i64) -> Vec<Vec<[f32; 3]>> {
    let component = rerun::LineStrips3D::descriptor_strips().component;
    d.of(entity)
        .flat_map(|c| {
            c.iter_component_indices("sim_time".into(), component)
                .map(|(t, _)| t.as_i64())
                .zip(
                    c.iter_component::<rerun::components::LineStrip3D>(component)
                        .map(|strips| {
                            strips
                                .iter()
                                .map(|s| s.0.iter().map(|p| p.0).collect::<Vec<[f32; 3]>>())
                                .collect::<Vec<_>>()
                        }),
                )
                .filter(|(t, _)| *t == t_ns)
                .map(|(_, s)| s)
                .collect::<Vec<_>>()
        })
        .flatten()
        .collect()
}

#[test]
fn each_session_has_its_own_complete_recording() {
    let dir = tempfile::tempdir().unwrap();
    let viz = server(dir.path());
    viz.send(VizCommand::LogWorld(Arc::new(scene())));
    viz.send(VizCommand::LogTableBoxes(vec![(
        "box_7".to_owned(),
        [0.5, 0.5, 0.05],
        [0.1, 0.1, 0.1],
    )]));

    let first = viz.begin_session(&session("s-1", dir.path())).unwrap();
    let sent_first = record_stow_all(&first, 3, false);
    // A second session while the first is still open: its own time starts at 0 again.
    let second = viz.begin_session(&session("s-2", dir.path())).unwrap();
    let sent_second = record_stow_all(&second, 2, false);
    first.finish_blocking(Duration::from_secs(60)).unwrap();
    second.finish_blocking(Duration::from_secs(60)).unwrap();
    // The server's recording is complete once the last handle (sessions hold one) is gone.
    drop((first, second, viz));

    let robot = robot();
    for (id, sent) in [("s-1", &sent_first), ("s-2", &sent_second)] {
        let d = decode(&dir.path().join(format!("{id}.rrd")));
        assert_eq!(
            d.recordings,
            BTreeSet::from([id.to_owned()]),
            "one recording of its own in {id}"
        );
        let entities = d.entities();
        for e in [
            "/world/floor",
            "/world/robot/base_link",
            "/world/objects/box_1/shape/0",
            "/world/table_boxes/box_7",
            "/cspace/forbidden/static/0",
            "/sensors/force_n/z",
            "/log",
            "/state",
        ] {
            assert!(entities.contains(e), "{e} missing from {id}: {entities:?}");
        }

        // Every arm sample, for every link, and the joint values themselves.
        let expected: Vec<i64> = std::iter::once(0)
            .chain(sent.arm.iter().map(|(t, _, _)| ns(*t)))
            .collect();
        let transform = rerun::Transform3D::descriptor_translation().component;
        for link in robot.links() {
            let entity = format!("/world/robot/{}", link.name);
            let times = d.times_ns(&entity, transform);
            assert_eq!(times.len(), expected.len(), "{entity} in {id}");
            for (a, b) in times.iter().zip(&expected) {
                assert!((a - b).abs() <= 1, "{entity} in {id}: {a} vs {b}");
            }
        }
        let joints = scalar_values(&d, "/robot/joints_rad");
        assert_eq!(joints.len(), sent.arm.len(), "joint rows in {id}");
        for ((t, values), (t_sent, q, _)) in joints.iter().zip(&sent.arm) {
            assert!((t - ns(*t_sent)).abs() <= 1);
            assert_eq!(values.len(), 6);
            for (v, q) in values.iter().zip(q) {
                assert!((v - q).abs() < 1e-12, "{id} at {t}: {values:?} vs {q:?}");
            }
        }
        let force = scalar_values(&d, "/sensors/force_n/z");
        assert_eq!(
            force
                .iter()
                .map(|(t, v)| (*t, v[0]))
                .collect::<Vec<(i64, f64)>>(),
            sent.force_z
                .iter()
                .map(|(t, f)| (ns(*t), *f))
                .collect::<Vec<_>>()
        );

        // Every gross motion's c-space at its start time, with its path.
        assert!(d.has_static("/cspace/forbidden/static/0"));
        let mut previous: Option<&Vec<[f32; 3]>> = None;
        for m in &sent.motions {
            let t = ns(m.t_s);
            for e in [
                "/cspace/motion/start",
                "/cspace/motion/goal",
                "/cspace_slices/start",
                "/cspace_slices/goal",
                "/planner/expanded_cells",
                "/planner/planning_ms",
            ] {
                let component = match e {
                    "/cspace_slices/start" | "/cspace_slices/goal" => {
                        rerun::Image::descriptor_buffer().component
                    }
                    "/planner/expanded_cells" | "/planner/planning_ms" => {
                        rerun::Scalars::descriptor_scalars().component
                    }
                    _ => rerun::Points3D::descriptor_positions().component,
                };
                assert!(
                    d.times_ns(e, component).contains(&t),
                    "{e} not at {t} in {id}"
                );
            }
            for name in &m.obstacles {
                let times = d.times_ns_of(
                    &obstacle_entity(name),
                    rerun::Points3D::descriptor_positions().component,
                );
                assert!(
                    times.iter().any(|&o| o <= t),
                    "the layer of {name} is not shown at {t} in {id}: {times:?}"
                );
            }
            assert_eq!(
                strips_at(&d, "/cspace/motion/path", t),
                vec![m.path_cspace.clone()],
                "c-space path at {t} in {id}"
            );
            assert_eq!(
                strips_at(&d, "/world/motion/path", t),
                vec![m.path_world.clone()],
                "workspace path at {t} in {id}"
            );
            if m.kind == CSpaceKind::Replan {
                assert_eq!(
                    strips_at(&d, "/cspace/motion/replaced_path", t),
                    vec![previous.unwrap().clone()],
                    "the replaced path stays visible at {t} in {id}"
                );
            }
            previous = Some(&m.path_cspace);
        }
        assert!(
            sent.motions
                .iter()
                .any(|m| m.kind == CSpaceKind::Replan && !m.obstacles.is_empty()),
            "the session has a replan around an obstacle"
        );

        // The blueprint is in the file, active and the default.
        assert_eq!(d.blueprint_stores.len(), 1, "{id}");
        assert_eq!(d.activations, vec![(true, true)], "{id}");
        assert!(
            d.blueprint_entities.iter().any(|e| e.starts_with("/view/")),
            "{:?}",
            d.blueprint_entities
        );

        // Few large chunks: the temporal data of each link in one chunk.
        let per_entity = chunks_per_entity(&d);
        for link in robot.links() {
            let n = per_entity[&format!("/world/robot/{}", link.name)];
            // The home pose at 0 and the motion in one chunk; collision shapes are children.
            assert!(n <= 2, "{} chunks for link {} in {id}", n, link.name);
        }
        assert!(per_entity["/robot/joints_rad"] <= 1, "{per_entity:?}");
    }

    // The server's own recording has the world but none of the sessions' motions.
    let d = decode(&dir.path().join("server.rrd"));
    assert_eq!(d.recordings, BTreeSet::from(["server".to_owned()]));
    let entities = d.entities();
    assert!(entities.contains("/world/robot/base_link"));
    assert!(!entities.contains("/cspace/motion/path"));
}

#[test]
fn commands_after_a_session_ended_are_dropped_and_others_go_on() {
    let dir = tempfile::tempdir().unwrap();
    let viz = server(dir.path());
    viz.send(VizCommand::LogWorld(Arc::new(scene())));
    let s = viz.begin_session(&session("s-1", dir.path())).unwrap();
    s.finish_blocking(Duration::from_secs(30)).unwrap();
    s.send(VizCommand::LogArmState {
        sim_time_secs: 1.0,
        joints: [0.0; 6],
        gripper_width_m: 0.0,
    });
    s.flush_blocking(Duration::from_secs(30)).unwrap();
    viz.flush_blocking(Duration::from_secs(30)).unwrap();
    let d = decode(&dir.path().join("s-1.rrd"));
    assert!(d.entities().contains("/world/robot/base_link"));
    assert!(!d.entities().contains("/robot/joints_rad"));
}

#[test]
fn a_session_file_that_cannot_be_created_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let viz = server(dir.path());
    let result = viz.begin_session(&SessionRecording {
        recording_path: Some("/nonexistent/folder/s.rrd".into()),
        ..session("s-1", dir.path())
    });
    assert!(
        matches!(result, Err(wismo_viz::VizError::Recording { .. })),
        "{result:?}"
    );
}

#[test]
fn the_blueprint_file_holds_only_the_layout() {
    let bytes = review_blueprint_rbl("wismo-test").unwrap();
    let mut stores = BTreeSet::new();
    let mut views = BTreeSet::new();
    let mut activated = false;
    let mut panels = BTreeSet::new();
    for msg in DecoderApp::decode_lazy(bytes.as_slice()) {
        match msg.unwrap() {
            LogMsg::SetStoreInfo(info) => {
                assert!(info.info.store_id.is_blueprint());
                assert_eq!(
                    info.info.store_id.application_id().to_string(),
                    "wismo-test"
                );
                stores.insert(info.info.store_id.recording_id().to_string());
            }
            LogMsg::ArrowMsg(store, arrow) => {
                assert!(store.is_blueprint());
                let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).unwrap();
                let entity = chunk.entity_path().to_string();
                for component in [
                    PanelBlueprint::descriptor_state().component,
                    TimePanelBlueprint::descriptor_state().component,
                ] {
                    for states in chunk.iter_component::<PanelState>(component) {
                        for state in states.iter() {
                            panels.insert((entity.clone(), format!("{state:?}")));
                        }
                    }
                }
                views.insert(entity);
            }
            LogMsg::BlueprintActivationCommand(cmd) => {
                activated = cmd.make_active && cmd.make_default;
            }
        }
    }
    assert_eq!(stores.len(), 1, "one blueprint store");
    assert!(activated);
    // Eleven views (cell, five plots, c-space, two slices, log, state) plus containers.
    let n_views = views
        .iter()
        .filter(|e| e.starts_with("/view/") && !e.contains("ViewContents"))
        .filter(|e| e.matches('/').count() == 2)
        .count();
    assert_eq!(n_views, 11, "{views:?}");
    // The viewer's own panels start collapsed, so the views' size is the layout's alone.
    let collapsed = ["/blueprint_panel", "/selection_panel", "/time_panel"]
        .map(|e| (e.to_owned(), format!("{:?}", PanelState::Collapsed)));
    assert_eq!(panels, BTreeSet::from(collapsed));
}
