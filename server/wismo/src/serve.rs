//! `wismo serve`: load a world, start the visualisation and the HTTP server.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::Context as _;
use wismo_viz::{GrpcConfig, ViewerAssets, Viz, VizConfig};

use crate::state::{AppParts, AppState};
use crate::{paths, session};

/// Options of `wismo serve` (also accepted without the subcommand).
#[derive(clap::Args, Clone, Debug)]
pub struct ServeArgs {
    /// The world to load: a folder name in `worlds/`, or a path to a world folder or file.
    #[arg(long, default_value = "space-lab", value_name = "NAME|PATH")]
    pub world: String,
    /// HTTP port; 0 picks a free one (the URL is printed).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on. Loopback by default: the workbench controls a robot.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    pub bind: IpAddr,
    /// Port of the in-process Rerun gRPC server the embedded viewer streams from; 0 picks one.
    #[arg(long, default_value_t = 0)]
    pub grpc_port: u16,
    /// Folder for session recordings (`<session>.rrd`); default `recordings/` of the project.
    #[arg(long, value_name = "DIR")]
    pub recordings: Option<PathBuf>,
    /// Do not write a recording (the live stream still runs).
    #[arg(long)]
    pub no_recording: bool,
    /// Folder of learned rules that teaching reads and writes; default `rules/learned/`.
    #[arg(long, value_name = "DIR")]
    pub learned: Option<PathBuf>,
    /// Speed of the simulated cell: simulated seconds per second. 1 is real time (watch the arm
    /// and put boxes in its way); 0 runs as fast as the CPU allows.
    #[arg(long, default_value_t = 1.0, value_name = "FACTOR", value_parser = parse_speed)]
    pub speed: f64,
}

fn parse_speed(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|e| format!("{s:?} is not a number: {e}"))?;
    if v.is_finite() && (0.0..=1000.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{s} is outside 0..=1000"))
    }
}

/// Runs the server until Ctrl-C or SIGTERM.
pub async fn run(args: ServeArgs) -> anyhow::Result<()> {
    let root = paths::project_root();
    let world_path = wismo_robot::World::locate(&args.world, &root.join("worlds"))?;
    let world = crate::convert::load_world(&world_path)?;
    let rule_dirs: Vec<std::path::PathBuf> = crate::rulebase::DEFAULT_RULE_DIRS
        .iter()
        .map(|d| root.join(d))
        .collect();
    let rules = crate::rulebase::load_rule_dirs(&rule_dirs)
        .map_err(|d| anyhow::anyhow!("rule base: {}", d.join("; ")))?;

    // Bind before anything else starts, so that "port in use" fails fast and leaves no
    // empty recording behind.
    let addr = SocketAddr::new(args.bind, args.port);
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .with_context(|| format!("cannot listen on {addr}"))?;
    let local = listener
        .local_addr()
        .context("cannot read the listening address")?;

    let session = session::new_session_id();
    let recording_path = if args.no_recording {
        None
    } else {
        let dir = args
            .recordings
            .clone()
            .unwrap_or_else(|| root.join("recordings"));
        Some(session::reserve_recording(&dir, &session)?)
    };
    if let Some(path) = &recording_path {
        crate::activity::begin(path, &session, world.name())?;
    }
    let viz = Viz::spawn(VizConfig {
        application_id: "wismo".to_owned(),
        recording_name: session.clone(),
        grpc: Some(GrpcConfig {
            bind_ip: args.bind,
            port: args.grpc_port,
            ..GrpcConfig::loopback_auto()
        }),
        recording_path,
    })?;
    let viewer = ViewerAssets::load()?;

    let state = AppState::new(AppParts {
        world,
        viz,
        viewer: Some(viewer),
        web_dir: root.join("web"),
        session,
        rules: std::sync::Arc::new(rules),
    });
    state
        .sessions()
        .set_pace((args.speed > 0.0).then_some(args.speed));
    if let Some(dir) = &args.learned {
        state.teach().set_learned_dir(dir.clone());
    }
    let url = http_url(local);
    // The first line on stdout is the URL; the browser test reads it.
    println!("WISMO workbench on {url}");
    println!("  world      {}", world_path.display());
    if let Some(rec) = &state.viz_dto().recording {
        println!("  recording  {rec}");
    }
    if let Some(grpc) = &state.viz_dto().grpc_url {
        println!("  live data  {grpc}");
    }

    let app = crate::router(state.clone());
    axum::serve(listener, app)
        .with_graceful_shutdown(shutdown_signal())
        .await
        .context("the HTTP server failed")?;
    tracing::info!("shutting down");
    // The journal says "ended" only once everything logged so far is in the recording.
    if let Some(path) = state.viz().recording_path() {
        let viz = state.viz().clone();
        let flushed = tokio::task::spawn_blocking(move || {
            viz.flush_blocking(std::time::Duration::from_secs(10))
        })
        .await;
        if !matches!(flushed, Ok(Ok(()))) {
            tracing::warn!("the recording could not be flushed before shutdown");
        }
        crate::activity::end(path)?;
    }
    Ok(())
}

/// The URL to open for a listening address (loopback for an unspecified bind address).
fn http_url(addr: SocketAddr) -> String {
    let host = if addr.ip().is_unspecified() {
        IpAddr::from([127, 0, 0, 1])
    } else {
        addr.ip()
    };
    format!("http://{}/", SocketAddr::new(host, addr.port()))
}

async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut sig) => {
                sig.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {}
        () = terminate => {}
    }
}
