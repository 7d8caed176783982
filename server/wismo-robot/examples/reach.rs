//! Which handling positions of a world a robot reaches: `reach WORLD.json`.

fn main() {
    for arg in std::env::args().skip(1) {
        let w = match wismo_robot::World::load(std::path::Path::new(&arg)) {
            Ok(w) => w,
            Err(e) => {
                println!("{e}");
                continue;
            }
        };
        let robot = w.robot();
        for o in w.objects() {
            for (pos, spec) in w.positions_of(&o.name) {
                if spec.kind == wismo_robot::PositionKind::ToolCorrection {
                    continue;
                }
                let Ok(tool) = w.resolve(&o.name, &pos) else {
                    continue;
                };
                let wrist = robot.wrist_for_tool(&tool);
                let r = wrist.x.hypot(wrist.y);
                let ok: Vec<String> = w
                    .branches()
                    .iter()
                    .map(|b| match robot.ik_wrist(&wrist, *b) {
                        Ok(_) => format!("{b}: ok"),
                        Err(e) => format!("{b}: {e}"),
                    })
                    .collect();
                println!(
                    "{}.{pos} r={r:.3} z={:.3}: {}",
                    o.name,
                    wrist.z,
                    ok.join("; ")
                );
            }
        }
    }
}
