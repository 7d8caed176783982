//! Forward/inverse kinematics properties of the MANUTEC r3 and of a numerically solved variant.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use wismo_robot::{Cyl, IkError, KinematicState, Point3, Robot, kinematic_state};

fn r3_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/robots/manutec_r3.urdf")
}

fn r3() -> Robot {
    Robot::from_urdf_file(&r3_path()).expect("the shipped URDF loads")
}

#[test]
fn r3_has_the_published_geometry_and_limits() {
    let robot = r3();
    assert!(robot.has_closed_form_ik());
    let names: Vec<_> = robot.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
    );
    let upper: Vec<f64> = robot.joints()[..3].iter().map(|j| j.upper_rad).collect();
    assert_eq!(upper, [2.97, 2.01, 2.86]);
    let speeds: Vec<f64> = robot
        .joints()
        .iter()
        .map(|j| j.max_velocity_rad_s)
        .collect();
    assert_eq!(speeds, [3.0, 1.5, 5.2, 3.1, 3.1, 4.1]);
    let acc: Vec<f64> = robot
        .joints()
        .iter()
        .map(|j| j.max_acceleration_rad_s2)
        .collect();
    assert_eq!(acc, [15.0, 15.0, 15.0, 60.0, 60.0, 60.0]);
    // Zero configuration points straight up: shoulder 0.85, +0.50 upper arm, +0.73 forearm.
    let w = robot.wrist_centre(&[0.0; 6]);
    assert!((w - Point3::new(0.0, 0.0, 0.85 + 0.50 + 0.73)).norm() < 1e-12);
    let tool = robot.tool_pose(&[0.0; 6]).translation.vector;
    assert!((tool.z - (w.z + 0.25)).abs() < 1e-12);
    assert_eq!(robot.gripper().jaw_links.len(), 2);
    assert!((robot.gripper().max_width_m - 0.10).abs() < 1e-12);
}

#[test]
fn jaws_open_symmetrically() {
    let robot = r3();
    let poses = robot.link_poses(&[0.0; 6], 0.08);
    let [l, r] = robot.gripper().jaw_links[..] else {
        panic!("two jaws")
    };
    let gap = (poses[l].translation.vector - poses[r].translation.vector).norm();
    // Jaw frames start 0.02 m apart and each moves half the width.
    assert!((gap - (0.02 + 0.08)).abs() < 1e-12, "gap {gap}");
}

/// A wrist-centre point sampled in the region the arm can reach, in front.
fn reachable_point() -> impl Strategy<Value = Point3> {
    (0.35f64..1.15, -3.0f64..3.0, -0.2f64..0.9).prop_map(|(d, phi, elev)| {
        // Distance d from the shoulder at elevation `elev` rad above horizontal.
        let r = d * elev.cos();
        let z = 0.85 + d * elev.sin();
        Cyl {
            r_m: r.max(0.3),
            phi_rad: phi,
            z_m: z,
        }
        .to_point()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, .. ProptestConfig::default() })]

    #[test]
    fn fk_of_ik_is_the_target(p in reachable_point(), branch in 0usize..8) {
        let robot = r3();
        let state = KinematicState::all()[branch];
        match robot.ik_wrist(&p, state) {
            Ok(q) => {
                let w = robot.wrist_centre(&q);
                prop_assert!((w - p).norm() < 1e-9, "FK(IK(p)) = {w} for {p}");
                prop_assert_eq!(kinematic_state(&robot, &q), state);
                prop_assert!(robot.check_limits(&q).is_ok());
                // The hand points down.
                let z = robot.tool_pose(&q).rotation * wismo_robot::Vec3::z();
                prop_assert!((z + wismo_robot::Vec3::z()).norm() < 1e-9);
            }
            Err(IkError::JointLimit { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected {e} for reachable {p}"),
        }
    }
}

#[test]
fn the_default_branch_reaches_a_typical_table_point() {
    let robot = r3();
    let p = Point3::new(0.8, 0.2, 1.0);
    let q = robot
        .ik_wrist(&p, KinematicState::default())
        .expect("reachable");
    assert!((robot.wrist_centre(&q) - p).norm() < 1e-9);
}

#[test]
fn unreachable_points_fail_cleanly() {
    let robot = r3();
    let s = KinematicState::default();
    assert!(matches!(
        robot.ik_wrist(&Point3::new(2.0, 0.0, 0.85), s),
        Err(IkError::OutOfReach { .. })
    ));
    assert!(matches!(
        robot.ik_wrist(&Point3::new(0.0, 0.1, 0.85), s),
        Err(IkError::TooClose { .. })
    ));
    assert!(matches!(
        robot.ik_wrist(&Point3::new(f64::NAN, 0.0, 1.0), s),
        Err(IkError::NonFinite)
    ));
    // Far below the floor, still within the sphere of reach but beyond J2's limit.
    let low = robot.ik_wrist(&Point3::new(0.3, 0.0, -0.3), s);
    assert!(low.is_err(), "{low:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]
    #[test]
    fn points_beyond_reach_are_out_of_reach(phi in -3.1f64..3.1, elev in -1.5f64..1.5, extra in 0.001f64..2.0) {
        let robot = r3();
        let d = 1.23 + extra;
        let p = Cyl { r_m: d * elev.cos(), phi_rad: phi, z_m: 0.85 + d * elev.sin() }.to_point();
        for state in KinematicState::all() {
            let is_out_of_reach = matches!(robot.ik_wrist(&p, state), Err(IkError::OutOfReach { .. }));
            prop_assert!(is_out_of_reach);
        }
    }
}

/// The same arm with a different zero: the upper arm's frame is pitched by 90° so that at zero
/// configuration it points horizontally (as many vendors' URDFs do). The closed form reads the
/// joint axes, not the link frames, so it still applies; both it and the numeric solver must
/// find the same arm shapes as the closed form does on the original.
fn rotated_variant() -> Robot {
    let text = std::fs::read_to_string(r3_path()).expect("read URDF");
    let text = text.replace(
        "<origin xyz=\"0 0 0.40\" rpy=\"0 0 0\"/>\n    <axis xyz=\"0 1 0\"/>",
        "<origin xyz=\"0 0 0.40\" rpy=\"0 1.5707963267948966 0\"/>\n    <axis xyz=\"0 1 0\"/>",
    );
    assert!(
        text.contains("1.5707963267948966"),
        "the variant edit applied"
    );
    let acc = std::collections::BTreeMap::new();
    Robot::from_urdf_str(&text, Path::new("variant.urdf"), &acc).expect("variant loads")
}

#[test]
fn numeric_fallback_solves_a_non_canonical_urdf() {
    let robot = rotated_variant();
    assert!(robot.has_closed_form_ik());
    let reference = r3();
    let mut solved = 0;
    for (i, p) in [
        Point3::new(0.8, 0.2, 1.0),
        Point3::new(-0.5, 0.6, 1.3),
        Point3::new(0.4, -0.7, 0.7),
        Point3::new(0.9, 0.0, 1.5),
    ]
    .iter()
    .enumerate()
    {
        let state = KinematicState::default();
        let q = robot
            .ik_wrist_numeric(p, state)
            .unwrap_or_else(|e| panic!("point {i}: {e}"));
        let q_closed = robot.ik_wrist(p, state).expect("closed form");
        for k in 0..6 {
            assert!(wismo_robot::math::wrap_angle(q[k] - q_closed[k]).abs() < 1e-6);
        }
        assert!((robot.wrist_centre(&q) - p).norm() < 1e-9);
        assert_eq!(kinematic_state(&robot, &q), state);
        // Same arm, same branch: the same shape as the closed form gives.
        let q_ref = reference.ik_wrist(p, state).expect("reference");
        let a = robot.link_poses(&q, 0.0);
        let b = reference.link_poses(&q_ref, 0.0);
        let tool_a = a[robot.tool_link()].translation.vector;
        let tool_b = b[reference.tool_link()].translation.vector;
        assert!((tool_a - tool_b).norm() < 1e-8);
        solved += 1;
    }
    assert_eq!(solved, 4);
}

#[test]
fn self_collision_is_detected_when_the_hand_folds_back() {
    let robot = r3();
    // Upright arm: no self-contact.
    assert_eq!(robot.self_collision(&[0.0; 6], 0.05), None);
    // Forearm folded down against the upper arm at J3's limit.
    let folded = [0.0, 0.0, 2.86, 0.0, 0.0, 0.0];
    assert!(robot.self_collision(&folded, 0.05).is_some());
}

/// Malformed or unusable URDFs are errors that name the file and the reason.
#[test]
fn bad_urdfs_are_rejected_with_a_reason() {
    let good = std::fs::read_to_string(r3_path()).expect("read URDF");
    let acc = std::collections::BTreeMap::new();
    let check = |text: &str, expected: &str| {
        let err = Robot::from_urdf_str(text, Path::new("bad.urdf"), &acc).expect_err("must fail");
        let msg = err.to_string();
        assert!(msg.starts_with("bad.urdf: bad URDF: "), "{msg}");
        assert!(msg.contains(expected), "expected `{expected}` in: {msg}");
    };
    check("<robot name=\"x\"><link name=\"a\"></robot>", "");
    check(
        &good
            .replace("<link name=\"tool\"/>", "<link name=\"tcp\"/>")
            .replace("link=\"tool\"", "link=\"tcp\""),
        "no link named `tool`",
    );
    check(
        &good.replace(
            "type=\"revolute\">\n    <parent link=\"link5\"/>",
            "type=\"fixed\">\n    <parent link=\"link5\"/>",
        ),
        "expected 6 revolute joints",
    );
    check(
        &good.replace(
            "<sphere radius=\"0.07\"/>",
            "<mesh filename=\"wrist.stl\"/>",
        ),
        // Meshes are read relative to the URDF; this one does not exist.
        "wrist.stl: cannot read",
    );
    check(
        &good.replace("<parent link=\"link3\"/>", "<parent link=\"link9\"/>"),
        "unknown parent link `link9`",
    );
    check(
        &good.replace(
            "<origin xyz=\"0 0 0.37\" rpy=\"0 0 0\"/>",
            "<origin xyz=\"0.05 0 0.37\" rpy=\"0 0 0\"/>",
        ),
        "not spherical",
    );
    check(
        &good.replace(
            "lower=\"-2.01\" upper=\"2.01\"",
            "lower=\"2.01\" upper=\"-2.01\"",
        ),
        "lower limit",
    );
    let missing = Robot::from_urdf_file(Path::new("/nonexistent/r3.urdf")).expect_err("missing");
    assert!(missing.to_string().contains("cannot read"), "{missing}");
}
