//! Prints the c-space benchmark table (the figures in BENCHMARKS.md), side by side with OMPL
//! RRT-Connect on the same grid and queries.
//!
//! `cargo run --release -p wismo-cspace --example bench_table` — needs `python3` with PyPI
//! `ompl==2.0.1` for the OMPL column (skipped with a note if missing). The compiled peer,
//! RRT-Connect from the `rrt` crate (the one openrr uses) with a Rust closure reading the same
//! grid, runs in-process on the same queries.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[path = "../tests/common/peers.rs"]
mod peers;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use peers::{median, time_n};
use wismo_cspace::*;
use wismo_robot::{Iso3, Point3, World};

struct Query {
    world: String,
    name: String,
    start: CCell,
    goal: CCell,
    minpot_s: f64,
    refined_s: f64,
    refined_m: f64,
    optimal_s: f64,
    minpot_m: f64,
    optimal_m: f64,
    minpot_smooth_m: f64,
    optimal_smooth_m: f64,
    /// `rrt` crate RRT-Connect: median time to the first path, median first-path length, runs
    /// solved (space-lab only).
    rrt: Option<(f64, f64, usize)>,
}

/// Seeded runs of RRT-Connect per query.
const RRT_RUNS: u64 = 50;

/// RRT-Connect from the `rrt` crate on the same state space and validity test as the OMPL
/// column: state (r m, φ rad in (-π, π], z m), valid iff its grid cell is free; the crate checks
/// each extension's end point, so the extension length is OMPL's motion-check resolution
/// (0.2 % of the space's extent), giving the same density of checks along every edge.
fn rrt_query(scene: &Scene, q: &Query) -> Option<(f64, f64, usize)> {
    let spec = *scene.spec();
    let map = scene.map();
    let (r_max, z0, z1) = (
        f64::from(spec.n_r) * spec.dr_m,
        spec.z0_m,
        spec.z0_m + f64::from(spec.n_z) * spec.dz_m,
    );
    let pi = std::f64::consts::PI;
    let extent = (r_max * r_max + (2.0 * pi).powi(2) + (z1 - z0).powi(2)).sqrt();
    let step = 0.002 * extent;
    let state = |c: CCell| {
        let p = spec.centre(c);
        vec![p.r_m, wismo_robot::math::wrap_angle(p.phi_rad), p.z_m]
    };
    let (start, goal) = (state(q.start), state(q.goal));
    let free = |s: &[f64]| {
        spec.ccell_at(Cyl {
            r_m: s[0],
            phi_rad: s[1],
            z_m: s[2],
        })
        .is_some_and(|c| map.is_free(c))
    };
    let xyz = |s: &[f64]| [s[0] * s[1].cos(), s[0] * s[1].sin(), s[2]];
    let (mut times, mut lengths) = (Vec::new(), Vec::new());
    for seed in 0..RRT_RUNS {
        let rng = RefCell::new(ChaCha8Rng::seed_from_u64(seed + 1));
        let sample = || {
            let mut g = rng.borrow_mut();
            vec![
                g.random_range(0.0..r_max),
                g.random_range(-pi..pi),
                g.random_range(z0..z1),
            ]
        };
        let t = Instant::now();
        let path = rrt::dual_rrt_connect(&start, &goal, free, sample, step, 200_000);
        let elapsed = t.elapsed().as_secs_f64();
        if let Ok(path) = path {
            times.push(elapsed);
            lengths.push(
                path.windows(2)
                    .map(|w| {
                        let (a, b) = (xyz(&w[0]), xyz(&w[1]));
                        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                            .sqrt()
                    })
                    .sum(),
            );
        }
    }
    let solved = times.len();
    (solved > 0).then(|| (median(times), median(lengths), solved))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let cfg = CSpaceConfig::default();
    let mut rows: Vec<(String, String, String)> = Vec::new();
    let mut queries: Vec<Query> = Vec::new();
    let mut export = None;
    for world_name in ["space-lab", "assembly"] {
        let world = World::load(&World::locate(world_name, &root)?)?;
        let arm = ArmModel::from_robot(world.robot(), None)?;
        let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
        if world_name == "space-lab" {
            let build = median(
                (0..5)
                    .map(|_| timed_build(&arm, spec, cfg.padding_m, false).1)
                    .collect(),
            );
            let table = OcmemTable::build(&arm, spec, cfg.padding_m, false);
            let path = OcmemTable::cache_path(&world.tables_dir(), table.key());
            table.save(&path)?;
            let load = time_n(20, || {
                let _ = OcmemTable::load(&path, Some(table.key()));
            });
            let st = table.stats();
            rows.push((
                "OCMEM table build (5 cm × 5 cm × 2°, rayon on 2 cores)".into(),
                "≤ 10 s".into(),
                format!("{build:.2} s"),
            ));
            rows.push((
                "OCMEM table load (read + decode + CRC)".into(),
                "≤ 50 ms".into(),
                format!("{:.1} ms", load * 1e3),
            ));
            rows.push((
                "OCMEM table file".into(),
                "≤ 1 MB".into(),
                format!(
                    "{:.0} kB ({} runs, {} of {} workspace rings used); naive {:.1} GB, symmetry-only bitmap {:.1} MB, runs in memory {:.2} MB",
                    st.file_bytes as f64 / 1e3,
                    st.entries,
                    st.rings_used,
                    spec.n_rows(),
                    st.naive_bytes as f64 / 1e9,
                    st.symmetric_bitmap_bytes as f64 / 1e6,
                    st.runs_bytes as f64 / 1e6
                ),
            ));
        }
        let (mut scene, _) = Scene::from_world(&world, &cfg, false)?;
        if world_name == "space-lab" {
            // Map a 30 cm box at several places across the cell: discretise + OCMEM union into a layer.
            let map = scene.map().clone();
            let mut layer = CellSet::new(&spec);
            let mut times = Vec::new();
            for k in 0..8 {
                let phi = -2.5 + k as f64 * 0.7;
                let b = BoxObstacle {
                    world_from_box: Iso3::translation(
                        0.9 * phi.cos(),
                        0.9 * phi.sin(),
                        0.9 + 0.05 * k as f64,
                    ) * Iso3::rotation(nalgebra::Vector3::z() * (0.3 * k as f64)),
                    half_extents_m: nalgebra::Vector3::new(0.15, 0.15, 0.15),
                };
                times.push(time_n(400, || {
                    layer.clear();
                    let cells = box_cells(&spec, map.base_from_world(), &b);
                    map.map_cells(&cells, &mut layer);
                }));
            }
            rows.push((
                "map a 30 cm box obstacle (cells + C(O) layer), median of 8 poses".into(),
                "≤ 50 µs".into(),
                format!("{:.1} µs", median(times) * 1e6),
            ));
        }
        let pairs: Vec<(&str, &str)> = if world_name == "space-lab" {
            vec![
                ("probe_1.pre", "freezer.pre"),
                ("probe_2.pre", "satellite.pre"),
                ("freezer.pre", "probe_3.pre"),
                ("satellite.pre", "freezer_b.pre"),
                ("probe_3.pre", "freezer_b.pre"),
            ]
        } else {
            vec![
                ("peg_1.pre", "hole_1.pre"),
                ("screw_1.pre", "thread_1.pre"),
                ("screwdriver.pre", "thread_2.pre"),
                ("peg_2.pre", "hole_3.pre"),
            ]
        };
        let mut planner = Planner::new();
        for (a, b) in pairs {
            let resolve = |s: &str| -> Result<Iso3, Box<dyn std::error::Error>> {
                let (o, p) = s.split_once('.').ok_or("object.position")?;
                Ok(world.resolve(o, p)?)
            };
            let (ta, tb) = (resolve(a)?, resolve(b)?);
            let wa = scene.robot().wrist_for_tool(&ta);
            let wb = scene.robot().wrist_for_tool(&tb);
            let (Some(s), Some(g)) = (scene.cell_of(&wa), scene.cell_of(&wb)) else {
                continue;
            };
            let (m, o, rf) = match (
                planner.minpot(scene.map(), s, g),
                planner.optimal(scene.map(), s, g),
                planner.minpot_refined(scene.map(), s, g),
            ) {
                (Ok(m), Ok(o), Ok(rf)) => (m, o, rf),
                (m, o, _) => {
                    eprintln!(
                        "{world_name} {a} → {b}: MINPOT {:?} / optimal {:?}",
                        m.err(),
                        o.err()
                    );
                    continue;
                }
            };
            let minpot_s = time_n(300, || {
                let _ = planner.minpot(scene.map(), s, g);
            });
            let refined_s = time_n(300, || {
                let _ = planner.minpot_refined(scene.map(), s, g);
            });
            let optimal_s = time_n(40, || {
                let _ = planner.optimal(scene.map(), s, g);
            });
            let plan_m = scene.plan_tool(&ta, &tb, PlannerKind::Minpot)?;
            let plan_o = scene.plan_tool(&ta, &tb, PlannerKind::Optimal)?;
            assert!(
                plan_m.exact.is_free() && plan_o.exact.is_free(),
                "exact check"
            );
            queries.push(Query {
                world: world_name.into(),
                name: format!("{a} → {b}"),
                start: s,
                goal: g,
                minpot_s,
                refined_s,
                refined_m: rf.length_m,
                optimal_s,
                minpot_m: m.length_m,
                optimal_m: o.length_m,
                minpot_smooth_m: plan_m.waypoint_length_m,
                optimal_smooth_m: plan_o.waypoint_length_m,
                rrt: None,
            });
            if world_name == "space-lab" {
                let last = queries.len() - 1;
                queries[last].rrt = rrt_query(&scene, &queries[last]);
            }
        }
        if world_name == "space-lab" {
            // A new obstacle dropped on the table: map it, replan MINPOT.
            let (ta, tb) = (
                world.resolve("probe_1", "pre")?,
                world.resolve("freezer", "pre")?,
            );
            let (wa, wb) = (
                scene.robot().wrist_for_tool(&ta),
                scene.robot().wrist_for_tool(&tb),
            );
            let (s, g) = (
                scene.cell_of(&wa).ok_or("start")?,
                scene.cell_of(&wb).ok_or("goal")?,
            );
            let mut map = scene.map().clone();
            let b = BoxObstacle {
                world_from_box: Iso3::translation(0.75, -0.45, 0.85),
                half_extents_m: nalgebra::Vector3::new(0.1, 0.1, 0.1),
            };
            let replan = time_n(200, || {
                map.add_obstacle("dropped", b);
                let _ = planner.minpot(&map, s, g);
                map.remove_obstacle("dropped");
            });
            rows.push(("new obstacle seen → mapped + MINPOT replanned (probe_1.pre → freezer.pre; includes the layer removal)".into(), "≤ 2 ms".into(), format!("{:.2} ms", replan * 1e3)));
            export = Some(export_grid(&scene, &queries));
            let _ = &mut scene;
        }
    }
    let minpot_med = median(queries.iter().map(|q| q.minpot_s).collect());
    let worst_ratio = queries
        .iter()
        .map(|q| q.minpot_m / q.optimal_m)
        .fold(0.0, f64::max);
    rows.push((
        format!("MINPOT plan, {} typical gross motions (pre-position → pre-position), median of medians", queries.len()),
        "≤ 0.5 ms".into(),
        format!("{:.3} ms", minpot_med * 1e3),
    ));
    let med_ratio = median(queries.iter().map(|q| q.minpot_m / q.optimal_m).collect());
    rows.push((
        "MINPOT path length / grid optimum (A*), median / worst query".into(),
        "≤ 1.15".into(),
        format!("{med_ratio:.3} / {worst_ratio:.3}"),
    ));
    let refined_med = median(queries.iter().map(|q| q.refined_s).collect());
    let refined_worst = queries
        .iter()
        .map(|q| q.refined_m / q.optimal_m)
        .fold(0.0, f64::max);
    rows.push(("MINPOT refined (field continued until no later φ-expansion can do better): plan time median / worst length ratio".into(), "≤ 0.5 ms / ≤ 1.15".into(), format!("{:.3} ms / {refined_worst:.3}", refined_med * 1e3)));
    let optimal_med = median(queries.iter().map(|q| q.optimal_s).collect());
    rows.push((
        "reference A* (optimal on the grid), plan time median".into(),
        "—".into(),
        format!("{:.3} ms", optimal_med * 1e3),
    ));

    // OMPL on the space-lab grid and queries.
    let ompl = match export {
        Some(p) => peers::run_script("ompl_compare.py", &p, "OMPL"),
        None => Err("no export".into()),
    };

    if let Ok(v) = &ompl {
        let qs = v["queries"].as_array().cloned().unwrap_or_default();
        let times: Vec<f64> = qs
            .iter()
            .filter_map(|q| q["median_time_s"].as_f64())
            .collect();
        let lens: Vec<f64> = qs
            .iter()
            .zip(queries.iter().filter(|q| q.world == "space-lab"))
            .filter_map(|(o, q)| o["median_length_m"].as_f64().map(|l| l / q.optimal_m))
            .collect();
        let ours: Vec<f64> = queries
            .iter()
            .filter(|q| q.world == "space-lab")
            .map(|q| q.minpot_s)
            .collect();
        if !times.is_empty() && !ours.is_empty() {
            let (t_ompl, t_ours) = (median(times), median(ours));
            rows.push((
                "OMPL RRT-Connect 2.0.1 (Python validity callback on the same grid), space-lab queries: time to first path, median of medians; length / A*, median".into(),
                "ratio measured".into(),
                format!("{:.2} ms ({:.0}× MINPOT's {:.3} ms); length {:.2} × A*", t_ompl * 1e3, t_ompl / t_ours, t_ours * 1e3, median(lens)),
            ));
        }
    }
    {
        let with: Vec<&Query> = queries.iter().filter(|q| q.rrt.is_some()).collect();
        let t_rrt = with
            .iter()
            .filter_map(|q| q.rrt.map(|r| r.0))
            .collect::<Vec<_>>();
        let lens = with
            .iter()
            .filter_map(|q| q.rrt.map(|r| r.1 / q.optimal_m))
            .collect::<Vec<_>>();
        let ours: Vec<f64> = with.iter().map(|q| q.minpot_s).collect();
        if !t_rrt.is_empty() {
            let (t_rrt, t_ours) = (median(t_rrt), median(ours));
            rows.push((
                "RRT-Connect, `rrt` 0.7.0 (compiled Rust closure on the same grid; the crate openrr uses), space-lab queries: time to first path, median of medians; length / A*, median".into(),
                "ratio measured".into(),
                format!("{:.3} ms ({:.1}× MINPOT's {:.3} ms); length {:.2} × A*", t_rrt * 1e3, t_rrt / t_ours, t_ours * 1e3, median(lens)),
            ));
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "## Measured (this run; load average at the end: {})\n",
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("| what | target | measured |\n|---|---|---|");
    for (w, t, m) in &rows {
        println!("| {w} | {t} | {m} |");
    }
    println!("| paper (Intel i860, 32 MHz): mapping one obstacle | — | 50–100 ms |");
    println!("| paper: global path planning | — | 15–100 ms |");
    println!("| paper: table size naive / with symmetry | — | ≈100 MB / ×180 smaller |");
    println!("\n## Per query\n");
    println!(
        "| world | query | MINPOT ms | refined ms | A* ms | MINPOT m | refined m | A* m | MINPOT / A* | refined / A* | MINPOT m smoothed | A* m smoothed | OMPL RRT-Connect ms (median, first path) | OMPL m (first path) | OMPL / MINPOT time | OMPL / A* length | rrt RRT-Connect ms (median, first path) | rrt m (first path) | rrt / MINPOT time | rrt solved |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let ompl_res = ompl.as_ref().ok();
    for (i, q) in queries.iter().enumerate() {
        let o = ompl_res
            .and_then(|v: &serde_json::Value| v.get("queries"))
            .and_then(|v| v.get(i));
        let (ot, ol) = match o {
            Some(o) => (
                o["median_time_s"].as_f64().unwrap_or(f64::NAN),
                o["median_length_m"].as_f64().unwrap_or(f64::NAN),
            ),
            None => (f64::NAN, f64::NAN),
        };
        let ratio = if ot.is_nan() {
            "—".to_string()
        } else {
            format!("{:.0}×", ot / q.minpot_s)
        };
        let lratio = if ol.is_nan() {
            "—".to_string()
        } else {
            format!("{:.2}", ol / q.optimal_m)
        };
        let fmt = |v: f64, scale: f64, prec: usize| {
            if v.is_nan() {
                "—".to_string()
            } else {
                format!("{:.*}", prec, v * scale)
            }
        };
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} |",
            q.world,
            q.name,
            q.minpot_s * 1e3,
            q.refined_s * 1e3,
            q.optimal_s * 1e3,
            q.minpot_m,
            q.refined_m,
            q.optimal_m,
            q.minpot_m / q.optimal_m,
            q.refined_m / q.optimal_m,
            q.minpot_smooth_m,
            q.optimal_smooth_m,
            fmt(ot, 1e3, 2),
            fmt(ol, 1.0, 3),
            ratio,
            lratio,
            q.rrt.map_or("—".into(), |r| format!("{:.3}", r.0 * 1e3)),
            q.rrt.map_or("—".into(), |r| format!("{:.3}", r.1)),
            q.rrt
                .map_or("—".into(), |r| format!("{:.1}×", r.0 / q.minpot_s)),
            q.rrt.map_or("—".into(), |r| format!("{}/{RRT_RUNS}", r.2)),
        );
    }
    match &ompl {
        Ok(v) => println!(
            "\nOMPL: {} (validity checker: a Python callback reading the same grid bitmap; {} runs per query, seeds 0..)",
            v["version"], v["runs"]
        ),
        Err(e) => println!("\nOMPL column skipped: {e}"),
    }
    println!(
        "Start/goal cells: {}",
        queries
            .iter()
            .map(|q| format!(
                "{:?}→{:?}",
                (q.start.r, q.start.phi, q.start.z),
                (q.goal.r, q.goal.phi, q.goal.z)
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(())
}

/// Writes the space-lab grid (free bitmap) and the space-lab queries for the OMPL script.
fn export_grid(scene: &Scene, queries: &[Query]) -> PathBuf {
    let spec = *scene.spec();
    let mut bits = vec![0u8; spec.n_cells().div_ceil(8)];
    for i in 0..spec.n_cells() {
        if scene.map().is_free(spec.cell(i)) {
            bits[i / 8] |= 1 << (i % 8);
        }
    }
    let hex: String = bits.iter().map(|b| format!("{b:02x}")).collect();
    let qs: Vec<serde_json::Value> = queries
        .iter()
        .filter(|q| q.world == "space-lab")
        .map(|q| serde_json::json!({"name": q.name, "start": [q.start.r, q.start.phi, q.start.z], "goal": [q.goal.r, q.goal.phi, q.goal.z]}))
        .collect();
    let doc = serde_json::json!({
        "n_r": spec.n_r, "n_phi": spec.n_phi, "n_z": spec.n_z, "dr_m": spec.dr_m, "dz_m": spec.dz_m, "z0_m": spec.z0_m,
        "index": "((z * n_r + r) * n_phi + phi), bit i of byte i/8 = free",
        "free_hex": hex, "queries": qs,
    });
    let path = std::env::temp_dir().join("wismo_cspace_grid.json");
    if let Err(e) = std::fs::write(&path, doc.to_string()) {
        eprintln!("cannot write {}: {e}", path.display());
    }
    path
}

#[allow(dead_code)]
fn unused(_: Point3) {}
