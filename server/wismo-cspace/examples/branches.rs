//! Which kinematic branches of a robot fit the c-space, and why not:
//! `cargo run -p wismo-cspace --example branches -- worlds/robots/puma_560.urdf`.

fn main() {
    for arg in std::env::args().skip(1) {
        let robot = match wismo_robot::Robot::from_urdf_file(std::path::Path::new(&arg)) {
            Ok(r) => r,
            Err(e) => {
                println!("{e}");
                continue;
            }
        };
        for b in wismo_robot::KinematicState::all() {
            match wismo_cspace::ArmModel::from_robot_branch(&robot, None, b) {
                Ok(arm) => {
                    let spec = arm.default_grid(0.1, 0.1, 90);
                    let t = wismo_cspace::OcmemTable::build(&arm, spec, 0.02, false);
                    let free = t.static_mask();
                    let n = spec.n_cells();
                    let forbidden = free.count();
                    println!(
                        "{} {b}: fits, {} of {n} cells free of the static mask",
                        robot.name(),
                        n - forbidden
                    );
                }
                Err(e) => println!("{} {b}: {e}", robot.name()),
            }
        }
    }
}
