//! The closed-form IK on every shipped robot (the MANUTEC r3 without offsets, the PUMA 560 with
//! its lateral shoulder offset, the KUKA KR 6 R900 with in-plane shoulder and elbow offsets),
//! checked against forward kinematics and against the numeric solver, and the reasons given for
//! arms that do not fit.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};
use wismo_robot::{IkError, KinematicState, Point3, Robot, Vec3, kinematic_state};

const ROBOTS: [&str; 3] = ["manutec_r3", "puma_560", "kuka_kr6_r900"];

fn urdf(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../worlds/robots/{name}.urdf"))
}

fn load(name: &str) -> Robot {
    Robot::from_urdf_file(&urdf(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Wrist centres the arm reaches: forward kinematics of random J1–J3 within the limits.
fn reachable(robot: &Robot) -> impl Strategy<Value = Point3> + use<> {
    let j = robot.joints();
    let robot = robot.clone();
    (
        j[0].lower_rad..j[0].upper_rad,
        j[1].lower_rad..j[1].upper_rad,
        j[2].lower_rad..j[2].upper_rad,
    )
        .prop_map(move |(a, b, c)| robot.wrist_centre(&[a, b, c, 0.0, 0.0, 0.0]))
}

/// Reachable wrist centres of `robot`, drawn one a call by a deterministic runner (the same
/// points every run).
fn reachable_points(robot: &Robot) -> impl FnMut() -> Point3 + use<> {
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    );
    let strategy = reachable(robot);
    move || strategy.new_tree(&mut runner).expect("sample").current()
}

#[test]
fn the_derived_geometry_is_the_published_one() {
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    let r3 = load("manutec_r3");
    let g = r3.arm_geometry().expect("r3 closed form");
    assert!(close(g.upper_arm_m, 0.50) && close(g.forearm_m, 0.73));
    assert!(close(g.shoulder_offset_m, 0.0) && close(g.lateral_offset_m, 0.0));
    assert!(close(g.elbow_offset_m, 0.0));

    let puma = load("puma_560");
    let g = puma.arm_geometry().expect("puma closed form");
    assert!(close(g.upper_arm_m, 0.4318));
    assert!(close(g.lateral_offset_m.abs(), 0.15005));
    assert!(close(g.elbow_offset_m, 0.0203));
    assert!(close(g.forearm_along_j4_m, 0.4318));
    assert!(close(g.shoulder_offset_m, 0.0));

    let kr6 = load("kuka_kr6_r900");
    let g = kr6.arm_geometry().expect("kr6 closed form");
    assert!(close(g.shoulder_offset_m, 0.025));
    assert!(close(g.shoulder_height_m, 0.90));
    assert!(close(g.upper_arm_m, 0.455));
    assert!(close(g.elbow_offset_m, 0.035));
    assert!(close(g.forearm_along_j4_m, 0.420));
    assert!(close(g.lateral_offset_m, 0.0));
}

/// FK(IK(p)) = p to 1e-9 on every branch, the branch is the one asked for, the hand points
/// down, and only a joint limit (or, on the other shoulder branch of an offset arm, the reach)
/// may refuse a reachable point. Every branch must solve some of the points.
#[test]
fn fk_of_ik_is_the_target_on_every_branch_of_every_robot() {
    for name in ROBOTS {
        let robot = load(name);
        let mut draw = reachable_points(&robot);
        let mut solved = [0usize; 8];
        // Whether a branch failed, wherever its wrist sibling solved, only at a wrist joint.
        let mut wrist_limits_only = [true; 8];
        for _ in 0..3000 {
            let p = draw();
            let mut results = Vec::with_capacity(8);
            for (k, state) in KinematicState::all().into_iter().enumerate() {
                let result = robot.ik_wrist(&p, state);
                match &result {
                    Ok(q) => {
                        let w = robot.wrist_centre(q);
                        assert!(
                            (w - p).norm() < 1e-9,
                            "{name} {state:?}: FK(IK(p)) = {w} for {p}"
                        );
                        assert_eq!(kinematic_state(&robot, q), state, "{name} at {p}");
                        assert!(robot.check_limits(q).is_ok());
                        let z = robot.tool_pose(q).rotation * Vec3::z();
                        assert!(
                            (z + Vec3::z()).norm() < 1e-9,
                            "{name}: the hand points down"
                        );
                        let yaw_axis = robot.tool_pose(q).rotation * Vec3::x();
                        let phi = p.y.atan2(p.x);
                        let want = wismo_robot::math::hand_down(phi) * Vec3::x();
                        assert!((yaw_axis - want).norm() < 1e-9, "{name}: the yaw follows φ");
                        solved[k] += 1;
                    }
                    Err(IkError::JointLimit { .. }) => {}
                    Err(
                        IkError::OutOfReach { .. }
                        | IkError::TooClose { .. }
                        | IkError::InsideLateralOffset { .. },
                    ) if has_offsets(&robot) => {}
                    Err(e) => panic!("{name} {state:?}: unexpected {e} for reachable {p}"),
                }
                results.push(result);
            }
            // The two wrist branches share J1–J3; where one solves, the other may fail only at
            // a wrist joint.
            for k in 0..8 {
                let sibling = k ^ 1;
                if results[sibling].is_ok()
                    && let Err(IkError::JointLimit { joint, .. }) = results[k]
                {
                    assert!(
                        joint >= 3,
                        "{name}: wrist siblings differ at J{}",
                        joint + 1
                    );
                } else if results[sibling].is_ok() && results[k].is_err() {
                    wrist_limits_only[k] = false;
                }
            }
        }
        for (k, n) in solved.iter().enumerate() {
            let state = KinematicState::all()[k];
            // A branch solves a good share of the points, unless the wrist's limits forbid it
            // with the hand down (the r3's J4 cannot reach the half turn a wrist flip needs).
            assert!(
                *n > 100 || wrist_limits_only[k],
                "{name} {state:?} solved only {n} of 3000"
            );
        }
    }
}

fn has_offsets(robot: &Robot) -> bool {
    let g = robot.arm_geometry().expect("closed form");
    g.shoulder_offset_m.abs() > 1e-9 || g.lateral_offset_m.abs() > 1e-9
}

/// The numeric solver, started from seeds that know nothing of the closed form, finds the same
/// joints on the same branch wherever it converges, and converges for most points.
#[test]
fn the_numeric_ik_agrees_with_the_closed_form_on_every_robot() {
    for name in ROBOTS {
        let robot = load(name);
        let mut draw = reachable_points(&robot);
        let (mut compared, mut agreed) = (0, 0);
        while compared < 150 {
            let p = draw();
            for state in KinematicState::all() {
                let Ok(q) = robot.ik_wrist(&p, state) else {
                    continue;
                };
                compared += 1;
                if let Ok(qn) = robot.ik_wrist_numeric(&p, state) {
                    for k in 0..6 {
                        let d = wismo_robot::math::wrap_angle(q[k] - qn[k]);
                        // At J5 = 0 the wrist is singular and J4, J6 trade angles freely.
                        if q[4].abs() > 1e-3 {
                            assert!(
                                d.abs() < 1e-6,
                                "{name} {state:?} J{}: {} vs {}",
                                k + 1,
                                q[k],
                                qn[k]
                            );
                        }
                    }
                    agreed += 1;
                }
            }
        }
        assert!(
            agreed * 10 >= compared * 8,
            "{name}: numeric converged {agreed} of {compared}"
        );
    }
}

/// An arm the closed form does not fit is refused by the closed form with the reason, and the
/// numeric solver still solves it.
#[test]
fn arms_that_do_not_fit_say_why() {
    let good = std::fs::read_to_string(urdf("manutec_r3")).expect("read");
    let acc = BTreeMap::new();
    let variant = |from: &str, to: &str| {
        assert!(good.contains(from), "edit applies: {from}");
        Robot::from_urdf_str(&good.replacen(from, to, 1), Path::new("variant.urdf"), &acc)
            .expect("variant loads")
    };
    // J3 tilted by 0.1 rad about the upper arm: no longer parallel to J2.
    let tilted = variant(
        "<origin xyz=\"0 0 0.50\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"0 0 0.50\" rpy=\"0 0 0.1\"/>",
    );
    assert!(!tilted.has_closed_form_ik());
    assert!(
        tilted
            .closed_form_refusal()
            .unwrap()
            .contains("J3 is not parallel to J2")
    );
    let p = Point3::new(0.8, 0.2, 1.0);
    let q = tilted
        .ik_wrist(&p, KinematicState::default())
        .expect("numeric solves it");
    assert!((tilted.wrist_centre(&q) - p).norm() < 1e-9);

    let leaning = variant(
        "<origin xyz=\"0 0 0.45\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"0 0 0.45\" rpy=\"0.05 0 0\"/>",
    );
    assert!(
        leaning
            .closed_form_refusal()
            .unwrap()
            .contains("J1 is not vertical")
    );
}

#[test]
fn inside_the_lateral_offset_is_a_clear_error() {
    let puma = load("puma_560");
    let err = puma
        .ik_wrist(&Point3::new(0.05, 0.0, 1.0), KinematicState::default())
        .expect_err("no J1 puts the arm's plane through the axis");
    assert!(matches!(err, IkError::InsideLateralOffset { .. }), "{err}");
    assert!(err.to_string().contains("lateral offset"), "{err}");
}
