//! Joints for a hand-down wrist position (to write a world's home pose):
//! `hand_down_joints URDF X Y Z [BRANCH]`.

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 5 {
        eprintln!("usage: hand_down_joints URDF X Y Z [BRANCH]");
        return;
    }
    let robot = match wismo_robot::Robot::from_urdf_file(std::path::Path::new(&a[1])) {
        Ok(r) => r,
        Err(e) => return eprintln!("{e}"),
    };
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    let p = wismo_robot::Point3::new(num(&a[2]), num(&a[3]), num(&a[4]));
    let branch = a
        .get(5)
        .and_then(|n| wismo_robot::KinematicState::from_name(n))
        .unwrap_or_default();
    match robot.ik_wrist(&p, branch) {
        Ok(q) => println!(
            "[{}] self-collision: {:?}",
            q.iter()
                .map(|v| format!("{v:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
            robot.self_collision(&q, 0.0)
        ),
        Err(e) => println!("{e}"),
    }
}
