//! The completeness benchmark: for each shipped arm, random cells (boxes and cylinders near the
//! handling positions of its space-lab world) and start and goal poses near obstacles, judged by
//! an independent reference (RRT-Connect with the exact geometry) and asked of the workbench
//! (`Scene::plan_gross_with`, MINPOT); every returned trajectory replayed by FCL.
//!
//! `cargo run --release -p wismo-cspace --example completeness` — needs `python3` with PyPI
//! `python-fcl`. Optional arguments: cells per arm (default 200), queries per cell (10), the
//! reference's iteration budget (1500), threads for the reference (2).

#[path = "../tests/common/completeness.rs"]
mod completeness;

use completeness::{TABLE_HEADER, WORLDS, describe_missed, load_arm, run_arm, table_row};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let arg = |i: usize, default: usize| args.get(i).copied().unwrap_or(default);
    let (cells, per_cell, budget, threads) = (arg(0, 200), arg(1, 10), arg(2, 1500), arg(3, 2));
    let mut runs = Vec::new();
    for (i, world) in WORLDS.iter().enumerate() {
        let arm = load_arm(world);
        let run = run_arm(&arm, 2025 + i as u64, cells, per_cell, budget, threads)?;
        eprintln!(
            "{world}: {} queries, reference {:.1} s",
            run.outcomes.len(),
            run.reference_s
        );
        runs.push(run);
    }
    println!(
        "{cells} cells × {per_cell} queries per arm, reference budget {budget} iterations, FCL: python-fcl {}\n",
        runs.first().map_or("?", |r| r.fcl.version.as_str())
    );
    println!("{TABLE_HEADER}");
    for r in &runs {
        println!("{}", table_row(r));
    }
    println!("\nReference verdicts and workbench refusals per arm:\n");
    for r in &runs {
        println!(
            "- {}: reference {:?}; workbench refusals {:?}; reference time {:.1} s",
            r.robot_name,
            r.verdict_counts(),
            r.refusal_counts(),
            r.reference_s
        );
    }
    if std::env::var_os("WISMO_COMPLETENESS_VERBOSE").is_some() {
        for r in &runs {
            for o in &r.outcomes {
                println!(
                    "{} {} ({} → {}): reference {}; workbench {}",
                    r.world_name,
                    o.query.id,
                    o.query.kinds.0,
                    o.query.kinds.1,
                    o.verdict,
                    match &o.answer {
                        completeness::Answer::Solved { segments, .. } =>
                            format!("solved ({segments} segments)"),
                        completeness::Answer::Flawed { why, .. } => format!("flawed: {why}"),
                        completeness::Answer::Refused { text, .. } => format!("refused: {text}"),
                    }
                );
            }
        }
    }
    for r in &runs {
        let missed = describe_missed(r);
        if !missed.is_empty() {
            println!(
                "\n{}: {} queries the reference solved and the workbench did not:\n",
                r.robot_name,
                missed.len()
            );
            for m in missed {
                println!("- {m}");
            }
        }
        let extra = r.solved_unsolvable();
        if !extra.is_empty() {
            println!(
                "\n{}: {} queries the workbench solved and the reference did not:\n",
                r.robot_name,
                extra.len()
            );
            for o in extra {
                println!(
                    "- {} query {}: reference {}",
                    r.world_name, o.query.id, o.verdict
                );
            }
        }
        for (name, sample, link, obstacle) in &r.fcl.colliding {
            println!("- FCL: {name}: {link} collides with {obstacle} at configuration {sample}");
        }
        for name in &r.fcl.controls_missed {
            println!("- FCL missed the control {name}");
        }
    }
    Ok(())
}
