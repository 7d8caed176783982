//! Replays single queries of the completeness benchmark (`examples/completeness.rs`, its
//! default 10 queries per cell and seeds): the reference's verdict and the workbench's answer.
//!
//! `cargo run --release -p wismo-cspace --example completeness_query -- ARM QUERY...` with ARM
//! the index of the arm's world in [`completeness::WORLDS`] (0 r3, 1 KR 6, 2 PUMA) and the query
//! numbers the benchmark prints. `WISMO_REFERENCE_TRACE=1` prints the reference's path too.

#[path = "../tests/common/completeness.rs"]
mod completeness;

use completeness::{Answer, Reference, WORLDS, ask_workbench, draw_queries, load_arm};
use wismo_cspace::Planner;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: completeness_query ARM QUERY...";
    let arm_index: usize = args.next().ok_or(usage)?.parse()?;
    let ids: Vec<usize> = args.map(|a| a.parse()).collect::<Result<_, _>>()?;
    let world = WORLDS.get(arm_index).ok_or("ARM is 0, 1 or 2")?;
    let last = ids.iter().max().ok_or(usage)?;
    let arm = load_arm(world);
    // The benchmark's seed and cell size (`examples/completeness.rs`).
    let seed = 2025 + arm_index as u64;
    let cells = draw_queries(&arm, seed, last / 10 + 1, 10);
    let mut planner = Planner::new();
    for (scene, queries) in &cells {
        for q in queries.iter().filter(|q| ids.contains(&q.id)) {
            println!("{world} query {} (cell {}):", q.id, q.cell);
            let verdict =
                Reference::new(scene).solve(&q.q_from, &q.to, 1500, seed ^ (q.id as u64 + 1) << 20);
            println!("  reference: {verdict}");
            let (answer, seconds) = ask_workbench(scene, &mut planner, q);
            let answer = match answer {
                Answer::Solved { segments, .. } => format!("solved ({segments} segments)"),
                Answer::Flawed { why, .. } => format!("flawed: {why}"),
                Answer::Refused { kind, text } => format!("refused ({kind}): {text}"),
            };
            println!("  workbench in {:.0} ms: {answer}", seconds * 1e3);
        }
    }
    Ok(())
}
