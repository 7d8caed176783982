//! Unit test: the levers bound how far every primitive moves.

use super::*;
use wismo_robot::Joints;

#[test]
fn levers_bound_the_motion_of_every_primitive() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../worlds/robots/manutec_r3.urdf");
    let robot = Robot::from_urdf_file(&path).unwrap();
    for width in [0.0, robot.gripper().max_width_m] {
        let rb = RobotBounds::new(&robot, width);
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let qa: Joints = std::array::from_fn(|_| (rnd() - 0.5) * 6.0);
            let qb: Joints = std::array::from_fn(|j| qa[j] + (rnd() - 0.5) * 0.4);
            let (pa, pb) = (robot.link_poses(&qa, width), robot.link_poses(&qb, width));
            for cb in &rb.colliders {
                let bound: f64 = (0..6).map(|j| (qb[j] - qa[j]).abs() * cb.lever_m[j]).sum();
                let shape = robot.links()[cb.link]
                    .colliders
                    .iter()
                    .find(|c| c.link_from_shape == cb.link_from_shape)
                    .unwrap()
                    .shape;
                for b in cover(&shape) {
                    for d in [-1.0, 1.0] {
                        // Points of the primitive: the inner balls lie inside it.
                        let p = b.centre + nalgebra::Vector3::new(d * b.inner_m, 0.0, 0.0);
                        let a = pa[cb.link] * cb.link_from_shape * p;
                        let b = pb[cb.link] * cb.link_from_shape * p;
                        assert!(
                            (a - b).norm() <= bound + 1e-9,
                            "link {}: moved {} > bound {bound}, levers {:?}",
                            robot.links()[cb.link].name,
                            (a - b).norm(),
                            cb.lever_m
                        );
                    }
                }
            }
        }
    }
}
