//! Runs a rule program on a CLIPS fact file and prints `fired cpu_seconds`.
//!
//! `cargo run --release -p wismo-knowledge --example run_program -- PROGRAM.rules FACTS.fct [--trace]`

use std::process::ExitCode;

fn cpu_seconds() -> f64 {
    // CPU time of this (single-threaded) process in nanoseconds from the Linux scheduler
    // statistics; 0 elsewhere, in which case callers fall back to wall time.
    std::fs::read_to_string("/proc/self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|x| x.parse::<f64>().ok())
        })
        .map_or(0.0, |ns| ns / 1e9)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: run_program PROGRAM.rules FACTS.fct [--trace]");
        return ExitCode::from(2);
    }
    let trace = args.iter().any(|a| a == "--trace");
    let (Ok(program), Ok(facts)) = (
        std::fs::read_to_string(&args[1]),
        std::fs::read_to_string(&args[2]),
    ) else {
        eprintln!("cannot read inputs");
        return ExitCode::from(2);
    };
    let loaded = wismo_knowledge::load(&[(args[1].as_str(), program.as_str())]);
    for d in &loaded.diagnostics {
        eprintln!("{d}");
    }
    if !loaded.diagnostics.is_empty() {
        return ExitCode::from(1);
    }
    let mut engine = wismo_knowledge::Engine::from_rule_base(&loaded.rules);
    let t0 = cpu_seconds();
    let w0 = std::time::Instant::now();
    if let Err(e) = wismo_knowledge::assert_clips_facts(&mut engine, &facts) {
        eprintln!("{e}");
        return ExitCode::from(1);
    }
    let options = wismo_knowledge::RunOptions {
        max_firings: std::env::var("CAP")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(10_000_000),
        record: trace,
    };
    match wismo_knowledge::run(&mut engine, options) {
        Ok(report) => {
            let wall = w0.elapsed().as_secs_f64();
            let cpu = cpu_seconds() - t0;
            if trace {
                for (i, f) in report.firings.iter().enumerate() {
                    let facts: Vec<String> = f
                        .facts
                        .iter()
                        .map(|x| x.map_or("*".to_string(), |x| format!("f-{x}")))
                        .collect();
                    println!(
                        "FIRE {} {}: {}",
                        i + 1,
                        engine.rule_name(f.rule),
                        facts.join(",")
                    );
                }
            }
            println!("{} {:.4} {:.4}", report.fired, cpu, wall);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}
