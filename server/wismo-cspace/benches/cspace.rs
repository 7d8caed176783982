//! Criterion benchmarks at the paper's cell size (5 cm × 5 cm × 2°) in the space-lab world:
//! mapping a 30 cm box, MINPOT and A* for probe_1.pre → freezer.pre, table load and build.
//! `cargo bench -p wismo-cspace --bench cspace`; the table with OMPL side by side comes from
//! `cargo run --release -p wismo-cspace --example bench_table`.
#![allow(clippy::expect_used, clippy::unwrap_used)]
#![allow(missing_docs)]

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use wismo_cspace::*;
use wismo_robot::{Iso3, World};

fn world() -> World {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    World::load(&World::locate("space-lab", &root).expect("space-lab exists"))
        .expect("space-lab loads")
}

fn benches(c: &mut Criterion) {
    let world = world();
    let cfg = CSpaceConfig::default();
    let (scene, _) = Scene::from_world(&world, &cfg, false).expect("scene");
    let spec = *scene.spec();
    let map = scene.map().clone();
    let b = BoxObstacle {
        world_from_box: Iso3::translation(0.6, 0.6, 0.95),
        half_extents_m: nalgebra::Vector3::new(0.15, 0.15, 0.15),
    };
    let mut layer = CellSet::new(&spec);
    c.bench_function("map a 30 cm box (cells + C(O) layer)", |bch| {
        bch.iter(|| {
            layer.clear();
            let cells = box_cells(&spec, map.base_from_world(), &b);
            map.map_cells(&cells, &mut layer);
        })
    });
    let wa = scene
        .robot()
        .wrist_for_tool(&world.resolve("probe_1", "pre").expect("pre"));
    let wb = scene
        .robot()
        .wrist_for_tool(&world.resolve("freezer", "pre").expect("pre"));
    let (s, g) = (
        scene.cell_of(&wa).expect("in grid"),
        scene.cell_of(&wb).expect("in grid"),
    );
    let mut planner = Planner::new();
    c.bench_function("MINPOT probe_1.pre -> freezer.pre", |bch| {
        bch.iter(|| planner.minpot(&map, s, g).expect("path"))
    });
    c.bench_function("MINPOT refined probe_1.pre -> freezer.pre", |bch| {
        bch.iter(|| planner.minpot_refined(&map, s, g).expect("path"))
    });
    c.bench_function("A* probe_1.pre -> freezer.pre", |bch| {
        bch.iter(|| planner.optimal(&map, s, g).expect("path"))
    });
    let arm = scene.arm().clone();
    let table = OcmemTable::build(&arm, spec, cfg.padding_m, false);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = OcmemTable::cache_path(dir.path(), table.key());
    table.save(&path).expect("save");
    c.bench_function("OCMEM table load", |bch| {
        bch.iter(|| OcmemTable::load(&path, Some(table.key())).expect("load"))
    });
    let mut slow = c.benchmark_group("slow");
    slow.sample_size(10);
    slow.bench_function("OCMEM table build (rayon)", |bch| {
        bch.iter(|| OcmemTable::build(&arm, spec, cfg.padding_m, false))
    });
    slow.finish();
}

criterion_group!(cspace, benches);
criterion_main!(cspace);
