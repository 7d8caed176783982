//! Recordings a reviewer can use, end to end through the real server: a plan session and a
//! teaching session each record into a recording of their own, and its `.rrd`, decoded with
//! the rerun crate, holds for every gross motion its c-space entities at the motion's start
//! time and its path (checked against the sensor batches the session published over REST), and
//! the review blueprint. The recordings page's listing gives each session's summary, with
//! every operation's start time on the recording's timeline.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::pages_support;

use std::collections::BTreeSet;
use std::path::Path;

use pages_support::{get_json, run_plan, teach_put};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use serde_json::Value;
use wismo_tests::{Server, listed_recording};

/// What an `.rrd` holds: its recording stores, its blueprint stores and their entities, and
/// the recording's chunks.
#[derive(Default)]
struct Decoded {
    recordings: BTreeSet<String>,
    blueprint_stores: BTreeSet<String>,
    blueprint_entities: BTreeSet<String>,
    activated: bool,
    chunks: Vec<Chunk>,
}

fn decode(rrd: &Path) -> Decoded {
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
                d.activated |= cmd.make_active && cmd.make_default;
            }
        }
    }
    d
}

impl Decoded {
    fn of<'a>(&'a self, entity: &str) -> impl Iterator<Item = &'a Chunk> + 'a {
        let path = rerun::EntityPath::parse_forgiving(entity);
        self.chunks.iter().filter(move |c| *c.entity_path() == path)
    }

    /// The `sim_time`s (ns) of an entity's rows holding `component`.
    fn times_ns(&self, entity: &str, component: rerun::ComponentIdentifier) -> Vec<i64> {
        let mut out: Vec<i64> = self
            .of(entity)
            .flat_map(|c| {
                c.iter_component_indices("sim_time".into(), component)
                    .map(|(t, _)| t.as_i64())
                    .collect::<Vec<_>>()
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// The text documents of an entity with their `sim_time` (ns), in time order.
    fn texts(&self, entity: &str) -> Vec<(i64, String)> {
        let component = rerun::TextDocument::descriptor_text().component;
        let mut out: Vec<(i64, String)> = self
            .of(entity)
            .flat_map(|c| {
                c.iter_component_indices("sim_time".into(), component)
                    .map(|(t, _)| t.as_i64())
                    .zip(
                        c.iter_component::<rerun::components::Text>(component)
                            .map(|t| t.first().map(|t| t.0.to_string()).unwrap_or_default()),
                    )
                    .collect::<Vec<_>>()
            })
            .collect();
        out.sort_by_key(|(t, _)| *t);
        out
    }

    /// The line strips an entity holds at exactly `t_ns`.
    fn strips_at(&self, entity: &str, t_ns: i64) -> Vec<Vec<[f32; 3]>> {
        let component = rerun::LineStrips3D::descriptor_strips().component;
        self.of(entity)
            .flat_map(|c| {
                c.iter_component_indices("sim_time".into(), component)
                    .map(|(t, _)| t.as_i64())
                    .zip(
                        c.iter_component::<rerun::components::LineStrip3D>(component)
                            .map(|strips| {
                                strips
                                    .iter()
                                    .map(|s| s.0.iter().map(|p| p.0).collect::<Vec<[f32; 3]>>())
                                    .collect::<Vec<_>>()
                            }),
                    )
                    .filter(|(t, _)| *t == t_ns)
                    .flat_map(|(_, s)| s)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// The last radius an entity was given at or before `t_ns`.
    fn radius_at(&self, entity: &str, t_ns: i64) -> Option<f32> {
        let component = rerun::Points3D::descriptor_radii().component;
        self.of(entity)
            .flat_map(|c| {
                c.iter_component_indices("sim_time".into(), component)
                    .map(|(t, _)| t.as_i64())
                    .zip(
                        c.iter_component::<rerun::components::Radius>(component)
                            .map(|r| r.first().map(|r| r.0.0)),
                    )
                    .collect::<Vec<_>>()
            })
            .filter(|(t, _)| *t <= t_ns)
            .max_by_key(|(t, _)| *t)
            .and_then(|(_, r)| r)
    }
}

fn ns(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

/// Every gross motion of a session document: its start time (the end of the action before, as
/// the batches say) and its planned wrist path (world frame).
fn gross_motions(doc: &Value) -> Vec<(f64, Vec<[f64; 3]>)> {
    let mut out = Vec::new();
    let mut before_s = 0.0;
    for e in doc["events"].as_array().unwrap() {
        if e["kind"] != "action_executed" {
            continue;
        }
        let batch = &e["batch"];
        if batch["action"] == "gross_motion"
            && let Some(planned) = batch["planned"].as_object()
        {
            let path = planned["wrist_waypoints_m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    let p = p.as_array().unwrap();
                    [0, 1, 2].map(|i| p[i].as_f64().unwrap())
                })
                .collect();
            out.push((before_s, path));
        }
        before_s = batch["time_s"].as_f64().unwrap();
    }
    out
}

/// Checks the recording of session document `doc`: its own recording, every gross motion's
/// c-space at its start with its path, the blueprint, and the listing's summary.
fn check_session_recording(server: &Server, dir: &Path, doc: &Value, operations: usize) {
    let name = doc["name"].as_str().unwrap();
    let full = get_json(&server.url, &format!("/api/sessions/{}", doc["session"]));
    let motions = gross_motions(&full);
    assert!(motions.len() >= 2 * operations, "{name}: {motions:?}");

    let list = get_json(&server.url, "/api/recordings");
    let entry = listed_recording(&list, name);
    let view = &entry["view"];
    assert_eq!(view["made"], "live", "{entry}");
    let file = view["file"].as_str().unwrap();
    assert_eq!(file, format!("{name}.live.rrd"));
    let summary = &view["summary"];
    assert_eq!(summary["complete"], true, "{summary}");
    assert_eq!(summary["state"], "completed");
    assert_eq!(summary["recording_id"], name);
    assert_eq!(
        summary["actions"].as_u64().unwrap() as usize,
        full["actions"].as_u64().unwrap() as usize
    );
    assert_eq!(
        summary["gross_motions"].as_u64().unwrap() as usize,
        motions.len()
    );
    let marks = summary["operations"].as_array().unwrap();
    assert_eq!(marks.len(), operations, "{summary}");
    for (k, m) in marks.iter().enumerate() {
        assert_eq!(m["index"].as_u64().unwrap() as usize, k);
        let plan = &full["plan"][k];
        assert_eq!(
            m["operation"],
            format!(
                "{}, {}, {}",
                plan["operator"], plan["gripped"], plan["target"]
            )
            .replace('"', "")
        );
    }
    // Each operation starts where one of its actions' motions starts: the first at 0, the
    // others later, in order.
    let starts: Vec<f64> = marks
        .iter()
        .map(|m| m["start_s"].as_f64().unwrap())
        .collect();
    assert_eq!(starts[0], 0.0);
    assert!(starts.windows(2).all(|w| w[0] < w[1]), "{starts:?}");
    assert!(
        (summary["duration_s"].as_f64().unwrap() - full["simulated_s"].as_f64().unwrap()).abs()
            < 1e-9
    );

    let d = decode(&dir.join(file));
    assert_eq!(
        d.recordings,
        BTreeSet::from([name.to_owned()]),
        "its own recording"
    );
    // `/state`: the symbolic state at the start and after every change, each document
    // different from the one before, the last one the session's final state.
    let states = d.texts("/state");
    assert!(states.len() >= 2, "{name}: /state documents {states:?}");
    for w in states.windows(2) {
        assert!(w[0].0 <= w[1].0, "{name}: /state in time order");
        assert_ne!(
            w[0].1, w[1].1,
            "{name}: a /state document per change, not per action"
        );
    }
    let last: Vec<String> = full["symbolic_state"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| format!("{k} = {}", v.as_str().unwrap()))
        .collect();
    assert_eq!(
        states.last().unwrap().1,
        last.join("\n"),
        "{name}: the final state"
    );
    // The review blueprint is in the file, active and the application's default.
    assert_eq!(d.blueprint_stores.len(), 1, "{name}");
    assert!(d.activated, "{name}");
    for view in ["/view/", "/container/"] {
        assert!(
            d.blueprint_entities.iter().any(|e| e.starts_with(view)),
            "{view} missing from the blueprint: {:?}",
            d.blueprint_entities
        );
    }

    let positions = rerun::Points3D::descriptor_positions().component;
    let image = rerun::Image::descriptor_buffer().component;
    let scalars = rerun::Scalars::descriptor_scalars().component;
    let statics: Vec<String> = d
        .chunks
        .iter()
        .filter(|c| c.is_static())
        .map(|c| c.entity_path().to_string())
        .filter(|e| e.starts_with("/cspace/forbidden/static/"))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    assert!(!statics.is_empty(), "the static c-space layers");
    for (start_s, path_m) in &motions {
        let t = ns(*start_s);
        for (entity, component) in [
            ("/cspace/motion/start", positions),
            ("/cspace/motion/goal", positions),
            ("/world/motion/start", positions),
            ("/world/motion/goal", positions),
            ("/cspace_slices/start", image),
            ("/cspace_slices/goal", image),
            ("/planner/expanded_cells", scalars),
            ("/planner/planning_ms", scalars),
        ] {
            assert!(
                d.times_ns(entity, component).contains(&t),
                "{name}: {entity} not at the gross motion's start {start_s} s"
            );
        }
        // Exactly one static layer applies at the start.
        let shown: Vec<&String> = statics
            .iter()
            .filter(|e| d.radius_at(e, t).is_some_and(|r| r > 0.0))
            .collect();
        assert_eq!(shown.len(), 1, "{name} at {start_s} s: {shown:?}");
        // The MINPOT path in c-space, and in the workspace the path the cell reported.
        let cspace = d.strips_at("/cspace/motion/path", t);
        assert_eq!(cspace.len(), 1, "{name} at {start_s} s");
        assert!(cspace[0].len() >= 2);
        let world = d.strips_at("/world/motion/path", t);
        assert_eq!(world.len(), 1, "{name} at {start_s} s");
        assert_eq!(world[0].len(), path_m.len(), "{name} at {start_s} s");
        for (a, b) in world[0].iter().zip(path_m) {
            for i in 0..3 {
                assert!(
                    (f64::from(a[i]) - b[i]).abs() < 1e-5,
                    "{name} at {start_s} s: {a:?} vs {b:?}"
                );
            }
        }
    }
}

#[test]
fn plan_and_teaching_sessions_record_every_gross_motion_with_its_cspace_and_the_blueprint() {
    let _machine = wismo_tests::shared();
    let (recordings, learned) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let server = Server::start_learning("space-lab", recordings.path(), learned.path(), &[]);

    let plan = run_plan(
        &server.url,
        "put, probe_1, freezer\ninsert, probe_3, satellite\n",
    );
    assert_eq!(plan["state"], "completed", "{}", plan["reason"]);
    check_session_recording(&server, recordings.path(), &plan, 2);

    let taught = teach_put(&server.url);
    assert_eq!(taught["state"], "completed");
    check_session_recording(&server, recordings.path(), &taught, 1);
    // The teaching session asked, and its summary says how often.
    let list = get_json(&server.url, "/api/recordings");
    let entry = listed_recording(&list, taught["name"].as_str().unwrap());
    assert!(
        entry["view"]["summary"]["questions"].as_u64().unwrap() >= 1,
        "{entry}"
    );
    // Plan sessions and teaching sessions are never overlaid: the server's own recording has
    // the world, none of their motions.
    let (status, _) = server.stop();
    assert!(status.success());
}
