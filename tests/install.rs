//! The `wismo` binary stands alone: copied into an empty folder and run from another one, with
//! `HOME` and the XDG folders pointing at empty temporary folders, it serves the page, the
//! world and a plan from the files embedded in it, writes its caches, recordings and token
//! where the README says, and writes nothing into the checkout it was built from.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader, Read as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime};

use serde_json::{Value, json};
use wismo_tests::{output_of, repo_root, split_response, wismo_bin};

/// The checkout's folders the binary could write to if it looked for them.
const WATCHED: &[&str] = &["worlds", "rules", "web", "recordings"];

/// Every file and folder under the watched folders of the checkout, with size and mtime.
fn snapshot(root: &Path) -> BTreeMap<PathBuf, (u64, SystemTime)> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeMap<PathBuf, (u64, SystemTime)>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let meta = entry.metadata().unwrap();
            out.insert(
                path.strip_prefix(root).unwrap().to_path_buf(),
                (meta.len(), meta.modified().unwrap()),
            );
            if meta.is_dir() {
                walk(&path, root, out);
            }
        }
    }
    let mut out = BTreeMap::new();
    for d in WATCHED {
        let dir = root.join(d);
        if let Ok(meta) = std::fs::metadata(&dir) {
            out.insert(PathBuf::from(d), (meta.len(), meta.modified().unwrap()));
        }
        walk(&dir, root, &mut out);
    }
    out
}

/// A fresh install: the binary alone in `bin/`, an empty working folder, and empty `HOME` and
/// XDG folders.
struct Install {
    temp: tempfile::TempDir,
    bin: PathBuf,
}

impl Install {
    fn new() -> Install {
        let temp = tempfile::tempdir().unwrap();
        for d in ["bin", "work", "home", "cache", "data", "config"] {
            std::fs::create_dir(temp.path().join(d)).unwrap();
        }
        let bin = temp.path().join("bin/wismo");
        // A hard link is the same bytes as a copy, without copying a debug binary of hundreds
        // of megabytes; another file system gets a copy.
        if std::fs::hard_link(wismo_bin(), &bin).is_err() {
            std::fs::copy(wismo_bin(), &bin).unwrap();
        }
        Install { temp, bin }
    }

    fn dir(&self, name: &str) -> PathBuf {
        self.temp.path().join(name)
    }

    /// The binary, run from `work/` with nothing inherited that names a folder of ours.
    fn command(&self, xdg: bool) -> Command {
        let mut cmd = Command::new(&self.bin);
        cmd.current_dir(self.dir("work"))
            .env("HOME", self.dir("home"))
            .env_remove("WISMO_TOKEN")
            .env_remove("WISMO_BIN");
        for (var, dir) in [
            ("XDG_CACHE_HOME", "cache"),
            ("XDG_DATA_HOME", "data"),
            ("XDG_CONFIG_HOME", "config"),
        ] {
            if xdg {
                cmd.env(var, self.dir(dir));
            } else {
                cmd.env_remove(var);
            }
        }
        cmd
    }
}

/// Every file under `dir`, relative to it.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

/// One HTTP/1.1 request (JSON body, `token` as bearer): status and body text.
fn request(method: &str, url: &str, token: &str, body: &str) -> (u16, String) {
    let rest = url.strip_prefix("http://").unwrap();
    let (host, path) = rest.split_once('/').unwrap();
    let mut stream = std::net::TcpStream::connect(host).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    write!(
        stream,
        "{method} /{path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {token}\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut out = Vec::new();
    stream.read_to_end(&mut out).unwrap();
    // The pages are small; a chunked body is not expected from the static file server.
    split_response(&out)
}

fn json_of(url: &str, token: &str, method: &str, body: &str) -> (u16, Value) {
    let (status, text) = request(method, url, token, body);
    let value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"));
    (status, value)
}

/// `wismo serve` of an [`Install`]: its URL and the token it generated.
struct Served {
    child: Child,
    url: String,
    token: String,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn serve(install: &Install) -> Served {
    let mut child = install
        .command(true)
        .args(["serve", "--port", "0", "--speed", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            println!("wismo: {line}");
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    let (mut url, mut token) = (None, None);
    while url.is_none() || token.is_none() {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .expect("wismo printed its URL and token");
        if let Some(rest) = line.strip_prefix("WISMO workbench on ") {
            url = Some(rest.trim().trim_end_matches('/').to_owned());
        } else if let Some((_, t)) = line.split_once("#token=") {
            token = Some(t.trim().to_owned());
        }
    }
    Served {
        child,
        url: url.unwrap(),
        token: token.unwrap(),
    }
}

#[test]
fn the_binary_alone_serves_the_page_the_world_and_a_plan_and_leaves_the_checkout_alone() {
    let _machine = wismo_tests::shared();
    let checkout = repo_root().canonicalize().unwrap();
    let before = snapshot(&checkout);
    let install = Install::new();
    let mut server = serve(&install);
    let (url, token) = (server.url.clone(), server.token.clone());

    // The pages: byte for byte the checkout's, though the checkout is nowhere in sight.
    for (path, file) in [("/", "index.html"), ("/teach.html", "teach.html")] {
        let (status, body) = request("GET", &format!("{url}{path}"), &token, "");
        assert_eq!(status, 200, "GET {path}: {body}");
        let shipped = std::fs::read_to_string(checkout.join("web").join(file)).unwrap();
        assert_eq!(body, shipped, "GET {path}");
    }
    let (status, _) = request("GET", &format!("{url}/viewer/"), &token, "");
    assert_eq!(status, 200, "the embedded Rerun viewer");

    // The world, its robot and its plans.
    let (status, world) = json_of(&format!("{url}/api/world"), &token, "GET", "");
    assert_eq!(status, 200, "{world}");
    assert_eq!(world["name"], "space-lab", "{world}");
    let text = world.to_string();
    for needle in ["probe_1", "freezer"] {
        assert!(text.contains(needle), "world mentions {needle}");
    }

    // A plan runs to its goal on the shipped rules.
    let plan =
        json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}]});
    let (status, created) = json_of(
        &format!("{url}/api/plans"),
        &token,
        "POST",
        &plan.to_string(),
    );
    assert_eq!(status, 201, "{created}");
    let id = created["session"].as_u64().unwrap();
    let deadline = Instant::now() + Duration::from_secs(180);
    let done = loop {
        let (status, v) = json_of(&format!("{url}/api/sessions/{id}"), &token, "GET", "");
        assert_eq!(status, 200, "{v}");
        if !matches!(v["state"].as_str(), Some("running" | "paused")) {
            break v;
        }
        assert!(Instant::now() < deadline, "the plan did not finish: {v}");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(done["state"], "completed", "{done}");
    assert_eq!(done["symbolic_state"]["probe_1.location"], "freezer");

    // A clean stop (the journal says so only after the recording is flushed).
    let pid = server.child.id().to_string();
    let stopped = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(stopped.success());
    let status = server.child.wait().unwrap();
    assert!(status.success(), "{status:?}");

    // Everything it wrote is where the README says, and nothing is anywhere else.
    let cache = files_under(&install.dir("cache"));
    let assets = format!("wismo/assets/{}/", wismo_runtime::assets::folder_name());
    assert!(
        cache.contains(&format!("{assets}web/index.html"))
            && cache.contains(&format!("{assets}worlds/space-lab/world.json"))
            && cache.contains(&format!("{assets}rules/handling/pick.rules")),
        "the shipped files unpacked in the cache folder: {cache:?}"
    );
    assert!(
        cache
            .iter()
            .any(|f| f.starts_with("wismo/ocmem/ocmem-") && f.ends_with(".bin")),
        "OCMEM tables in the cache folder: {cache:?}"
    );
    assert!(
        !cache.iter().any(|f| f.contains("/cache/")),
        "no table beside a world: {cache:?}"
    );
    let data = files_under(&install.dir("data"));
    assert!(
        data.iter()
            .any(|f| f.starts_with("wismo/recordings/session-") && f.ends_with(".rrd")),
        "the recording in the data folder: {data:?}"
    );
    assert_eq!(
        files_under(&install.dir("config")),
        vec!["wismo/token".to_owned()]
    );
    assert!(
        files_under(&install.dir("home")).is_empty(),
        "the XDG folders were used, not $HOME"
    );
    assert!(
        files_under(&install.dir("work")).is_empty(),
        "the working folder is untouched"
    );
    assert_eq!(files_under(&install.dir("bin")), vec!["wismo".to_owned()]);

    let after = snapshot(&checkout);
    assert_eq!(
        before, after,
        "the checkout's worlds/, rules/, web/ and recordings/ are unchanged"
    );
}

#[test]
fn without_xdg_variables_the_folders_are_under_home_and_the_cli_runs_from_the_shipped_files() {
    let _machine = wismo_tests::shared();
    let checkout = repo_root().canonicalize().unwrap();
    let before = snapshot(&checkout);
    let install = Install::new();
    let home = install.dir("home");

    let out = install.command(false).arg("paths").output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let folder = |name: &str| -> PathBuf {
        let line = text
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no {name} in {text}"));
        PathBuf::from(line[name.len()..].trim().trim_end_matches(" (shipped)"))
    };
    let assets = home
        .join(".cache/wismo/assets")
        .join(wismo_runtime::assets::folder_name());
    assert_eq!(folder("files"), assets, "{text}");
    assert_eq!(folder("ocmem"), home.join(".cache/wismo/ocmem"), "{text}");
    assert_eq!(
        folder("recordings"),
        home.join(".local/share/wismo/recordings"),
        "{text}"
    );
    assert_eq!(
        folder("learned"),
        home.join(".local/share/wismo/rules/learned"),
        "{text}"
    );
    assert_eq!(folder("token"), home.join(".config/wismo/token"), "{text}");

    // A world's plan, headless, on the shipped world and rules.
    let out = output_of(
        install
            .command(false)
            .args(["run", "--plan", "stow-probe", "--json"]),
        0,
    );
    let report: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["state"], "completed", "{report}");
    assert!(
        files_under(&home.join(".cache/wismo/ocmem"))
            .iter()
            .any(|f| f.ends_with(".bin")),
        "the run cached its OCMEM table in ~/.cache/wismo/ocmem"
    );

    // The shipped rules, checked by folder from the unpacked copy.
    let out = install
        .command(false)
        .args(["rules", "check"])
        .arg(assets.join("rules/handling"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.starts_with("ok: "), "{stdout}");

    assert!(files_under(&install.dir("work")).is_empty());
    assert_eq!(before, snapshot(&checkout), "the checkout is unchanged");
}
