//! Shared helpers for the workspace-level tests: paths, and a `wismo` server process started on
//! a free port.
//!
//! The CLI and browser tests spawn the real `wismo` binary from the target folder. `cargo test
//! --workspace` builds it (the `wismo` crate's own integration test depends on it); the helper
//! refuses a binary older than any of its sources (per cargo's dep-info file) rather than test
//! stale code.

// Test support: a failed setup should stop the test loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, SystemTime};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `wismo ARGS…` run in the checkout, to its end: its stdout, after checking it exited with
/// `code` (both streams in the panic if not).
pub fn wismo_out(args: &[&str], code: i32) -> String {
    let mut cmd = Command::new(wismo_bin());
    cmd.current_dir(repo_root()).args(args);
    output_of(&mut cmd, code)
}

/// `wismo ARGS… --json` run in the checkout: its JSON report, after checking it exited with
/// `code`.
pub fn wismo_json(args: &[&str], code: i32) -> serde_json::Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = wismo_out(&all, code);
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("wismo {all:?}: not JSON ({e}): {out}"))
}

/// Runs `cmd` to its end and returns its stdout, after checking it exited with `code` (both
/// streams in the panic if not).
pub fn output_of(cmd: &mut Command, code: i32) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{:?}: {e}", cmd.get_program()));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(code),
        "{:?} {:?}: {stdout}{}",
        cmd.get_program(),
        cmd.get_args().collect::<Vec<_>>(),
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The `wismo` binary of this build (`$WISMO_BIN` overrides).
///
/// Panics with instructions if it is missing or older than any source file of the server.
pub fn wismo_bin() -> PathBuf {
    if let Some(bin) = std::env::var_os("WISMO_BIN") {
        return PathBuf::from(bin);
    }
    // Test binaries live in `target/<profile>/deps/`; the `wismo` binary one folder up.
    let exe = std::env::current_exe().expect("path of the test binary");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let bin = profile_dir.join(format!("wismo{}", std::env::consts::EXE_SUFFIX));
    let built = std::fs::metadata(&bin)
        .and_then(|m| m.modified())
        .unwrap_or_else(|_| {
            panic!(
                "{} is missing: run `cargo test --workspace` (it builds the binary)",
                bin.display()
            )
        });
    if let Some(newer) = newer_source(&bin.with_extension("d"), built) {
        panic!(
            "{} is older than {}: run `cargo test --workspace` (or `cargo build -p wismo`) first",
            bin.display(),
            newer.display()
        );
    }
    bin
}

/// A source file of the binary modified after `than`, read from cargo's dep-info file
/// (`target/<profile>/wismo.d`: `target: source source …`, spaces in paths escaped).
fn newer_source(dep_info: &Path, than: SystemTime) -> Option<PathBuf> {
    let text = std::fs::read_to_string(dep_info).ok()?;
    let (_, sources) = text.split_once(": ")?;
    let mut path = String::new();
    let mut chars = sources.chars().peekable();
    let mut paths = Vec::new();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&' ') => {
                chars.next();
                path.push(' ');
            }
            ' ' | '\n' => {
                if !path.is_empty() {
                    paths.push(std::mem::take(&mut path));
                }
            }
            c => path.push(c),
        }
    }
    paths.push(path);
    paths
        .into_iter()
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .find(|p| {
            std::fs::metadata(p)
                .and_then(|m| m.modified())
                .is_ok_and(|modified| modified > than)
        })
}

/// The access token every test server runs with (`$WISMO_TOKEN` of the child).
pub const TEST_TOKEN: &str = "test-token-0123456789abcdef0123456789abcdef";

/// The request header line that carries [`TEST_TOKEN`], CRLF included.
pub fn auth_line() -> String {
    format!("Authorization: Bearer {TEST_TOKEN}\r\n")
}

/// A `wismo serve` child process; killed on drop.
pub struct Server {
    child: Child,
    /// The URL it printed, e.g. `http://127.0.0.1:41234/`.
    pub url: String,
    /// Its recordings folder (a temporary folder unless the caller chose one).
    pub recordings: PathBuf,
    _temp: Option<tempfile::TempDir>,
    /// The learned folder of its rule library when the caller named none (a fresh temporary
    /// one, so that no test reads or writes the checkout's `rules/learned/`).
    _learned: Option<tempfile::TempDir>,
    /// Its user's worlds folder when the caller named none (a fresh temporary one).
    _worlds: Option<tempfile::TempDir>,
}

impl Server {
    /// Starts `wismo serve --port 0 --world <world>` with recordings in a fresh temporary folder
    /// and waits (up to 60 s) for it to print its URL.
    pub fn start(world: &str, extra_args: &[&str]) -> Server {
        let temp = tempfile::tempdir().expect("temporary folder");
        let recordings = temp.path().to_path_buf();
        let mut server = Server::start_in(world, &recordings, extra_args);
        server._temp = Some(temp);
        server
    }

    /// A server on space-lab (no recording) whose user worlds live in a fresh temporary
    /// folder, returned so that a test can read the stored files; and the server's base URL.
    pub fn with_worlds() -> (Server, tempfile::TempDir, String) {
        let worlds = tempfile::tempdir().expect("temporary folder");
        let dir = worlds.path().display().to_string();
        let server = Server::start("space-lab", &["--no-recording", "--worlds", &dir]);
        let base = server.url.trim_end_matches('/').to_owned();
        (server, worlds, base)
    }

    /// Like [`Server::start_in`], its learned rules in `learned`: a test's own folders, read
    /// after the server has written them.
    pub fn start_learning(
        world: &str,
        recordings: &Path,
        learned: &Path,
        extra_args: &[&str],
    ) -> Server {
        let learned = learned.display().to_string();
        let mut args = vec!["--learned", learned.as_str()];
        args.extend_from_slice(extra_args);
        Server::start_in(world, recordings, &args)
    }

    /// Like [`Server::start`], recording into `recordings`.
    ///
    /// The cell runs unpaced (`--speed 0`) unless `extra_args` sets `--speed`, and the learned
    /// folder is a fresh temporary one unless `extra_args` sets `--learned`.
    pub fn start_in(world: &str, recordings: &Path, extra_args: &[&str]) -> Server {
        Server::start_from(&repo_root(), world, recordings, extra_args)
    }

    /// Like [`Server::start_in`], run from `root`: a folder holding `worlds/`, `web/` and
    /// `rules/` as a checkout does (a copy whose rule files a test may change).
    pub fn start_from(root: &Path, world: &str, recordings: &Path, extra_args: &[&str]) -> Server {
        let speed: &[&str] = if extra_args.contains(&"--speed") {
            &[]
        } else {
            &["--speed", "0"]
        };
        let learned_temp = (!extra_args.contains(&"--learned"))
            .then(|| tempfile::tempdir().expect("temporary folder"));
        let learned: Vec<String> = learned_temp
            .iter()
            .map(|t| t.path().display().to_string())
            .flat_map(|p| ["--learned".to_owned(), p])
            .collect();
        // The user's worlds in a fresh temporary folder too, unless the caller names one.
        let worlds_temp = (!extra_args.contains(&"--worlds"))
            .then(|| tempfile::tempdir().expect("temporary folder"));
        let worlds: Vec<String> = worlds_temp
            .iter()
            .map(|t| t.path().display().to_string())
            .flat_map(|p| ["--worlds".to_owned(), p])
            .collect();
        let mut child = Command::new(wismo_bin())
            .current_dir(root)
            .env("WISMO_TOKEN", TEST_TOKEN)
            .args(["serve", "--port", "0", "--world", world, "--recordings"])
            .arg(recordings)
            .args(speed)
            .args(&learned)
            .args(&worlds)
            .args(extra_args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn wismo");
        let stdout = child.stdout.take().expect("stdout");
        let url = match read_url(stdout, Duration::from_secs(60)) {
            Ok(url) => url,
            Err(e) => {
                let _ = child.kill();
                let status = child.wait();
                panic!("wismo did not start: {e} (exit: {status:?})");
            }
        };
        Server {
            child,
            url,
            recordings: recordings.to_path_buf(),
            _temp: None,
            _learned: learned_temp,
            _worlds: worlds_temp,
        }
    }

    /// The URL a user opens: the workbench with the access token in the fragment.
    pub fn page_url(&self) -> String {
        format!("{}#token={TEST_TOKEN}", self.url)
    }

    /// Sends SIGTERM (handled like Ctrl-C) and waits for the exit. Returns the exit status and
    /// the temporary recordings folder, which lives as long as the caller keeps it.
    #[cfg(unix)]
    pub fn stop(mut self) -> (std::process::ExitStatus, Option<tempfile::TempDir>) {
        let pid = self.child.id().to_string();
        let _ = Command::new("kill").args(["-TERM", &pid]).status();
        let status = self.child.wait().expect("wait for wismo");
        (status, self._temp.take())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Reads the first stdout line (`WISMO workbench on http://…/`) and keeps draining the rest
/// so the child never blocks on a full pipe.
fn read_url(stdout: ChildStdout, timeout: Duration) -> Result<String, String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(stdout).lines();
        let first = lines.next();
        let _ = tx.send(first);
        for line in lines.map_while(Result::ok) {
            println!("wismo: {line}");
        }
    });
    match rx.recv_timeout(timeout) {
        Ok(Some(Ok(line))) => line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .map(str::to_owned)
            .ok_or_else(|| format!("unexpected first line {line:?}")),
        Ok(_) => Err("stdout closed before the URL was printed".to_owned()),
        Err(_) => Err(format!("no URL within {timeout:?}")),
    }
}

/// `tests/output/`, the git-ignored folder for screenshots and other artefacts.
pub fn output_dir() -> PathBuf {
    let dir = repo_root().join("tests/output");
    std::fs::create_dir_all(&dir).expect("create tests/output");
    dir
}

/// One HTTP/1.1 request over a fresh connection (JSON body, with [`TEST_TOKEN`]): the status and
/// the JSON answer (`null` if the answer is empty or not JSON).
pub async fn http(method: &str, url: &str, body: &str) -> (u16, serde_json::Value) {
    http_with(method, url, &auth_line(), body).await
}

/// Like [`http`], with `extra_headers` (each line ending in CRLF) instead of the token.
pub async fn http_with(
    method: &str,
    url: &str,
    extra_headers: &str,
    body: &str,
) -> (u16, serde_json::Value) {
    http_raw(
        method,
        url,
        extra_headers,
        "application/json",
        body.as_bytes(),
    )
    .await
}

/// One HTTP/1.1 request over a fresh connection with a body of any type (`extra_headers`: each
/// line ending in CRLF): the status and the JSON answer (`null` if empty or not JSON).
pub async fn http_raw(
    method: &str,
    url: &str,
    extra_headers: &str,
    content_type: &str,
    body: &[u8],
) -> (u16, serde_json::Value) {
    use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
    let url: axum::http::Uri = url.parse().unwrap();
    let host = url.authority().unwrap().as_str().to_owned();
    let mut stream = tokio::net::TcpStream::connect(&host).await.unwrap();
    let head = format!(
        "{method} {} HTTP/1.1\r\nHost: {host}\r\nContent-Type: {content_type}\r\n{extra_headers}Content-Length: {}\r\nConnection: close\r\n\r\n",
        url.path_and_query().map_or("/", |p| p.as_str()),
        body.len()
    );
    stream.write_all(head.as_bytes()).await.unwrap();
    stream.write_all(body).await.unwrap();
    let mut out = Vec::new();
    stream.read_to_end(&mut out).await.unwrap();
    let (status, body) = split_response(&out);
    (
        status,
        serde_json::from_str(body.trim()).unwrap_or(serde_json::Value::Null),
    )
}

/// One HTTP/1.1 request with the test token on a fresh connection to the server at `base`
/// (`http://host:port/…`; `path` from the root): the response read to its end, or the IO error
/// (the server died, or no answer within `timeout`).
pub fn request_blocking(
    base: &str,
    method: &str,
    path: &str,
    content_type: &str,
    body: &str,
    timeout: Duration,
) -> std::io::Result<Vec<u8>> {
    use std::io::{Read as _, Write as _};
    let host = base
        .trim_start_matches("http://")
        .split('/')
        .next()
        .unwrap_or_default();
    let mut stream = std::net::TcpStream::connect(host)?;
    stream.set_read_timeout(Some(timeout))?;
    let request = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: {content_type}\r\n\
         {}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        auth_line(),
        body.len()
    );
    stream.write_all(request.as_bytes())?;
    let mut out = Vec::new();
    stream.read_to_end(&mut out)?;
    Ok(out)
}

/// An HTTP/1.1 response read to its end: the status (0 if there is none) and the body text.
pub fn split_response(raw: &[u8]) -> (u16, String) {
    let text = String::from_utf8_lossy(raw);
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    (status, body.to_owned())
}

/// `POST /api/plans` of `plan` on the server at `base` (no trailing slash), which must create
/// a session (201): the answer.
pub async fn post_plan(base: &str, plan: &serde_json::Value) -> serde_json::Value {
    let (status, created) = http("POST", &format!("{base}/api/plans"), &plan.to_string()).await;
    assert_eq!(status, 201, "POST /api/plans {plan}: {created}");
    created
}

/// Polls `GET /api/sessions/{id}` on the server at `base` until the session is neither
/// running nor paused (at most 180 s): its last document.
pub async fn wait_final(base: &str, id: u64) -> serde_json::Value {
    let deadline = std::time::Instant::now() + Duration::from_secs(180);
    loop {
        let (_, v) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        if !matches!(v["state"].as_str(), Some("running" | "paused")) {
            return v;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the session did not end: {v}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Entity paths of all data in an `.rrd` file.
pub fn rrd_entities(rrd: &Path) -> std::collections::BTreeSet<String> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let file = BufReader::new(std::fs::File::open(rrd).unwrap());
    let mut paths = std::collections::BTreeSet::new();
    for msg in DecoderApp::decode_lazy(file) {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            paths.insert(chunk.entity_path().to_string());
        }
    }
    paths
}

/// Runs `tests/browser/<script>` with node against `server` (headless Debian Chromium through
/// `playwright-core`): `WISMO_URL` is the page URL with the token, `WISMO_TOKEN` the token,
/// screenshots go to [`output_dir`]. Panics with instructions if node, Chromium or
/// `playwright-core` is missing, and if the script fails.
pub fn run_browser_script(script: &str, server: &Server) {
    run_browser_script_with(script, server, &[]);
}

/// [`run_browser_script`] with more environment variables for the script.
pub fn run_browser_script_with(script: &str, server: &Server, env: &[(&str, &str)]) {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".to_owned());
    let node = Command::new("node").arg("--version").output();
    assert!(
        node.as_ref().is_ok_and(|o| o.status.success()),
        "node is missing ({node:?}): run .ci/run or install nodejs"
    );
    assert!(
        Path::new(&chromium).exists(),
        "{chromium} is missing: run .ci/run or `apt-get install chromium`"
    );
    let browser_dir = repo_root().join("tests/browser");
    assert!(
        browser_dir.join("node_modules/playwright-core").is_dir(),
        "playwright-core is missing: run `npm ci` in tests/browser (or .ci/run)"
    );
    let status = Command::new("node")
        .arg(browser_dir.join(script))
        .current_dir(repo_root())
        .env("WISMO_URL", server.page_url())
        .env("WISMO_TOKEN", TEST_TOKEN)
        .env("WISMO_OUTPUT_DIR", output_dir())
        .env("CHROMIUM", &chromium)
        .envs(env.iter().copied())
        .status()
        .expect("run node");
    assert!(
        status.success(),
        "{script} failed ({status}, {env:?}); see its output above"
    );
}

/// The one session's recording in `dir` (the live recording of the one session that ran:
/// `<session>.live.rrd`), else the one `.rrd` (the server run's).
pub fn find_rrd(dir: &Path) -> PathBuf {
    let mut rrds: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rrd"))
        .collect();
    rrds.sort();
    let live = |p: &PathBuf| {
        p.file_name()
            .and_then(|f| wismo_runtime::store::live_file_session(&f.to_string_lossy()).map(|_| ()))
            .is_some()
    };
    rrds.iter()
        .find(|p| live(p))
        .or(rrds.first())
        .cloned()
        .unwrap_or_else(|| panic!("no .rrd in {}", dir.display()))
}

/// The workbench router in this process on `space-lab` with the whole rule library (the
/// handling rules and an empty learned folder of its own), recordings in a temporary folder,
/// no Rerun thread, and [`TEST_TOKEN`]; `viewer` embeds the web viewer's files.
pub fn in_process_app(viewer: bool) -> axum::Router {
    // The folders live as long as the test process: the router may be used until it ends.
    let scratch = Box::leak(Box::new(tempfile::tempdir().expect("temporary folder")));
    in_process_app_in(scratch.path(), viewer)
}

/// Sends one request to an in-process router (with the test token, a JSON body if given)
/// and returns the status and the JSON answer (`Null` for an empty body).
pub async fn call_app(
    app: &axum::Router,
    method: &str,
    uri: &str,
    body: Option<serde_json::Value>,
) -> (u16, serde_json::Value) {
    use tower::ServiceExt as _;
    let request = axum::http::Request::builder()
        .method(method)
        .uri(uri)
        .header(
            axum::http::header::AUTHORIZATION,
            format!("Bearer {TEST_TOKEN}"),
        )
        .header(axum::http::header::CONTENT_TYPE, "application/json")
        .body(body.map_or_else(axum::body::Body::empty, |b| {
            axum::body::Body::from(b.to_string())
        }))
        .expect("request");
    let response = app.clone().oneshot(request).await.expect("answer");
    let status = response.status().as_u16();
    let bytes = axum::body::to_bytes(response.into_body(), 16 * 1024 * 1024)
        .await
        .expect("body");
    let value = if bytes.is_empty() {
        serde_json::Value::Null
    } else {
        serde_json::from_slice(&bytes)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&bytes)))
    };
    (status, value)
}

/// The names of the learned rules in a `GET /api/rules` answer.
pub fn learned_rule_names(rules: &serde_json::Value) -> Vec<String> {
    rules["rules"]
        .as_array()
        .expect("rules")
        .iter()
        .filter(|r| r["origin"] == "learned")
        .filter_map(|r| r["name"].as_str().map(str::to_owned))
        .collect()
}

/// [`in_process_app`] with its learned folder (`<dir>/learned`), recordings
/// (`<dir>/recordings`) and the user's worlds (`<dir>/worlds`) in `dir`, which must outlive the router: a test may put learned rules
/// there first and read what the server saved.
pub fn in_process_app_in(dir: &Path, viewer: bool) -> axum::Router {
    let root = repo_root();
    let world = wismo_runtime::load_world(&root.join("worlds/space-lab")).expect("load space-lab");
    let library =
        wismo_runtime::RuleLibrary::load(&root.join("rules/handling"), &dir.join("learned"))
            .expect("rule library");
    let store =
        wismo_runtime::Store::open(dir.join("recordings"), None, "session-test", world.name())
            .expect("recordings store");
    wismo::router(
        wismo_runtime::AppState::new(wismo_runtime::AppParts {
            world,
            viz: wismo_viz::VizHandle::disabled(),
            viewer: viewer.then(|| wismo_viz::ViewerAssets::load().expect("viewer assets")),
            web_dir: root.join("web"),
            session: "session-test".to_owned(),
            library,
            store,
            shipped_worlds: root.join("worlds"),
            user_worlds: Some(dir.join("worlds")),
            tables_dir: None,
        }),
        wismo::Access::new(TEST_TOKEN, false),
    )
}

/// The session `name`'s entry of a `GET /api/recordings` listing.
pub fn listed_recording<'a>(list: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    list["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("{name} not listed: {list}"))
}

/// The instruction logs (`*.log`) in `dir`, as text, in the order of their first lines (each
/// log's first record names its session and when it started).
pub fn instruction_logs(dir: &Path) -> Vec<String> {
    let mut logs: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "log"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap())
        .collect();
    logs.sort_by_key(|text| text.lines().next().map(str::to_owned));
    logs
}

/// Checks the instruction logs of a server's sessions: `sessions` of them, each finished,
/// with one accepted proposal among them all.
pub fn check_logs_with_one_accept(dir: &Path, sessions: usize) {
    let logs = instruction_logs(dir);
    assert_eq!(logs.len(), sessions, "one instruction log per session");
    assert!(
        logs.iter().all(|text| text.contains("finished")),
        "{logs:#?}"
    );
    assert_eq!(
        logs.iter()
            .filter(|text| text.contains(r#""type":"accepted""#))
            .count(),
        1,
        "one accept: {logs:#?}"
    );
}

/// The machine the tests share. The workspace-level tests are one test binary whose tests run
/// on parallel threads; a test whose assertion races the server's clock (an obstacle dropped
/// mid-motion in real time, twenty clients of the load test, the MuJoCo cell's own clock)
/// holds the machine [`alone`], every other test holds it [`shared`]. The Chromium and kill -9
/// tests share it: they are slower beside another test (the viewer draws in software) but
/// assert nothing about time, and their waits are generous. A test waiting to be alone lets
/// no new test start, so it waits only for the running ones.
struct Machine {
    state: std::sync::Mutex<MachineState>,
    changed: std::sync::Condvar,
}

struct MachineState {
    sharing: usize,
    alone: bool,
    waiting_alone: usize,
}

static MACHINE: Machine = Machine {
    state: std::sync::Mutex::new(MachineState {
        sharing: 0,
        alone: false,
        waiting_alone: 0,
    }),
    changed: std::sync::Condvar::new(),
};

impl Machine {
    fn lock(&self) -> std::sync::MutexGuard<'_, MachineState> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn wait<'a>(
        &self,
        g: std::sync::MutexGuard<'a, MachineState>,
    ) -> std::sync::MutexGuard<'a, MachineState> {
        self.changed
            .wait(g)
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The machine held by one test with others beside it; released when dropped.
#[must_use = "the machine is released when this is dropped"]
pub struct Shared {
    _held: Held,
}

/// The machine held by one test alone; released when dropped (also when the test panics).
#[must_use = "the machine is released when this is dropped"]
pub struct Alone {
    _held: Held,
}

/// When a test asked for the machine and when it got it. Dropped after the machine is
/// released, it prints one line on stderr saying how long the test waited and ran, so a log
/// shows where the suite's time goes.
struct Held {
    how: &'static str,
    asked: std::time::Instant,
    got: std::time::Instant,
}

impl Held {
    fn since(how: &'static str, asked: std::time::Instant) -> Held {
        Held {
            how,
            asked,
            got: std::time::Instant::now(),
        }
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        let thread = std::thread::current();
        eprintln!(
            "suite: {} ran {} {:.1} s after waiting {:.1} s",
            thread.name().unwrap_or("?"),
            self.how,
            self.got.elapsed().as_secs_f64(),
            (self.got - self.asked).as_secs_f64()
        );
    }
}

/// Holds the machine beside the other shared tests (the first line of such a test).
pub fn shared() -> Shared {
    let asked = std::time::Instant::now();
    let mut g = MACHINE.lock();
    while g.alone || g.waiting_alone > 0 {
        g = MACHINE.wait(g);
    }
    g.sharing += 1;
    Shared {
        _held: Held::since("shared", asked),
    }
}

/// Holds the machine alone: waits for the running tests to end (the first line of a test whose
/// assertion races the server's clock).
pub fn alone() -> Alone {
    let asked = std::time::Instant::now();
    let mut g = MACHINE.lock();
    g.waiting_alone += 1;
    while g.alone || g.sharing > 0 {
        g = MACHINE.wait(g);
    }
    g.waiting_alone -= 1;
    g.alone = true;
    Alone {
        _held: Held::since("alone", asked),
    }
}

impl Drop for Shared {
    fn drop(&mut self) {
        MACHINE.lock().sharing -= 1;
        MACHINE.changed.notify_all();
    }
}

impl Drop for Alone {
    fn drop(&mut self) {
        MACHINE.lock().alone = false;
        MACHINE.changed.notify_all();
    }
}
