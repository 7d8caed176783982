//! Structured fuzzing of the world loader over mutants of the shipped world files
//! (`worlds/*/world.json`) and of the robot's URDF (`worlds/robots/manutec_r3.urdf`).
//!
//! World mutants change the JSON tree — keys deleted, duplicated or added, values of another
//! type, NaN-like strings, huge and out-of-range numbers, negative and zero sizes, unknown
//! classes, cycles in the class hierarchy, duplicate object names, references to unknown or
//! later objects, short and long vectors, deep nesting — and sometimes the text itself (byte
//! flips, cuts). URDF mutants change attribute values (NaN, inf, negative, huge, empty, junk),
//! delete, duplicate and swap elements and names, nest elements deeply and cut the text; they
//! are loaded through a world file that points at them. Every case checks:
//!
//! - loading never panics;
//! - a rejected file gives an error that names the file and, for each problem, a reason and a
//!   JSON path (or, for syntax errors, a line and column);
//! - an accepted world is sound: finite poses and positive finite sizes, every typed position
//!   resolves to a finite pose (or is a tool correction), inheritance terminates, and an
//!   accepted robot has finite link poses, limits and collision shapes.
//!
//! Deterministic: case `i` uses the seed `WISMO_FUZZ_SEED + i` (default seed 0). The input of
//! the running case is kept in the cargo temporary directory (`fuzz-world-current`,
//! `fuzz-urdf-current`, its case beside it), so that even an abort leaves it behind.
//! `WISMO_FUZZ_CASES=N` runs N cases per test instead of the default, which is sized so that
//! each test runs in well under a minute in a debug build on a 2-core machine.
//!
//! The URDF checks also cover what the loader must refuse before urdf-rs reads the text
//! (nesting, attributes per tag, size), and the accepted robot's link poses, limits and shapes.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Map, Value as Json};
use wismo_robot::{Geometry, PositionKind, Robot, World, WorldError};

const DEFAULT_WORLD_CASES: u64 = 4000;
const DEFAULT_URDF_CASES: u64 = 3000;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name} must be a number, not {v:?}")),
        Err(_) => default,
    }
}

/// Runs `cases` seeded cases of `case`, which hands its input to `keep` before loading it;
/// on a panic, fails with the case number and the seed that reproduce it.
fn run_cases(
    what: &str,
    default_cases: u64,
    mut case: impl FnMut(&mut ChaCha8Rng, &mut dyn FnMut(&str)) -> Outcome,
) -> Vec<Outcome> {
    let cases = env_u64("WISMO_FUZZ_CASES", default_cases);
    let seed = env_u64("WISMO_FUZZ_SEED", 0);
    let started = Instant::now();
    let mut outcomes = Vec::new();
    // A stack overflow aborts the process before any report: the input of the case that is
    // running is always on disk.
    let saved = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{what}-current"));
    for i in 0..cases {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(i));
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            case(&mut rng, &mut |text: &str| {
                std::fs::write(&saved, text).expect("write the current input");
                std::fs::write(
                    saved.with_extension("case"),
                    format!("seed {seed} case {i}\n"),
                )
                .expect("write the current case");
            })
        }));
        match outcome {
            Ok(outcome) => outcomes.push(outcome),
            Err(panic) => {
                let message = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                panic!(
                    "{what} case {i} (WISMO_FUZZ_SEED={seed}): {message}\ninput saved to {}",
                    saved.display()
                );
            }
        }
    }
    let accepted = outcomes.iter().filter(|o| **o == Outcome::Accepted).count();
    eprintln!(
        "fuzz {what}: {cases} cases in {:.1} s: {accepted} accepted, {} rejected",
        started.elapsed().as_secs_f64(),
        outcomes.len() - accepted
    );
    outcomes
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    Accepted,
    Rejected,
}

/// The error names the file, and each problem a reason and a JSON path or a line and column.
fn check_error(e: &WorldError, file: &Path) {
    assert_eq!(e.file, file, "{e}");
    assert!(!e.problems.is_empty(), "an error without problems");
    let text = e.to_string();
    assert!(text.starts_with(&file.display().to_string()), "{text}");
    for p in &e.problems {
        assert!(
            !p.reason.trim().is_empty(),
            "a problem without a reason: {text}"
        );
        let has_line = p.reason.contains(" line ") && p.reason.contains(" column ");
        assert!(
            !p.json_path.is_empty() || has_line,
            "a problem without a JSON path or a line: {text}"
        );
    }
}

/// What an accepted world promises.
fn check_world(w: &World) {
    for c in w.classes() {
        let chain = w.ancestors(&c.name);
        assert!(chain.len() <= w.classes().len(), "inheritance loops");
    }
    for o in w.objects() {
        let t = o.world_from_object.translation.vector;
        let r = o.world_from_object.rotation.coords;
        assert!(
            t.iter().chain(r.iter()).all(|x| x.is_finite()),
            "object `{}` has a non-finite pose {t:?}",
            o.name
        );
        assert!(o.mass_kg.is_finite() && o.mass_kg >= 0.0, "{}", o.name);
        match o.geometry {
            Some(Geometry::Box { size_m }) => {
                assert!(
                    size_m.iter().all(|s| s.is_finite() && *s > 0.0),
                    "{}",
                    o.name
                )
            }
            Some(Geometry::Cylinder { radius_m, height_m }) => assert!(
                radius_m.is_finite() && radius_m > 0.0 && height_m.is_finite() && height_m > 0.0,
                "{}",
                o.name
            ),
            None => {}
        }
        let _ = w.attributes_of(&o.name);
        for (name, spec) in w.positions_of(&o.name) {
            match w.resolve(&o.name, &name) {
                Ok(pose) => {
                    let t = pose.translation.vector;
                    assert!(
                        t.iter().all(|x| x.is_finite()),
                        "`{}.{name}` resolves to a non-finite pose {t:?}",
                        o.name
                    );
                }
                Err(e) => {
                    assert_eq!(
                        spec.kind,
                        PositionKind::ToolCorrection,
                        "`{}.{name}` does not resolve: {e}",
                        o.name
                    )
                }
            }
        }
        // A container's every place resolves, finite, with its pre-position where it has one.
        if let Some(c) = w.container(&o.name) {
            assert!(c.places() <= c.capacity, "{}", o.name);
            for slot in 0..c.places() {
                let positions = w.positions_of(&o.name);
                for name in ["place", "pre"] {
                    if positions
                        .get(name)
                        .is_none_or(|p| p.kind == PositionKind::ToolCorrection)
                    {
                        continue;
                    }
                    let pose = w
                        .resolve_slot(&o.name, name, slot)
                        .unwrap_or_else(|e| panic!("`{}` place {slot}: {e}", o.name));
                    assert!(
                        pose.translation.vector.iter().all(|x| x.is_finite()),
                        "`{}` place {slot}",
                        o.name
                    );
                }
            }
        }
    }
    if let Some(r) = w.radar() {
        let corners = r
            .region_min_m
            .coords
            .iter()
            .chain(r.region_max_m.coords.iter());
        assert!(corners.into_iter().all(|x| x.is_finite()), "radar region");
    }
    check_robot(w.robot());
}

/// What an accepted robot promises.
fn check_robot(robot: &Robot) {
    assert_eq!(robot.joints().len(), 6);
    for j in robot.joints() {
        assert!(
            j.lower_rad.is_finite() && j.upper_rad.is_finite() && j.lower_rad <= j.upper_rad,
            "joint `{}` limits {} .. {}",
            j.name,
            j.lower_rad,
            j.upper_rad
        );
        assert!(
            j.max_velocity_rad_s.is_finite() && j.max_velocity_rad_s > 0.0,
            "joint `{}` velocity {}",
            j.name,
            j.max_velocity_rad_s
        );
    }
    for link in robot.links() {
        for c in &link.colliders {
            assert!(c.shape.is_valid(), "link `{}`: {:?}", link.name, c.shape);
            assert!(
                c.shape.bounding_radius_m().is_finite(),
                "link `{}`: {:?}",
                link.name,
                c.shape
            );
        }
    }
    for q in [[0.0; 6], robot.home()] {
        for (link, pose) in robot.links().iter().zip(robot.link_poses(&q, 0.0)) {
            let t = pose.translation.vector;
            assert!(
                t.iter().all(|x| x.is_finite()),
                "link `{}` at {q:?}: {t:?}",
                link.name
            );
        }
        let _ = robot.self_collision(&q, 0.0);
        let wrist = robot.wrist_centre(&q);
        for state in wismo_robot::KinematicState::all() {
            let _ = robot.ik_wrist(&wrist, state);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// World files.

#[test]
fn mutated_world_files_never_panic_and_name_the_problem() {
    let root = repo_root();
    let names = World::list(&root.join("worlds"));
    assert!(names.len() >= 3, "the shipped worlds");
    let worlds: Vec<(PathBuf, Json)> = names
        .iter()
        .map(|n| {
            let file = root.join("worlds").join(n).join("world.json");
            let text = std::fs::read_to_string(&file).expect("world file");
            (
                file,
                serde_json::from_str(&text).expect("shipped world is JSON"),
            )
        })
        .collect();
    let outcomes = run_cases("world", DEFAULT_WORLD_CASES, |rng, keep| {
        let (file, tree) = worlds.choose(rng).expect("worlds");
        let mut tree = tree.clone();
        for _ in 0..rng.random_range(1..=3) {
            mutate_world(&mut tree, rng);
        }
        let mut text = String::new();
        write_json(&tree, &mut text, rng.random_bool(0.5));
        if rng.random_bool(0.15) {
            text = mutate_text(&text, rng);
        }
        keep(&text);
        match World::from_str(&text, file) {
            Ok(w) => {
                check_world(&w);
                Outcome::Accepted
            }
            Err(e) => {
                check_error(&e, file);
                Outcome::Rejected
            }
        }
    });
    // Light mutations (a renamed attribute, a moved object) keep a world loadable: both
    // outcomes must be common, or one half of the checks tests nothing.
    let accepted = outcomes.iter().filter(|o| **o == Outcome::Accepted).count();
    if outcomes.len() >= 500 {
        assert!(accepted * 20 >= outcomes.len(), "too few mutants load");
        assert!(accepted * 10 <= outcomes.len() * 9, "too few mutants fail");
    }
}

/// Markers in the mutated tree for what `serde_json::Value` cannot hold: a key written a
/// second time, and a value written as raw text (out-of-range numbers, bare `NaN`, deep
/// nesting).
const DUP: &str = "\u{1}dup\u{1}";
const RAW: &str = "\u{1}raw\u{1}";

/// Writes JSON, honouring the [`DUP`] and [`RAW`] markers.
fn write_json(v: &Json, out: &mut String, pretty: bool) {
    match v {
        Json::String(s) if s.starts_with(RAW) => out.push_str(&s[RAW.len()..]),
        Json::Array(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_json(item, out, pretty);
            }
            out.push(']');
        }
        Json::Object(map) => {
            out.push('{');
            for (i, (k, item)) in map.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                if pretty {
                    out.push('\n');
                }
                let k = k.strip_prefix(DUP).unwrap_or(k);
                out.push_str(&serde_json::to_string(k).expect("a string"));
                out.push(':');
                write_json(item, out, pretty);
            }
            out.push('}');
        }
        other => out.push_str(&serde_json::to_string(other).expect("a JSON value")),
    }
}

/// A path to a node of the tree: keys and indices from the root.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn all_paths(v: &Json, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(at.clone());
    match v {
        Json::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                at.push(Step::Index(i));
                all_paths(item, at, out);
                at.pop();
            }
        }
        Json::Object(map) => {
            for (k, item) in map {
                at.push(Step::Key(k.clone()));
                all_paths(item, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

/// The node at a path that exists (one from [`all_paths`] of the same tree).
fn node_mut<'a>(v: &'a mut Json, path: &[Step]) -> &'a mut Json {
    path.iter().fold(v, |v, step| match step {
        Step::Key(k) => &mut v[k.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

/// Sets the node at `path`, creating missing keys; does nothing where an earlier mutation
/// left a node of another kind on the way.
fn set(tree: &mut Json, path: &[Step], value: Json) {
    let mut at = tree;
    for step in path {
        if at.is_null() && matches!(step, Step::Key(_)) {
            *at = Json::Object(Map::new());
        }
        let next = match (at, step) {
            (Json::Object(m), Step::Key(k)) => m.entry(k.clone()).or_insert(Json::Null),
            (Json::Array(a), Step::Index(i)) => match a.get_mut(*i) {
                Some(x) => x,
                None => return,
            },
            _ => return,
        };
        at = next;
    }
    *at = value;
}

fn key(k: &str) -> Step {
    Step::Key(k.to_owned())
}

/// The names listed under `key` (`classes` or `objects`).
fn names(tree: &Json, list: &str) -> Vec<String> {
    tree[list]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|o| o["name"].as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default()
}

/// Numbers at and past the edges, spellings of non-finite numbers, and wrong types.
fn odd_value(rng: &mut ChaCha8Rng) -> Json {
    let raw = |s: &str| Json::String(format!("{RAW}{s}"));
    match rng.random_range(0..22) {
        0 => Json::String("NaN".into()),
        1 => Json::String("inf".into()),
        2 => Json::String("-Infinity".into()),
        3 => raw("NaN"),
        4 => raw("Infinity"),
        5 => raw("1e400"),
        6 => raw("-1e400"),
        7 => raw("18446744073709551616"),
        8 => raw("-0"),
        9 => Json::from(f64::MAX),
        10 => Json::from(-f64::MAX),
        11 => Json::from(1e300),
        12 => Json::from(-1.0),
        13 => Json::from(0.0),
        14 => Json::from(5e-324),
        15 => Json::from(u64::MAX),
        16 => Json::from(i64::MIN),
        17 => Json::Null,
        18 => Json::Bool(true),
        19 => Json::Array(vec![Json::from(1.0); rng.random_range(0..5)]),
        20 => Json::Object(Map::new()),
        _ => Json::String("🦀\u{0}é".into()),
    }
}

fn mutate_world(tree: &mut Json, rng: &mut ChaCha8Rng) {
    let mut paths = Vec::new();
    all_paths(tree, &mut Vec::new(), &mut paths);
    let path = paths.choose(rng).expect("the root at least").clone();
    let classes = names(tree, "classes");
    let objects = names(tree, "objects");
    let pick = |rng: &mut ChaCha8Rng, list: &[String]| {
        list.choose(rng)
            .cloned()
            .unwrap_or_else(|| "nothing".into())
    };
    match rng.random_range(0..16) {
        // Delete a key or an element.
        0 => {
            if let Some((last, parent)) = path.split_last() {
                match (node_mut(tree, parent), last) {
                    (Json::Object(m), Step::Key(k)) => {
                        m.remove(k);
                    }
                    (Json::Array(a), Step::Index(i)) => {
                        a.remove(*i);
                    }
                    _ => {}
                }
            }
        }
        // Write a key twice (the second with an odd value), or add an unknown key.
        1 => {
            if let Some((Step::Key(k), parent)) = path.split_last()
                && let Json::Object(m) = node_mut(tree, parent)
            {
                let twice = if rng.random_bool(0.5) {
                    m[k].clone()
                } else {
                    odd_value(rng)
                };
                m.insert(format!("{DUP}{k}"), twice);
            } else if let Json::Object(m) = node_mut(tree, &path) {
                m.insert("colour".into(), Json::String("red".into()));
            }
        }
        // A value of another type, an odd number, a NaN-like string.
        2..=4 => *node_mut(tree, &path) = odd_value(rng),
        // A number made negative, zero or tiny (sizes, masses, periods).
        5 => {
            let node = node_mut(tree, &path);
            if let Some(x) = node.as_f64() {
                *node = Json::from([-x, 0.0, -1e-300, x * 1e300][rng.random_range(0..4)]);
            }
        }
        // Another node in place of this one (an object where a class goes, and so on).
        6 => {
            let other = paths.choose(rng).expect("paths").clone();
            let copy = node_mut(tree, &other).clone();
            *node_mut(tree, &path) = copy;
        }
        // An unknown class, or a class name in a random place.
        7 => {
            let i = rng.random_range(0..objects.len().max(1));
            let class = [
                "nonexistent".to_string(),
                pick(rng, &classes),
                String::new(),
            ][rng.random_range(0..3)]
            .clone();
            let path = [key("objects"), Step::Index(i), key("class")];
            set(tree, &path, Json::String(class));
        }
        // A cycle in the class hierarchy: a class whose parent is itself or a descendant.
        8 => {
            let n = classes.len();
            if n > 0 {
                let i = rng.random_range(0..n);
                let j = rng.random_range(i..n);
                let path = [key("classes"), Step::Index(i), key("parent")];
                set(tree, &path, Json::String(classes[j].clone()));
            }
        }
        // Duplicate object names, or one of the reserved symbolic-state subjects.
        9 => {
            if !objects.is_empty() {
                let i = rng.random_range(0..objects.len());
                let name = [
                    "robot".to_string(),
                    "gripper".to_string(),
                    pick(rng, &objects),
                ][rng.random_range(0..3)]
                .clone();
                set(
                    tree,
                    &[key("objects"), Step::Index(i), key("name")],
                    Json::String(name),
                );
            }
        }
        // References to unknown objects, or to objects later in the file.
        10 => {
            let name = if rng.random_bool(0.5) {
                "nowhere".to_string()
            } else {
                pick(rng, &objects)
            };
            let i = rng.random_range(0..objects.len().max(1));
            let object = |field: &str| vec![key("objects"), Step::Index(i), key(field)];
            let (path, value) = match rng.random_range(0..5) {
                0 => (
                    object("placement"),
                    serde_json::json!({
                        "type": "part_of", "parent": name, "offset_m": [0.0, 0.0, 0.1]
                    }),
                ),
                1 => (
                    [object("positions"), vec![key("fuzz")]].concat(),
                    serde_json::json!({
                        "type": "relative", "object": name, "offset_m": [0.0, 0.0, 0.1]
                    }),
                ),
                2 => (
                    vec![key("initial_state"), key(&name)],
                    serde_json::json!({ "at": "home" }),
                ),
                3 => (vec![key("radar"), key("surveys")], Json::String(name)),
                _ => (
                    vec![
                        key("plans"),
                        Step::Index(0),
                        key("operations"),
                        Step::Index(0),
                    ],
                    serde_json::json!({
                        "operator": "put", "gripped": name, "target": pick(rng, &objects)
                    }),
                ),
            };
            set(tree, &path, value);
        }
        // Vectors of the wrong length.
        11 => {
            let node = node_mut(tree, &path);
            if let Json::Array(a) = node {
                if rng.random_bool(0.5) {
                    a.pop();
                } else {
                    a.push(Json::from(1.0));
                }
            }
        }
        // Deep nesting, within and far past the JSON reader's limit.
        12 => {
            let n = rng.random_range(1..3000);
            *node_mut(tree, &path) =
                Json::String(format!("{RAW}{}1{}", "[".repeat(n), "]".repeat(n)));
        }
        // Another position or placement type.
        13 => {
            let node = node_mut(tree, &path);
            if let Some(m) = node.as_object_mut()
                && m.contains_key("type")
            {
                let types = [
                    "object",
                    "world",
                    "relative",
                    "tool_correction",
                    "part_of",
                    "moon",
                ];
                m.insert(
                    "type".into(),
                    Json::String(types.choose(rng).unwrap().to_string()),
                );
            }
        }
        // A home pose out of the joint limits, or not finite.
        14 => {
            let j = rng.random_range(0..6);
            let value = [Json::from(7.0), Json::from(-100.0), odd_value(rng)]
                [rng.random_range(0..3)]
            .clone();
            let path = [key("robot"), key("home_joints_rad"), Step::Index(j)];
            set(tree, &path, value);
        }
        // A huge but finite coordinate, so that chained placements could overflow.
        _ => {
            let node = node_mut(tree, &path);
            if node.is_number() {
                *node = Json::from(1.5e308 * if rng.random_bool(0.5) { 1.0 } else { -1.0 });
            }
        }
    }
}

/// Text-level mutations: a flipped byte, a cut, a deleted span.
fn mutate_text(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut bytes = text.as_bytes().to_vec();
    if bytes.is_empty() {
        return String::new();
    }
    let at = rng.random_range(0..bytes.len());
    match rng.random_range(0..3) {
        0 => bytes[at] ^= 1 << rng.random_range(0..8),
        1 => bytes.truncate(at),
        _ => {
            let end = (at + rng.random_range(1..64)).min(bytes.len());
            bytes.drain(at..end);
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

// ---------------------------------------------------------------------------------------------
// The URDF, loaded through a world file that points at it.

#[test]
fn mutated_urdf_never_panics_and_names_the_file() {
    let root = repo_root();
    let urdf = std::fs::read_to_string(root.join("worlds/robots/manutec_r3.urdf")).expect("urdf");
    let limits = std::fs::read_to_string(root.join("worlds/robots/manutec_r3.joint_limits.json"))
        .expect("joint limits");
    let world = std::fs::read_to_string(root.join("worlds/space-lab/world.json")).expect("world");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-urdf");
    std::fs::create_dir_all(&dir).expect("temporary folder");
    let world = world.replace("../robots/manutec_r3.urdf", "robot.urdf");
    let world_file = dir.join("world.json");
    let urdf_file = dir.join("robot.urdf");
    std::fs::write(&world_file, &world).expect("write world");
    std::fs::write(dir.join("robot.joint_limits.json"), &limits).expect("write limits");
    // Rejections whose reason says where: a line, or the joint or link.
    let located = std::cell::Cell::new(0usize);
    let outcomes = run_cases("urdf", DEFAULT_URDF_CASES, |rng, keep| {
        let mut text = urdf.clone();
        for _ in 0..rng.random_range(1..=3) {
            text = mutate_urdf(&text, rng);
        }
        keep(&text);
        std::fs::write(&urdf_file, &text).expect("write urdf");
        match World::from_str(&world, &world_file) {
            Ok(w) => {
                check_world(&w);
                Outcome::Accepted
            }
            Err(e) => {
                check_error(&e, &world_file);
                // A URDF problem is reported at the world's `robot.urdf` and names the URDF
                // file; the only other problem a URDF change can cause is a home pose outside
                // the new limits.
                for p in &e.problems {
                    match p.json_path.as_str() {
                        "robot.urdf" => {
                            assert!(
                                p.reason.starts_with(&urdf_file.display().to_string()),
                                "{e}"
                            );
                            let r = p.reason.to_lowercase();
                            if ["line", "syntax: ", "joint `", "link `"]
                                .iter()
                                .any(|w| r.contains(w))
                            {
                                located.set(located.get() + 1);
                            }
                        }
                        "robot.home_joints_rad" => {}
                        other => panic!("a URDF mutant breaks `{other}`: {e}"),
                    }
                }
                Outcome::Rejected
            }
        }
    });
    let accepted = outcomes.iter().filter(|o| **o == Outcome::Accepted).count();
    eprintln!(
        "fuzz urdf: {} of {} rejections name a line, a joint or a link",
        located.get(),
        outcomes.len() - accepted
    );
    if outcomes.len() >= 500 {
        assert!(accepted * 20 >= outcomes.len(), "too few URDF mutants load");
        assert!(
            accepted * 10 <= outcomes.len() * 9,
            "too few URDF mutants fail"
        );
    }
}

/// Attribute values that are wrong in every way a number or a name can be.
const ODD_ATTRIBUTES: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "1e400",
    "-1e400",
    "1e308",
    "-1",
    "0",
    "-0",
    "",
    " ",
    "1 2",
    "1 2 3 4",
    "0 0 0",
    "a b c",
    "0x10",
    "1,5",
    "tool",
    "base_link",
    "link6",
    "continuous",
    "floating",
    "planar",
    "&amp;",
    "🦀",
    "\u{0}",
];

/// Replaces the value of the `n`-th `name="…"` attribute.
fn attribute_spans(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(eq) = text[from..].find("=\"") {
        let start = from + eq + 2;
        let Some(len) = text[start..].find('"') else {
            break;
        };
        out.push((start, start + len));
        from = start + len + 1;
    }
    out
}

fn mutate_urdf(text: &str, rng: &mut ChaCha8Rng) -> String {
    if text.is_empty() {
        return "<robot name=\"empty\"/>".to_string();
    }
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let spans = attribute_spans(text);
    let line = rng.random_range(0..lines.len());
    match rng.random_range(0..10) {
        // An odd attribute value, or the value of another attribute.
        0..=2 if !spans.is_empty() => {
            let (s, e) = *spans.choose(rng).expect("spans");
            let with = if rng.random_bool(0.7) {
                ODD_ATTRIBUTES.choose(rng).expect("values").to_string()
            } else {
                let (s2, e2) = *spans.choose(rng).expect("spans");
                text[s2..e2].to_string()
            };
            format!("{}{with}{}", &text[..s], &text[e..])
        }
        // One number of a vector made huge, negative or not a number.
        3 if !spans.is_empty() => {
            let (s, e) = *spans.choose(rng).expect("spans");
            let mut parts: Vec<String> = text[s..e].split(' ').map(str::to_owned).collect();
            let i = rng.random_range(0..parts.len());
            parts[i] = ["nan", "inf", "-1e300", "1e300", "-5"][rng.random_range(0..5)].into();
            format!("{}{}{}", &text[..s], parts.join(" "), &text[e..])
        }
        // Delete, duplicate or swap lines (elements, and so links and joints).
        4 => {
            let mut l = lines.clone();
            l.remove(line);
            l.concat()
        }
        5 => {
            let mut l = lines.clone();
            let n = rng.random_range(1..=8).min(lines.len() - line);
            let block: Vec<&str> = lines[line..line + n].to_vec();
            for (k, b) in block.into_iter().enumerate() {
                l.insert(line + n + k, b);
            }
            l.concat()
        }
        6 => {
            let mut l = lines.clone();
            l.swap(line, rng.random_range(0..lines.len()));
            l.concat()
        }
        // Deeply nested unknown elements, or an unknown element with junk.
        7 => {
            let n = rng.random_range(1..5000);
            let nested = format!("{}{}\n", "<x>".repeat(n), "</x>".repeat(n));
            let junk = [
                "<!-- unclosed",
                "<![CDATA[ ]]>",
                "&undefined;",
                "<joint/>",
                "<link/>",
            ];
            let insert = if rng.random_bool(0.6) {
                nested
            } else {
                junk.choose(rng).expect("junk").to_string()
            };
            let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            l.insert(line, insert);
            l.concat()
        }
        // A flipped byte or a cut.
        8 => {
            let mut bytes = text.as_bytes().to_vec();
            let at = rng.random_range(0..bytes.len());
            bytes[at] ^= 1 << rng.random_range(0..8);
            String::from_utf8_lossy(&bytes).into_owned()
        }
        _ => lines[..line].concat(),
    }
}

// ---------------------------------------------------------------------------------------------
// Regressions: each input below once crashed the loader or was accepted with unusable numbers.

fn r3_urdf() -> String {
    std::fs::read_to_string(repo_root().join("worlds/robots/manutec_r3.urdf")).expect("urdf")
}

/// Loads URDF text; the error message, or `None` for a robot that loaded (and is sound).
fn urdf_error(text: &str) -> Option<String> {
    match Robot::from_urdf_str(text, Path::new("r3.urdf"), &Default::default()) {
        Ok(robot) => {
            check_robot(&robot);
            None
        }
        Err(e) => Some(e.to_string()),
    }
}

#[test]
fn xml_the_urdf_reader_cannot_take_is_an_error_before_it_reads() {
    // The XML reader recurses per element: 5 000 nested elements overflowed the stack.
    let nest = |n: usize| format!("{}{}\n", "<x>".repeat(n), "</x>".repeat(n));
    let deep = r3_urdf().replace("<link name=\"tool\"/>", &nest(5_000));
    assert_eq!(
        urdf_error(&deep).as_deref(),
        Some("r3.urdf: bad URDF: line 158: elements nested more than 64 deep")
    );
    // Unknown elements within the bound are still ignored, as before.
    let shallow = r3_urdf().replace(
        "<link name=\"tool\"/>",
        &format!("<link name=\"tool\"/>{}", nest(60)),
    );
    assert_eq!(urdf_error(&shallow), None);
    // A tag with very many attributes (the XML reader checks them for duplicates in quadratic
    // time) and an oversized file are errors before the reader sees them.
    let attrs: String = (0..100).map(|i| format!(" a{i}=\"{i}\"")).collect();
    let wide = r3_urdf().replace(
        "<link name=\"tool\"/>",
        &format!("<link name=\"tool\"{attrs}/>"),
    );
    assert_eq!(
        urdf_error(&wide).as_deref(),
        Some("r3.urdf: bad URDF: line 158: a tag with more than 64 attributes")
    );
    let huge = r3_urdf().replace("-->", &format!("{}-->", " ".repeat(5 << 20)));
    let err = urdf_error(&huge).expect("too large");
    assert!(err.ends_with("a URDF may have at most 4194304"), "{err}");
    // Comments, declarations and quoted `>` do not count as elements.
    let quoted = r3_urdf().replace(
        "<robot name=\"manutec_r3\">",
        "<robot name=\"a>b/\"><!-- <x> -->",
    );
    assert_eq!(urdf_error(&quoted), None);
}

#[test]
fn urdf_numbers_that_break_the_geometry_are_errors() {
    // Each was accepted and gave NaN or infinite link poses, limits or shape sizes.
    let good = r3_urdf();
    let cases = [
        // An axis whose components are finite but whose length is not: normalised to NaN.
        (
            ("<axis xyz=\"0 -1 0\"/>", "<axis xyz=\"1e300 -1 0\"/>"),
            "axis must be a non-zero vector of finite length",
        ),
        // A box whose diagonal overflows.
        (
            ("size=\"0.03 0.02 0.10\"", "size=\"1e300 0.02 0.10\""),
            "collision geometry needs positive sizes of at most 1000 m",
        ),
        // A capsule of infinite length (only `>= 0` was checked).
        (
            (
                "<capsule radius=\"0.09\" length=\"0.50\"/>",
                "<capsule radius=\"0.09\" length=\"inf\"/>",
            ),
            "collision geometry needs positive sizes",
        ),
        // Origins were not checked at all.
        (
            (
                "<origin xyz=\"0 0 0.45\" rpy=\"0 0 0\"/>",
                "<origin xyz=\"NaN 0 0.45\" rpy=\"0 0 0\"/>",
            ),
            "joint `joint1`: origin must have finite xyz",
        ),
        (
            (
                "<origin xyz=\"0 0 0.225\" rpy=\"0 0 0\"/>",
                "<origin xyz=\"0 0 0.225\" rpy=\"0 inf 0\"/>",
            ),
            "link `base_link`: collision origin must have finite xyz",
        ),
        // Infinite joint limits and speeds.
        (
            (
                "lower=\"-2.97\" upper=\"2.97\" effort=\"1000\"",
                "lower=\"-inf\" upper=\"2.97\" effort=\"1000\"",
            ),
            "joint `joint1`: limits must be finite",
        ),
        (
            ("velocity=\"3.0\"", "velocity=\"inf\""),
            "joint `joint1`: velocity limit must be a positive finite number",
        ),
    ];
    for ((from, to), expected) in cases {
        assert!(good.contains(from), "{from}");
        let text = good.replacen(from, to, 1);
        let err = urdf_error(&text).unwrap_or_else(|| panic!("`{to}` must be rejected"));
        assert!(err.starts_with("r3.urdf: bad URDF: "), "{err}");
        assert!(err.contains(expected), "expected `{expected}` in: {err}");
    }
}

#[test]
fn world_coordinates_beyond_the_cell_are_errors() {
    // Two placements of 1e308 m chained through a part gave an object an infinite pose.
    let file = repo_root().join("worlds/space-lab/world.json");
    let mut tree: Json =
        serde_json::from_str(&std::fs::read_to_string(&file).expect("world")).expect("json");
    let objects = tree["objects"].as_array_mut().expect("objects");
    let i = objects
        .iter()
        .position(|o| o["placement"]["type"] == "part_of")
        .expect("a part");
    let parent = objects[i]["placement"]["parent"]
        .as_str()
        .expect("parent")
        .to_owned();
    let p = objects
        .iter()
        .position(|o| o["name"] == parent.as_str())
        .expect("the parent");
    objects[p]["placement"] = serde_json::json!({"type": "world", "position_m": [1e308, 0.0, 0.0]});
    objects[i]["placement"]["offset_m"] = serde_json::json!([1e308, 0.0, 0.0]);
    let text = serde_json::to_string(&tree).expect("json");
    let err = World::from_str(&text, &file)
        .map(|_| ())
        .expect_err("must fail");
    check_error(&err, &file);
    let paths: Vec<&str> = err.problems.iter().map(|p| p.json_path.as_str()).collect();
    assert_eq!(
        paths,
        [
            format!("objects[{p}].placement"),
            format!("objects[{i}].placement")
        ]
    );
    assert!(err.problems[0].reason.contains("within ±1000 m"), "{err}");
}
