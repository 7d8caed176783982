//! Shared fixtures: the real MANUTEC r3, a coarse OCMEM table, a synthetic session shaped like
//! `stow-all` (per operation: a gross motion planned by MINPOT, fine motions, grasp or release),
//! and an `.rrd` reader.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)] // Tests: fail loudly.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::{Arc, OnceLock};

use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use wismo_cspace::{
    ArmModel, BoxObstacle, CCell, CSpaceMap, GridView, OcmemTable, Planner, smooth_path,
};
use wismo_robot::{Collider, Iso3, Joints, Robot, Shape, Vec3};
use wismo_viz::{
    CSpaceKind, CSpaceViz, GrossMotion, ObjectScene, SessionStep, SessionViz, VizCommand,
    WorldScene,
};

pub fn robot() -> Arc<Robot> {
    static R: OnceLock<Arc<Robot>> = OnceLock::new();
    R.get_or_init(|| {
        let urdf =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/robots/manutec_r3.urdf");
        Arc::new(Robot::from_urdf_file(&urdf).unwrap())
    })
    .clone()
}

pub fn scene() -> WorldScene {
    WorldScene {
        name: "test".to_owned(),
        robot: robot(),
        objects: vec![ObjectScene {
            name: "box_1".to_owned(),
            class: "container".to_owned(),
            world_from_object: Iso3::translation(1.0, 0.0, 0.1),
            shapes: vec![Collider {
                shape: Shape::Box {
                    half_extents_m: Vec3::new(0.1, 0.1, 0.1),
                },
                link_from_shape: Iso3::identity(),
            }],
            mesh: None,
        }],
        floor_half_extents_m: [2.0, 2.0],
    }
}

/// A coarse table (10 cm × 10 cm × 4°), built once per test binary.
pub fn table() -> Arc<OcmemTable> {
    static T: OnceLock<Arc<OcmemTable>> = OnceLock::new();
    T.get_or_init(|| {
        let arm = ArmModel::from_robot(&robot(), None).unwrap();
        let spec = arm.default_grid(0.1, 0.1, 90);
        Arc::new(OcmemTable::build(&arm, spec, 0.02, false))
    })
    .clone()
}

/// What the synthetic session sent.
#[derive(Debug, Default)]
pub struct Sent {
    /// Whether arm states are sent at the simulated rate (10 ms wall time per 10 ms step), as
    /// a paced cell does, or as fast as possible.
    pub paced: bool,
    /// Every arm state: time, joints, gripper opening.
    pub arm: Vec<(f64, Joints, f64)>,
    /// Every gross motion (and replan).
    pub motions: Vec<SentMotion>,
    /// Every sensor step: time, force z.
    pub force_z: Vec<(f64, f64)>,
    /// Simulated duration, seconds.
    pub duration_s: f64,
}

/// One gross motion (or replan) as sent.
#[derive(Debug)]
pub struct SentMotion {
    /// Start time, seconds.
    pub t_s: f64,
    /// Motion or replan.
    pub kind: CSpaceKind,
    /// The c-space path.
    pub path_cspace: Vec<[f32; 3]>,
    /// The workspace path.
    pub path_world: Vec<[f32; 3]>,
    /// The obstacles in the map.
    pub obstacles: Vec<String>,
}

/// A free cell near (r, z) in sector `phi`.
fn free_near(map: &CSpaceMap, r: u16, z: u16, phi: u16) -> CCell {
    let spec = *map.spec();
    for dr in 0..spec.n_r {
        for dz in 0..spec.n_z {
            for (rr, zz) in [
                (r.saturating_add(dr), z.saturating_add(dz)),
                (r.saturating_sub(dr), z.saturating_sub(dz)),
            ] {
                let c = CCell {
                    r: rr.min(spec.n_r - 1),
                    phi,
                    z: zz.min(spec.n_z - 1),
                };
                if map.is_free(c) {
                    return c;
                }
            }
        }
    }
    panic!("no free cell in sector {phi}");
}

/// Logs `samples` arm states at 100 Hz from `t0`, joints moving smoothly from `from` to `to`.
fn move_arm(
    viz: &SessionViz,
    sent: &mut Sent,
    t0: f64,
    duration_s: f64,
    from: Joints,
    to: Joints,
    gripper_m: f64,
) -> f64 {
    let steps = (duration_s / 0.01).round() as usize;
    for k in 1..=steps {
        let s = k as f64 / steps as f64;
        // A smooth (cosine) profile, as a time-parameterised trajectory would give.
        let u = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
        let q: Joints = std::array::from_fn(|j| from[j] + u * (to[j] - from[j]));
        let t = t0 + k as f64 * 0.01;
        viz.send(VizCommand::LogArmState {
            sim_time_secs: t,
            joints: q,
            gripper_width_m: gripper_m,
        });
        sent.arm.push((t, q, gripper_m));
        if sent.paced {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
    t0 + steps as f64 * 0.01
}

#[allow(clippy::too_many_arguments)]
/// Plans MINPOT from sector `phi_a` to `phi_b` in `map` and logs it as a gross motion at `t`.
fn gross_motion(
    viz: &SessionViz,
    sent: &mut Sent,
    map: &CSpaceMap,
    planner: &mut Planner,
    (phi_a, phi_b): (u16, u16),
    t: f64,
    label: &str,
    replan: bool,
) {
    let spec = *map.spec();
    let start = free_near(map, spec.n_r / 2, spec.n_z / 2, phi_a);
    let goal = free_near(map, spec.n_r / 2, spec.n_z / 3, phi_b);
    let path = planner.minpot(map, start, goal).unwrap();
    let waypoints = smooth_path(map, &path.cells, spec.centre(start), spec.centre(goal));
    let v = CSpaceViz::gross_motion(GrossMotion {
        map,
        planner: &*planner,
        path: &path,
        waypoints: &waypoints,
        planning_s: 0.004,
        start_time_s: t,
        label,
        replan,
    });
    let m = v.motion.clone().unwrap();
    sent.motions.push(SentMotion {
        t_s: t,
        kind: v.kind,
        path_cspace: m.path_cspace,
        path_world: m.path_world,
        obstacles: v.obstacle_names().map(str::to_owned).collect(),
    });
    viz.send(VizCommand::LogCSpace(Arc::new(v)));
}

/// A session shaped like `stow-all`: `operations` times (gross motion, fine approach, grasp or
/// release, fine depart), with one replan after a radar report in the second operation.
pub fn record_stow_all(viz: &SessionViz, operations: usize, paced: bool) -> Sent {
    let robot = robot();
    let mut sent = Sent {
        paced,
        ..Sent::default()
    };
    let mut map = CSpaceMap::new(table(), Iso3::identity());
    let mut planner = Planner::new();
    let home = robot.home();
    let open_m = robot.gripper().max_width_m;
    let mut q = home;
    let mut t = 0.0;
    let mut gripper = open_m;
    for op in 0..operations {
        let phi_a = (op * 17 % 90) as u16;
        let phi_b = ((op * 17 + 35) % 90) as u16;
        let label = format!("operation {}: gross motion", op + 1);
        gross_motion(
            viz,
            &mut sent,
            &map,
            &mut planner,
            (phi_a, phi_b),
            t,
            &label,
            false,
        );
        let target: Joints = std::array::from_fn(|j| home[j] + 0.3 * ((op + j) as f64).sin());
        if op == 1 {
            // Halfway, the radar reports a box; the rest of the motion is replanned.
            let mid: Joints = std::array::from_fn(|j| 0.5 * (q[j] + target[j]));
            t = move_arm(viz, &mut sent, t, 1.5, q, mid, gripper);
            map.add_obstacle(
                "radar:box_1",
                BoxObstacle {
                    world_from_box: Iso3::translation(0.6, 0.3, 0.4),
                    half_extents_m: Vec3::new(0.15, 0.15, 0.15),
                },
            );
            viz.send(VizCommand::LogSessionStep(Box::new(SessionStep {
                sim_time_secs: t,
                log: vec!["radar: box_1 appeared".to_owned()],
                ..Default::default()
            })));
            gross_motion(
                viz,
                &mut sent,
                &map,
                &mut planner,
                (phi_a + 2, phi_b),
                t,
                "operation 2: replan",
                true,
            );
            t = move_arm(viz, &mut sent, t, 1.5, mid, target, gripper);
        } else {
            t = move_arm(viz, &mut sent, t, 3.0, q, target, gripper);
        }
        q = target;
        let down: Joints = std::array::from_fn(|j| q[j] + if j == 2 { 0.15 } else { 0.0 });
        t = move_arm(viz, &mut sent, t, 1.0, q, down, gripper);
        let grasp = op % 2 == 0;
        let next_gripper = if grasp { 0.03 } else { open_m };
        t = move_arm(viz, &mut sent, t, 0.5, down, down, next_gripper);
        gripper = next_gripper;
        let force_z = if grasp { -4.5 } else { -0.2 };
        viz.send(VizCommand::LogSessionStep(Box::new(SessionStep {
            sim_time_secs: t,
            objects: vec![(
                "box_1".to_owned(),
                Iso3::translation(1.0, 0.1 * op as f64, 0.1),
            )],
            wrench: Some(([0.1, -0.2, force_z], [0.01, 0.02, 0.0])),
            grip_force_n: Some(if grasp { 20.0 } else { 0.0 }),
            log: vec![
                format!("rule {} fired", if grasp { "grasp" } else { "release" }),
                format!("action {} → done", if grasp { "close" } else { "open" }),
            ],
            ..Default::default()
        })));
        sent.force_z.push((t, force_z));
        viz.send(VizCommand::LogSymbolicState {
            sim_time_secs: t,
            text: format!("(holding probe_{op} {grasp})\n(at gripper table)"),
        });
        t = move_arm(viz, &mut sent, t, 1.0, down, q, gripper);
    }
    sent.duration_s = t;
    sent
}

/// Everything decoded from an `.rrd`: messages by store, chunks of the recording stores.
#[derive(Default)]
pub struct Decoded {
    /// Recording ids of the recording (not blueprint) stores, with their names.
    pub recordings: BTreeSet<String>,
    /// Recording ids of the blueprint stores in the file.
    pub blueprint_stores: BTreeSet<String>,
    /// Activation commands (make_active, make_default).
    pub activations: Vec<(bool, bool)>,
    /// Entity paths of blueprint data.
    pub blueprint_entities: BTreeSet<String>,
    /// Chunks of the recording stores.
    pub chunks: Vec<Chunk>,
}

impl Decoded {
    /// Entity paths of all recording data.
    pub fn entities(&self) -> BTreeSet<String> {
        self.chunks
            .iter()
            .map(|c| c.entity_path().to_string())
            .collect()
    }

    /// The chunks of one entity.
    pub fn of<'a>(&'a self, entity: &'a str) -> impl Iterator<Item = &'a Chunk> + 'a {
        let path = rerun::EntityPath::parse_forgiving(entity);
        self.chunks.iter().filter(move |c| *c.entity_path() == path)
    }

    /// The chunks of one entity, by path.
    pub fn of_path<'a>(
        &'a self,
        path: &'a rerun::EntityPath,
    ) -> impl Iterator<Item = &'a Chunk> + 'a {
        self.chunks.iter().filter(move |c| c.entity_path() == path)
    }

    /// The `sim_time` values (nanoseconds) of an entity's rows holding `component`.
    pub fn times_ns(&self, entity: &str, component: rerun::ComponentIdentifier) -> Vec<i64> {
        self.times_ns_of(&rerun::EntityPath::parse_forgiving(entity), component)
    }

    /// The same, by path.
    pub fn times_ns_of(
        &self,
        entity: &rerun::EntityPath,
        component: rerun::ComponentIdentifier,
    ) -> Vec<i64> {
        let mut out: Vec<i64> = self
            .of_path(entity)
            .flat_map(|c| {
                c.iter_component_indices("sim_time".into(), component)
                    .map(|(t, _)| t.as_i64())
                    .collect::<Vec<_>>()
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Whether an entity has static data.
    pub fn has_static(&self, entity: &str) -> bool {
        self.of(entity).any(Chunk::is_static)
    }
}

pub fn decode(rrd: &Path) -> Decoded {
    let file = std::io::BufReader::new(std::fs::File::open(rrd).unwrap());
    let mut d = Decoded::default();
    for msg in DecoderApp::decode_lazy(file) {
        match msg.unwrap() {
            LogMsg::SetStoreInfo(info) => {
                let id = &info.info.store_id;
                if id.is_blueprint() {
                    d.blueprint_stores.insert(id.recording_id().to_string());
                } else {
                    d.recordings.insert(id.recording_id().to_string());
                }
            }
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
                if store.is_blueprint() {
                    d.blueprint_entities.insert(chunk.entity_path().to_string());
                } else {
                    d.chunks.push(chunk);
                }
            }
            LogMsg::BlueprintActivationCommand(cmd) => {
                d.activations.push((cmd.make_active, cmd.make_default));
            }
        }
    }
    d
}

/// Nanoseconds of a `sim_time` duration in seconds, as Rerun stores it.
pub fn ns(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

/// Chunks per entity.
pub fn chunks_per_entity(d: &Decoded) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for c in &d.chunks {
        *m.entry(c.entity_path().to_string()).or_insert(0) += 1;
    }
    m
}
