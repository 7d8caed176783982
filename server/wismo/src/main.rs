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
    Run(wismo_runtime::run::RunArgs),
    /// Check rule files, or explain why a rule did (not) fire.
    Rules {
        /// What to do.
        #[command(subcommand)]
        cmd: wismo_runtime::cli_rules::RulesCommand,
    },
    #[command(flatten)]
    Cspace(wismo_runtime::cli_cspace::CspaceCommand),
    /// Write a world's cell scene for a driver that simulates the cell (the MuJoCo cell's
    /// `--scene`): `wismo cell-scene --world space-lab --out scene.json`.
    CellScene(wismo_runtime::cli_cell::CellSceneArgs),
    /// Print where the workbench reads its files from and where it writes.
    Paths,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_tracing();
    let result = match cli.command {
        // `rules` reads only the files it is given; every other command needs the folders.
        Some(Command::Rules { cmd }) => wismo_runtime::cli_rules::run(cmd),
        command => wismo_runtime::paths::Layout::init()
            .and_then(|layout| with_folders(command, cli.serve, &layout)),
    };
    match result {
        Ok(code) => code,
        Err(err) => fail(&err),
    }
}

/// Runs `command` (the server when none is given) on the folders of `layout`.
fn with_folders(
    command: Option<Command>,
    serve_args: ServeArgs,
    layout: &wismo_runtime::paths::Layout,
) -> anyhow::Result<ExitCode> {
    match command {
        None => serve(serve_args, layout),
        Some(Command::Serve(args)) => serve(args, layout),
        Some(Command::Run(args)) => wismo_runtime::run::run(args, layout),
        Some(Command::Rules { cmd }) => wismo_runtime::cli_rules::run(cmd),
        Some(Command::Cspace(cmd)) => wismo_runtime::cli_cspace::run_command(cmd, layout),
        Some(Command::CellScene(args)) => wismo_runtime::cli_cell::run(args, layout),
        Some(Command::Paths) => print_paths(layout),
    }
}

/// One line on stderr: the error and its causes, no backtrace, no panic.
fn fail(err: &anyhow::Error) -> ExitCode {
    let message = format!("{err:#}").replace('\n', "; ");
    eprintln!("error: {message}");
    ExitCode::FAILURE
}

/// `wismo paths`: the folders of [`wismo_runtime::paths`], one `name  path` per line.
fn print_paths(layout: &wismo_runtime::paths::Layout) -> anyhow::Result<ExitCode> {
    let none = || "(none: no $HOME)".to_owned();
    let shown = |p: Option<&std::path::Path>| p.map_or_else(none, |p| p.display().to_string());
    let source = if layout.checkout {
        "checkout"
    } else {
        "shipped"
    };
    println!("files       {} ({source})", layout.root.display());
    println!(
        "ocmem       {}",
        shown(layout.cache.as_ref().map(|c| c.join("ocmem")).as_deref())
    );
    println!("recordings  {}", layout.recordings_dir().display());
    println!("learned     {}", layout.learned_dir().display());
    println!(
        "token       {}",
        shown(wismo::access::default_token_file().as_deref())
    );
    Ok(ExitCode::SUCCESS)
}

fn serve(args: ServeArgs, layout: &wismo_runtime::paths::Layout) -> anyhow::Result<ExitCode> {
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(wismo::serve::run(args, layout))?;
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
