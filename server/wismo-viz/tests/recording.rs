//! The logger thread writes a readable `.rrd`, and the live gRPC server listens where it says.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use std::sync::Arc;
use std::time::Duration;

use common::{decode, scene};
use wismo_robot::{Collider, Iso3, Mesh, MeshOptions, Shape, Vec3, torus_triangles};
use wismo_viz::{GrpcConfig, ObjectScene, Viz, VizCommand, VizConfig, VizError};

#[test]
fn records_the_world_and_arm_states_to_an_rrd() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("session.rrd");
    let viz = Viz::spawn(VizConfig {
        application_id: "wismo-test".to_owned(),
        recording_name: "test".to_owned(),
        grpc: None,
        recording_path: Some(path.clone()),
    })
    .unwrap();
    let mut scene = scene();
    // A CAD part: drawn as its mesh, not as its bounding box.
    let (v, t) = torus_triangles(0.1, 0.03, 24, 12);
    let ring = Mesh::from_triangles("ring.stl", &v, &t, &MeshOptions::default()).unwrap();
    scene.objects.push(ObjectScene {
        name: "ring_1".to_owned(),
        class: "part".to_owned(),
        world_from_object: Iso3::translation(0.8, 0.3, 0.03),
        shapes: vec![Collider {
            shape: Shape::Box {
                half_extents_m: Vec3::new(0.13, 0.13, 0.03),
            },
            link_from_shape: Iso3::translation(0.0, 0.0, 0.03),
        }],
        mesh: Some(Arc::new(ring)),
    });
    let home = scene.robot.home();
    viz.send(VizCommand::LogWorld(Arc::new(scene)));
    let mut q = home;
    q[0] += 0.5;
    viz.send(VizCommand::LogArmState {
        sim_time_secs: 1.0,
        joints: q,
        gripper_width_m: 0.02,
    });
    viz.flush_blocking(Duration::from_secs(30)).unwrap();
    drop(viz);

    let d = decode(&path);
    let mut paths = d.entities();
    paths.extend(d.blueprint_entities);
    for expected in [
        "/world",
        "/world/floor",
        "/world/robot/base_link",
        "/world/robot/link3",
        "/world/robot/link3/collision/0",
        "/world/robot/jaw_left",
        "/world/objects/box_1",
        "/world/objects/box_1/shape/0",
        "/world/objects/ring_1",
        "/world/objects/ring_1/mesh",
        "/robot/gripper_width_m",
        "/robot/joints_rad",
    ] {
        assert!(
            paths.contains(expected),
            "{expected} missing from {paths:?}"
        );
    }
    assert!(
        !paths.contains("/world/objects/ring_1/shape/0"),
        "{paths:?}"
    );
}

#[test]
fn arm_state_before_world_is_reported_not_fatal() {
    let viz = Viz::spawn(VizConfig {
        application_id: "wismo-test".to_owned(),
        recording_name: "test".to_owned(),
        grpc: None,
        recording_path: None,
    })
    .unwrap();
    viz.send(VizCommand::LogArmState {
        sim_time_secs: 0.0,
        joints: [0.0; 6],
        gripper_width_m: 0.0,
    });
    // The thread logged the error and is still serving commands.
    viz.flush_blocking(Duration::from_secs(30)).unwrap();
}

#[test]
fn serves_grpc_on_a_free_port_and_refuses_a_taken_one() {
    let viz = Viz::spawn(VizConfig {
        application_id: "wismo-test".to_owned(),
        recording_name: "test".to_owned(),
        grpc: Some(GrpcConfig::loopback_auto()),
        recording_path: None,
    })
    .unwrap();
    let url = viz.grpc_url().unwrap().to_owned();
    let port: u16 = url
        .strip_prefix("rerun+http://127.0.0.1:")
        .and_then(|rest| rest.strip_suffix("/proxy"))
        .unwrap()
        .parse()
        .unwrap();
    std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();

    let second = Viz::spawn(VizConfig {
        application_id: "wismo-test".to_owned(),
        recording_name: "test".to_owned(),
        grpc: Some(GrpcConfig {
            port,
            ..GrpcConfig::loopback_auto()
        }),
        recording_path: None,
    });
    assert!(
        matches!(second, Err(VizError::GrpcBind { .. })),
        "{second:?}"
    );
}

#[test]
fn unwritable_recording_is_an_error() {
    let result = Viz::spawn(VizConfig {
        application_id: "wismo-test".to_owned(),
        recording_name: "test".to_owned(),
        grpc: None,
        recording_path: Some("/nonexistent/folder/x.rrd".into()),
    });
    assert!(
        matches!(result, Err(VizError::Recording { .. })),
        "{result:?}"
    );
}
