//! The driver protocol's messages: every message survives JSON both ways, its fields are
//! ROS 2's, `wismo-controller`'s values convert without loss, bad input is an error that
//! says why, and every JSON example in `PROTOCOL.md` is a message.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_cell::controller::{
    ErrorCode, GoalStatus, GuardStop, JointState, JointTolerance, JointTrajectory, Tolerances,
    TrajectoryGoal, TrajectoryPoint, Wrench, WrenchGuard,
};
use wismo_cell::protocol::{
    ClientMessage, DetectedBoxMsg, DriverMessage, Duration, GripperCommandMsg, Header,
    PROTOCOL_NAME, PROTOCOL_VERSION, ProtocolError, detected_boxes, duration_from_secs,
    goal_message, joint_state, joint_state_message, parse_client_message, parse_driver_message,
    result_fields, result_status, secs_from_duration, trajectory_goal, wrench, wrench_msg,
};

fn goal() -> TrajectoryGoal {
    let names: Vec<String> = (1..=6).map(|i| format!("joint_{i}")).collect();
    TrajectoryGoal {
        trajectory: JointTrajectory {
            joint_names: names.clone(),
            points: (0..4)
                .map(|k| TrajectoryPoint {
                    positions_rad: (0..6)
                        .map(|j| 0.1 * f64::from(k) - 0.03 * f64::from(j))
                        .collect(),
                    velocities_rad_s: vec![0.25; 6],
                    accelerations_rad_s2: if k == 0 { Vec::new() } else { vec![-1.5; 6] },
                    time_from_start_s: 0.01 * f64::from(k) + 1.25 * f64::from(k / 3),
                })
                .collect(),
        },
        tolerances: Tolerances {
            path: vec![JointTolerance {
                name: names[1].clone(),
                position_rad: 0.05,
                velocity_rad_s: 0.0,
                acceleration_rad_s2: -1.0,
            }],
            goal: Vec::new(),
            goal_time_tolerance_s: 0.5,
        },
        guard: Some(WrenchGuard {
            max_force_n: 10.0,
            max_torque_nm: Some(2.5),
        }),
        start_s: 12.5,
    }
}

fn client_examples() -> Vec<ClientMessage> {
    vec![
        ClientMessage::Hello {
            protocol: PROTOCOL_NAME.into(),
            version: PROTOCOL_VERSION,
            client: "wismo 0.1.0".into(),
        },
        goal_message(7, &goal()).unwrap(),
        ClientMessage::CancelGoal { goal_id: 7 },
        ClientMessage::GripperCommandGoal {
            goal_id: 8,
            command: GripperCommandMsg {
                position: 0.0,
                max_effort: 30.0,
            },
        },
        ClientMessage::Stop {},
        ClientMessage::Heartbeat { seq: 3 },
    ]
}

fn driver_examples() -> Vec<DriverMessage> {
    let stamp = duration_from_secs(12.345).unwrap();
    let header = Header {
        stamp,
        frame_id: "base_link".into(),
    };
    let point = |x: f64| wismo_cell::protocol::JointTrajectoryPointMsg {
        positions: vec![x; 6],
        velocities: vec![0.0; 6],
        accelerations: Vec::new(),
        time_from_start: Duration {
            sec: 0,
            nanosec: 10_000_000,
        },
    };
    let (error_code, error_string, wismo_guard_stop) =
        result_fields(&GoalStatus::GuardStopped(GuardStop {
            time_s: 12.345,
            positions_rad: vec![0.5; 6],
            wrench: Wrench {
                force_n: [0.0, 0.0, 12.0],
                torque_nm: [0.1, 0.0, 0.0],
            },
        }))
        .unwrap();
    vec![
        DriverMessage::Welcome {
            protocol: PROTOCOL_NAME.into(),
            version: PROTOCOL_VERSION,
            joint_names: goal().trajectory.joint_names,
            heartbeat_period: Duration {
                sec: 0,
                nanosec: 100_000_000,
            },
            wismo_jaw_joints: vec!["jaw_left_joint".into(), "jaw_right_joint".into()],
        },
        DriverMessage::VersionMismatch {
            supported: vec![2],
            reason: "this driver speaks version 2".into(),
        },
        DriverMessage::GoalAccepted { goal_id: 7 },
        DriverMessage::GoalRejected {
            goal_id: 7,
            error_code: ErrorCode::InvalidJoints.code(),
            error_string: "no joint `elbow`".into(),
        },
        DriverMessage::FollowJointTrajectoryFeedback {
            goal_id: 7,
            header: header.clone(),
            joint_names: goal().trajectory.joint_names,
            desired: point(0.5),
            actual: point(0.49),
            error: point(-0.01),
        },
        DriverMessage::FollowJointTrajectoryResult {
            goal_id: 7,
            error_code,
            error_string,
            wismo_guard_stop,
        },
        DriverMessage::GripperCommandResult {
            goal_id: 8,
            position: 0.04,
            effort: 30.0,
            stalled: true,
            reached_goal: false,
        },
        joint_state_message(&JointState {
            time_s: 12.345,
            names: goal().trajectory.joint_names,
            positions_rad: vec![0.1; 6],
            velocities_rad_s: vec![0.0; 6],
        })
        .unwrap(),
        DriverMessage::WrenchStamped {
            header,
            wrench: wrench_msg(&Wrench {
                force_n: [1.0, -2.0, 3.0],
                torque_nm: [0.0, 0.5, 0.0],
            }),
        },
        DriverMessage::WismoDetectedBoxes {
            header: Header {
                stamp: Duration {
                    sec: 12,
                    nanosec: 340_000_000,
                },
                frame_id: "base_link".into(),
            },
            boxes: vec![DetectedBoxMsg {
                id: "box_1".into(),
                centre_m: [0.9, 0.1, 0.8],
                half_extents_m: [0.05, 0.05, 0.05],
            }],
        },
        DriverMessage::Heartbeat { seq: 4 },
        DriverMessage::Error {
            message: "expected value at line 1 column 1".into(),
        },
    ]
}

#[test]
fn every_message_survives_json_both_ways() {
    for m in client_examples() {
        let text = serde_json::to_string(&m).unwrap();
        assert_eq!(parse_client_message(&text).unwrap(), m, "{text}");
    }
    for m in driver_examples() {
        let text = serde_json::to_string(&m).unwrap();
        assert_eq!(parse_driver_message(&text).unwrap(), m, "{text}");
    }
}

#[test]
fn the_goal_carries_ros_2s_field_names_and_the_guard_as_an_extension() {
    let text = serde_json::to_string(&goal_message(7, &goal()).unwrap()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["type"], "follow_joint_trajectory_goal");
    let g = &v["goal"];
    assert_eq!(g["trajectory"]["joint_names"][0], "joint_1");
    let p = &g["trajectory"]["points"][3];
    assert_eq!(p["time_from_start"]["sec"], 1);
    assert_eq!(p["time_from_start"]["nanosec"], 280_000_000);
    assert!(p["positions"].is_array() && p["velocities"].is_array());
    assert!(p["accelerations"].is_array());
    assert_eq!(g["path_tolerance"][0]["name"], "joint_2");
    assert_eq!(g["path_tolerance"][0]["position"], 0.05);
    assert_eq!(g["goal_time_tolerance"]["nanosec"], 500_000_000);
    assert_eq!(g["wismo_force_guard"]["max_force"], 10.0);
    assert_eq!(g["wismo_force_guard"]["max_torque"], 2.5);
    // Without a guard the extension is absent, so a plain FollowJointTrajectory goal.
    let mut plain = goal();
    plain.guard = None;
    let text = serde_json::to_string(&goal_message(1, &plain).unwrap()).unwrap();
    assert!(!text.contains("wismo_force_guard"), "{text}");
}

#[test]
fn controller_values_convert_without_loss() {
    let g = goal();
    let ClientMessage::FollowJointTrajectoryGoal { goal_id, goal: msg } =
        parse_client_message(&serde_json::to_string(&goal_message(9, &g).unwrap()).unwrap())
            .unwrap()
    else {
        panic!("not a goal")
    };
    assert_eq!(goal_id, 9);
    let back = trajectory_goal(&msg).unwrap();
    assert_eq!(back.trajectory.joint_names, g.trajectory.joint_names);
    assert_eq!(back.tolerances, g.tolerances);
    assert_eq!(back.guard, g.guard);
    for (a, b) in back.trajectory.points.iter().zip(&g.trajectory.points) {
        assert_eq!(a.positions_rad, b.positions_rad);
        assert_eq!(a.velocities_rad_s, b.velocities_rad_s);
        assert_eq!(a.accelerations_rad_s2, b.accelerations_rad_s2);
        assert!((a.time_from_start_s - b.time_from_start_s).abs() < 1e-9);
    }
    let w = Wrench {
        force_n: [1.0, 2.0, 3.0],
        torque_nm: [-0.5, 0.0, 0.25],
    };
    assert_eq!(wrench(&wrench_msg(&w)), w);
    let s = JointState {
        time_s: 3.5,
        names: vec!["a".into()],
        positions_rad: vec![0.5],
        velocities_rad_s: vec![-1.0],
    };
    assert_eq!(
        joint_state(&joint_state_message(&s).unwrap())
            .unwrap()
            .unwrap(),
        s
    );
    for status in [
        GoalStatus::Succeeded,
        GoalStatus::Aborted {
            code: ErrorCode::PathToleranceViolated,
            reason: "joint_2 lags".into(),
        },
        GoalStatus::GuardStopped(GuardStop {
            time_s: 2.5,
            positions_rad: vec![0.25; 6],
            wrench: w,
        }),
    ] {
        let (code, words, stop) = result_fields(&status).unwrap();
        assert_eq!(result_status(code, &words, stop.as_ref()).unwrap(), status);
    }
}

#[test]
fn times_follow_ros_durations() {
    assert_eq!(
        duration_from_secs(1.5).unwrap(),
        Duration {
            sec: 1,
            nanosec: 500_000_000
        }
    );
    // ROS keeps nanosec positive: −0.25 s is −1 s + 0.75 s.
    assert_eq!(
        duration_from_secs(-0.25).unwrap(),
        Duration {
            sec: -1,
            nanosec: 750_000_000
        }
    );
    for t in [0.0, 0.01, 12.345, 1e5 + 1e-9] {
        let back = secs_from_duration(duration_from_secs(t).unwrap()).unwrap();
        assert!((back - t).abs() < 1e-9, "{t} → {back}");
    }
    assert!(matches!(
        duration_from_secs(f64::NAN),
        Err(ProtocolError::BadTime(_))
    ));
    assert!(matches!(
        duration_from_secs(3e9),
        Err(ProtocolError::BadTime(_))
    ));
    assert!(matches!(
        secs_from_duration(Duration {
            sec: 0,
            nanosec: 1_000_000_000
        }),
        Err(ProtocolError::BadTime(_))
    ));
    assert_eq!(
        result_status(-9, "", None),
        Err(ProtocolError::UnknownErrorCode(-9))
    );
}

#[test]
fn malformed_messages_are_errors_that_say_why() {
    let check = |text: &str, words: &str| {
        let e = parse_driver_message(text).unwrap_err();
        assert!(matches!(e, ProtocolError::Malformed(_)), "{e:?}");
        assert!(e.to_string().contains(words), "{text}: {e}");
    };
    check("{", "EOF");
    check(r#"{"type":"teleport"}"#, "unknown variant `teleport`");
    check(r#"{"type":"goal_accepted"}"#, "missing field `goal_id`");
    check(r#"{"type":"goal_accepted","goal_id":"7"}"#, "invalid type");
    check(
        r#"{"type":"heartbeat","seq":1,"extra":true}"#,
        "unknown field `extra`",
    );
    check(
        r#"{"type":"wrench_stamped","header":{"stamp":{"sec":0,"nanosec":0},"frame_id":""},"wrench":{"force":{"x":0,"y":0},"torque":{"x":0,"y":0,"z":0}}}"#,
        "missing field `z`",
    );
    // Our side's messages are read as strictly (by a driver, or a test peer).
    assert!(parse_client_message(r#"{"type":"stop","now":true}"#).is_err());
}

#[test]
fn every_json_example_in_protocol_md_is_a_message() {
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../PROTOCOL.md"),
    )
    .unwrap();
    let mut blocks = 0;
    let mut rest = doc.as_str();
    while let Some(start) = rest.find("```json\n") {
        let body = &rest[start + 8..];
        let end = body.find("```").expect("a closed code block");
        let text = &body[..end];
        let read = parse_client_message(text)
            .map(|_| ())
            .or_else(|_| parse_driver_message(text).map(|_| ()));
        assert!(read.is_ok(), "not a message of the protocol: {text}");
        blocks += 1;
        rest = &body[end..];
    }
    assert!(blocks >= 12, "PROTOCOL.md shows {blocks} messages");
}

#[test]
fn a_perception_scan_reads_as_boxes_in_the_base_frame_and_bad_boxes_are_refused() {
    let text = r#"{"type":"wismo_detected_boxes",
        "header":{"stamp":{"sec":2,"nanosec":500000000},"frame_id":"base_link"},
        "boxes":[{"id":"b","centre_m":[1.0,0.0,0.8],"half_extents_m":[0.1,0.2,0.05]},
                 {"id":"a","centre_m":[0.7,0.3,0.9],"half_extents_m":[0,0,0]}]}"#;
    let m = parse_driver_message(text).unwrap();
    let scan = detected_boxes(&m).unwrap().unwrap();
    assert_eq!(scan.time_s, 2.5);
    let ids: Vec<&str> = scan.boxes.iter().map(|(id, _)| id.as_str()).collect();
    assert_eq!(ids, ["a", "b"], "sorted by id");
    let b = scan.boxes[1].1;
    assert!((b.min_m - wismo_robot::Point3::new(0.9, -0.2, 0.75)).norm() < 1e-12);
    assert!((b.max_m - wismo_robot::Point3::new(1.1, 0.2, 0.85)).norm() < 1e-12);
    assert!(detected_boxes(&DriverMessage::Heartbeat { seq: 1 }).is_none());
    // Malformed: the link's protocol error.
    for (bad, words) in [
        (
            r#"{"type":"wismo_detected_boxes","header":{"stamp":{"sec":0,"nanosec":0},"frame_id":""},"boxes":[{"id":"a","centre_m":[0,0],"half_extents_m":[0,0,0]}]}"#,
            "invalid length",
        ),
        (
            r#"{"type":"wismo_detected_boxes","header":{"stamp":{"sec":0,"nanosec":0},"frame_id":""},"boxes":[{"id":"a","centre":[0,0,0],"half_extents_m":[0,0,0]}]}"#,
            "unknown field `centre`",
        ),
        (
            r#"{"type":"wismo_detected_boxes","header":{"stamp":{"sec":0,"nanosec":0},"frame_id":""}}"#,
            "missing field `boxes`",
        ),
    ] {
        let e = parse_driver_message(bad).unwrap_err();
        assert!(matches!(e, ProtocolError::Malformed(_)), "{e:?}");
        assert!(e.to_string().contains(words), "{bad}: {e}");
    }
    // Readable but not boxes: refused with the reason.
    let scan_of = |boxes: Vec<DetectedBoxMsg>| {
        detected_boxes(&DriverMessage::WismoDetectedBoxes {
            header: Header::default(),
            boxes,
        })
        .unwrap()
    };
    let b = |id: &str, h: f64| DetectedBoxMsg {
        id: id.into(),
        centre_m: [1.0, 0.0, 0.8],
        half_extents_m: [h, 0.1, 0.1],
    };
    let e = scan_of(vec![b("a", -0.1)]).unwrap_err();
    assert!(matches!(e, ProtocolError::BadDetection(_)), "{e:?}");
    let e = scan_of(vec![b("a", f64::NAN)]).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    let e = scan_of(vec![b("a", 0.1), b("a", 0.2)]).unwrap_err();
    assert!(e.to_string().contains("`a` twice"), "{e}");
    assert_eq!(scan_of(vec![]).unwrap().boxes, vec![]);
}
