//! `wismo serve`: load a world, start the visualisation and the HTTP server.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::Context as _;
use wismo_viz::{GrpcConfig, ViewerAssets, Viz, VizConfig};

use wismo_runtime::paths::Layout;
use wismo_runtime::session_id;
use wismo_runtime::state::{AppParts, AppState};

/// Options of `wismo serve` (also accepted without the subcommand).
#[derive(clap::Args, Clone, Debug)]
pub struct ServeArgs {
    /// The world to load: a folder name in `worlds/` (the checkout's, else the shipped ones), or
    /// a path to a world folder or file.
    #[arg(long, default_value = "space-lab", value_name = "NAME|PATH")]
    pub world: String,
    /// HTTP port; 0 picks a free one (the URL is printed).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on. Loopback by default: the workbench controls a robot.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    pub bind: IpAddr,
    /// Also accept requests that name the workbench by this host name (repeatable): for a
    /// server reached by a name other than localhost or its bound address. Requests naming any
    /// other host are refused (a page elsewhere cannot read the cell through DNS rebinding).
    #[arg(long = "allowed-host", value_name = "NAME")]
    pub allowed_hosts: Vec<String>,
    /// Port of the in-process Rerun gRPC server the embedded viewer streams from; 0 picks one.
    #[arg(long, default_value_t = 0)]
    pub grpc_port: u16,
    /// How much of the live stream the gRPC server keeps for viewers that connect later, in
    /// MiB. Past it the oldest rows are dropped; the stream sends what the cell looks like now
    /// every few seconds, so a late viewer still sees the cell as it is.
    #[arg(long, default_value_t = 512, value_name = "MIB", value_parser = clap::value_parser!(u64).range(8..=65536))]
    pub live_history_mib: u64,
    /// Folder for session recordings (`<session>.rrd`) and instruction logs; default the
    /// checkout's `recordings/`, else `$XDG_DATA_HOME/wismo/recordings`.
    #[arg(long, value_name = "DIR")]
    pub recordings: Option<PathBuf>,
    /// Folder of your worlds (created and edited on the page or over `/api/worlds`); default
    /// `$XDG_DATA_HOME/wismo/worlds` (`~/.local/share/wismo/worlds`), never inside the checkout
    /// unless named here.
    #[arg(long, value_name = "DIR")]
    pub worlds: Option<PathBuf>,
    /// Do not write a recording (the live stream still runs).
    #[arg(long)]
    pub no_recording: bool,
    /// Folder of learned rules, part of the one rule library every session uses; default the
    /// checkout's `rules/learned/`, else `$XDG_DATA_HOME/wismo/rules/learned`.
    #[arg(long, value_name = "DIR")]
    pub learned: Option<PathBuf>,
    /// Serve the browser pages from this folder instead of the checkout's or the shipped
    /// `web/` (for working on the pages).
    #[arg(long, value_name = "DIR")]
    pub web: Option<PathBuf>,
    /// Speed of the simulated cell: simulated seconds per second. 1 is real time (watch the arm
    /// and put boxes in its way); 0 runs as fast as the CPU allows.
    #[arg(long, default_value_t = 1.0, value_name = "FACTOR", value_parser = parse_speed)]
    pub speed: f64,
    /// Drive this robot controller instead of the in-process simulator: a driver speaking the
    /// driver protocol (PROTOCOL.md) at `ws://HOST:PORT/…` — a ROS 2 bridge, a vendor's
    /// driver, the MuJoCo cell of `tests/mujoco/`. Sessions in the server's world run on it.
    #[arg(long, value_name = "URL")]
    pub controller: Option<String>,
    /// The access token's file (created at first start, owner-only); `$WISMO_TOKEN` overrides.
    /// Default `$XDG_CONFIG_HOME/wismo/token` or `~/.config/wismo/token`.
    #[arg(long, value_name = "PATH")]
    pub token_file: Option<PathBuf>,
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
pub async fn run(args: ServeArgs, layout: &Layout) -> anyhow::Result<()> {
    let root = layout.root.clone();
    let web_dir = match &args.web {
        Some(dir) if !dir.join("index.html").is_file() => {
            anyhow::bail!("--web {}: no index.html in that folder", dir.display())
        }
        Some(dir) => dir.clone(),
        None => root.join("web"),
    };
    let user_worlds = args.worlds.clone().or_else(|| layout.user_worlds_dir());
    // `--world` names a shipped world, one of the user's, or a path.
    let world_path = match wismo_robot::World::locate(&args.world, &root.join("worlds")) {
        Ok(p) => p,
        Err(e) => match user_worlds
            .as_deref()
            .and_then(|u| wismo_robot::World::locate(&args.world, u).ok())
        {
            Some(p) => p,
            None => return Err(e.into()),
        },
    };
    let world = layout.load_world(&world_path)?;
    let learned_dir = args.learned.clone().unwrap_or_else(|| layout.learned_dir());
    let library =
        wismo_runtime::library::RuleLibrary::load(&root.join("rules/handling"), &learned_dir)
            .map_err(|e| anyhow::anyhow!("{e}"))?;

    let token_file = args
        .token_file
        .clone()
        .or_else(crate::access::default_token_file)
        .context("no token file: set $WISMO_TOKEN, $HOME or --token-file")?;
    let (token, token_source) =
        crate::access::load_or_create_token(std::env::var("WISMO_TOKEN").ok(), &token_file)?;
    let loopback = args.bind.is_loopback();
    if !loopback && token.len() < crate::access::MIN_TOKEN_LEN {
        anyhow::bail!(
            "refusing to listen on {} (not loopback) with a token of {} characters: use at \
             least {} (the generated token has 64)",
            args.bind,
            token.len(),
            crate::access::MIN_TOKEN_LEN
        );
    }
    let access =
        crate::access::Access::new(token, !loopback).allow_hosts(args.bind, &args.allowed_hosts);

    // Bind before anything else starts, so that "port in use" fails fast and leaves no
    // empty recording behind.
    let addr = SocketAddr::new(args.bind, args.port);
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .with_context(|| format!("cannot listen on {addr}"))?;
    let local = listener
        .local_addr()
        .context("cannot read the listening address")?;

    let session = session_id::new_session_id();
    let recordings_dir = args
        .recordings
        .clone()
        .unwrap_or_else(|| layout.recordings_dir());
    let recording_path = if args.no_recording {
        None
    } else {
        Some(session_id::reserve_recording(&recordings_dir, &session)?)
    };
    let store = wismo_runtime::store::Store::open(
        recordings_dir,
        recording_path.clone(),
        &session,
        world.name(),
    )?;
    let viz = Viz::spawn(VizConfig {
        application_id: "wismo".to_owned(),
        recording_name: session.clone(),
        grpc: Some(GrpcConfig {
            bind_ip: args.bind,
            port: args.grpc_port,
            memory_limit_bytes: args.live_history_mib * 1024 * 1024,
        }),
        recording_path,
    })?;
    let viewer = ViewerAssets::load()?;

    let state = AppState::new(AppParts {
        world,
        viz,
        viewer: Some(viewer),
        web_dir: web_dir.clone(),
        session,
        library,
        store,
        shipped_worlds: root.join("worlds"),
        user_worlds,
        tables_dir: layout.tables_dir(),
    });
    state.set_pace((args.speed > 0.0).then_some(args.speed));
    state.set_controller(args.controller.clone());
    state.warm_up();
    wismo_runtime::library::watch(state.library(), std::time::Duration::from_secs(1));
    let url = http_url(local);
    // The first line on stdout is the URL; the browser test reads it.
    println!("WISMO workbench on {url}");
    match token_source {
        // The page takes the token from the fragment, which browsers never send to a server.
        crate::access::TokenSource::Generated | crate::access::TokenSource::File => {
            println!("  open       {url}#token={}", access.token());
            if token_source == crate::access::TokenSource::Generated {
                println!(
                    "  token      new, saved in {} (owner only)",
                    token_file.display()
                );
            }
        }
        crate::access::TokenSource::Environment => {
            println!("  open       {url}#token=$WISMO_TOKEN");
        }
    }
    if !loopback {
        println!("  access     not loopback: reads need the token too");
    }
    println!("  world      {}", world_path.display());
    if layout.checkout {
        println!("  files      the checkout {}", root.display());
    } else {
        println!("  files      shipped, unpacked in {}", root.display());
    }
    if args.web.is_some() {
        println!("  pages      {}", web_dir.display());
    }
    println!("  learned    {}", learned_dir.display());
    if let Some(rec) = state.store().recording() {
        println!("  recording  {}", rec.display());
    }
    if let Some(grpc) = &state.viz_dto().grpc_url {
        println!("  live data  {grpc}");
    }

    let app = crate::router(state.clone(), access);
    serve_http(listener, app).await;
    tracing::info!("shutting down");
    // The journal says "ended" only once everything logged so far is in the recording.
    if state.viz().recording_path().is_some() {
        let viz = state.viz().clone();
        let flushed = tokio::task::spawn_blocking(move || {
            viz.flush_blocking(std::time::Duration::from_secs(10))
        })
        .await;
        if !matches!(flushed, Ok(Ok(()))) {
            tracing::warn!("the recording could not be flushed before shutdown");
        }
        state.store().end()?;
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

/// How long a client may take to send a request's headers.
pub const HEADER_READ_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);
/// Largest request head (request line and headers) read.
pub const MAX_HEADER_BYTES: usize = 16 * 1024;

/// Accepts connections until Ctrl-C or SIGTERM. Each is served by hyper with a header-read
/// timeout and a bounded header buffer (`axum::serve` sets neither), upgrades included.
async fn serve_http(listener: tokio::net::TcpListener, app: axum::Router) {
    use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
    use tower::ServiceExt as _;

    let mut builder = hyper_util::server::conn::auto::Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(HEADER_READ_TIMEOUT)
        .max_buf_size(MAX_HEADER_BYTES.max(8192));
    builder
        .http2()
        .timer(TokioTimer::new())
        .max_header_list_size(MAX_HEADER_BYTES as u32);
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        let (stream, _peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(conn) => conn,
                Err(e) => {
                    // Out of file descriptors and the like: wait a little, keep serving.
                    tracing::warn!("accept failed: {e}");
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => return,
        };
        // Events are small messages sent as they happen: Nagle's algorithm would hold one back
        // until the client acknowledges the one before (its delayed ACK: 40 ms here).
        if let Err(e) = stream.set_nodelay(true) {
            tracing::debug!("TCP_NODELAY not set: {e}");
        }
        let service = hyper_util::service::TowerToHyperService::new(app.clone().map_request(
            |r: axum::http::Request<hyper::body::Incoming>| r.map(axum::body::Body::new),
        ));
        let builder = builder.clone();
        tokio::spawn(async move {
            // A client that goes away mid-request is no error of ours.
            let _ = builder
                .serve_connection_with_upgrades(TokioIo::new(stream), service)
                .await;
        });
    }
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
