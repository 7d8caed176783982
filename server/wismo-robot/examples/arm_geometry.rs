//! Prints the arm geometry derived from a URDF: `cargo run -p wismo-robot --example arm_geometry -- FILE`.

fn main() {
    for arg in std::env::args().skip(1) {
        match wismo_robot::Robot::from_urdf_file(std::path::Path::new(&arg)) {
            Ok(robot) => match robot.arm_geometry() {
                Some(g) => println!("{}: {g:#?}", robot.name()),
                None => println!(
                    "{}: no closed form: {}",
                    robot.name(),
                    robot.closed_form_refusal().unwrap_or("")
                ),
            },
            Err(e) => println!("{e}"),
        }
    }
}
