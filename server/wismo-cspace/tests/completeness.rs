//! Completeness against an independent reference, seeded: random cells for each shipped arm
//! with start and goal poses near obstacles (`tests/common/completeness.rs`). Every query the
//! reference (RRT-Connect with the exact geometry) solves must be solved; every trajectory the
//! workbench returns must be exactly free and end where asked, and FCL (python-fcl,
//! `benches/completeness_fcl.py`) must find no collision in it. `.ci/run` installs python-fcl,
//! so a missing one fails the test. The 2 000-query benchmark in BENCHMARKS.md holds the same
//! on every arm.
#![allow(clippy::expect_used, clippy::unwrap_used)]

#[path = "common/completeness.rs"]
mod completeness;

use completeness::{TABLE_HEADER, WORLDS, describe_missed, load_arm, run_arm, table_row};

#[test]
fn every_query_the_reference_solves_is_solved_and_fcl_finds_no_collision() {
    // Per arm: 5 cells of 10 queries, the reference with 400 iterations (a smaller budget
    // than the benchmark's only makes fewer queries count as solvable), on 2 threads.
    let mut failures = Vec::new();
    let mut rows = Vec::new();
    for (i, world) in WORLDS.iter().enumerate() {
        let arm = load_arm(world);
        let run = run_arm(&arm, 7 + i as u64, 5, 10, 400, 2)
            .unwrap_or_else(|e| panic!("{world}: the FCL replay cannot run: {e}"));
        rows.push(table_row(&run));
        for m in describe_missed(&run) {
            failures.push(format!("missed: {m}"));
        }
        for o in run.flawed() {
            if let completeness::Answer::Flawed { why, .. } = &o.answer {
                failures.push(format!("{world} query {}: returned {why}", o.query.id));
            }
        }
        for (name, sample, link, obstacle) in &run.fcl.colliding {
            failures.push(format!(
                "FCL: {name}: {link} collides with {obstacle} at configuration {sample}"
            ));
        }
        for name in &run.fcl.controls_missed {
            failures.push(format!(
                "FCL missed the control {name}: the replay is blind"
            ));
        }
        assert!(
            run.fcl.controls > 0,
            "{world}: no control configuration to prove the FCL replay sees collisions"
        );
        assert_eq!(
            run.fcl.motions,
            run.outcomes
                .iter()
                .filter(|o| o.answer.trajectory().is_some())
                .count(),
            "{world}: FCL replayed every returned trajectory"
        );
        assert!(run.solvable() > 0, "{world}: the reference solved some");
    }
    println!("{TABLE_HEADER}");
    for r in &rows {
        println!("{r}");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
