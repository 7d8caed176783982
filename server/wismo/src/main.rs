//! `wismo`: the workbench's command-line interface. `wismo serve` (the default) runs the
//! server; every other subcommand is one line in [`Command`] and one arm in [`main`].

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use wismo::serve::ServeArgs;

/// The WISMO teach-in workbench.
#[derive(Parser, Debug)]
#[command(name = "wismo", version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Options of `serve`, for running without a subcommand.
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Serve the workbench (the default): `wismo serve --world space-lab --port 8080`.
    Serve(ServeArgs),
    /// Execute an operation plan headless on the simulated cell: `wismo run --plan stow-probe`.
    Run(wismo::run::RunArgs),
    /// Check rule files, or explain why a rule did (not) fire.
    Rules {
        /// What to do.
        #[command(subcommand)]
        cmd: wismo::cli_rules::RulesCommand,
    },
    #[command(flatten)]
    Cspace(wismo::cli_cspace::CspaceCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_tracing();
    let result = match cli.command {
        None => serve(cli.serve),
        Some(Command::Serve(args)) => serve(args),
        Some(Command::Run(args)) => wismo::run::run(args),
        Some(Command::Rules { cmd }) => wismo::cli_rules::run(cmd),
        Some(Command::Cspace(cmd)) => wismo::cli_cspace::run_command(cmd),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            // One line: the error and its causes, no backtrace, no panic.
            let message = format!("{err:#}").replace('\n', "; ");
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn serve(args: ServeArgs) -> anyhow::Result<ExitCode> {
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(wismo::serve::run(args))?;
    Ok(ExitCode::SUCCESS)
}

/// Logs to stderr; `RUST_LOG` overrides the default (our crates at `info`, others at `warn`).
fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("wismo=info,wismo_viz=info,warn"));
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .init();
}
