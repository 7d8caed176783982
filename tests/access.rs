//! Access and limits of a running server: a token-less or wrong-token write is 401, reads are
//! open on loopback and guarded on any other bind, a weak token on a non-loopback bind is
//! refused, a generated token is printed once in the URL and stored owner-only, WebSocket
//! upgrades from another origin are 403, no CORS header is ever sent, static serving never leaves
//! `web/`, bodies over the limit are 413 and slow headers are cut off, all with JSON errors; a
//! request whose `Host` names another site (DNS rebinding) gets no data on any route.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::io::{BufRead as _, BufReader, Read as _, Write as _};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wismo_tests::{Server, auth_line, http_with, repo_root, wismo_bin};

/// One raw HTTP/1.1 exchange: the whole answer as text.
fn raw(url: &str, request: &str) -> String {
    let host = url.trim_start_matches("http://").trim_end_matches('/');
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(request.replace("{host}", host).as_bytes())
        .unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

fn status_of(answer: &str) -> u16 {
    answer
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

fn body_of(answer: &str) -> &str {
    answer.split_once("\r\n\r\n").map_or("", |(_, b)| b)
}

#[test]
fn writes_need_the_token_and_reads_are_open_on_loopback() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let plan = r#"{"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false}"#;
        let box_ = r#"{"name": "b", "size_m": [0.1, 0.1, 0.1], "position_m": [0.9, 0, 0.9]}"#;
        let wrong = "Authorization: Bearer not-the-token\r\n";
        let basic = "Authorization: Basic dGVzdDp0ZXN0\r\n";
        for (method, path, body) in [
            ("POST", "/api/plans", plan),
            ("POST", "/api/world/obstacles", box_),
            ("DELETE", "/api/world/obstacles/b", ""),
            ("POST", "/api/teach", "put, probe_1, freezer"),
            ("POST", "/api/sessions/1/run", ""),
            ("POST", "/api/plan", r#"{"from": "probe_1.pre", "to": "freezer.pre"}"#),
        ] {
            for headers in ["", wrong, basic] {
                let (status, v) = http_with(method, &format!("{base}{path}"), headers, body).await;
                assert_eq!(status, 401, "{method} {path} with {headers:?}: {v}");
                assert!(v["error"].as_str().unwrap().contains("Bearer"), "{v}");
            }
        }
        // Nothing was done: no session, no box.
        let (_, boxes) = http_with("GET", &format!("{base}/api/world/obstacles"), "", "").await;
        assert_eq!(boxes, serde_json::json!([]));
        let (status, _) = http_with("GET", &format!("{base}/api/sessions/1"), "", "").await;
        assert_eq!(status, 404);
        // Reads need no token on loopback; the token works for writes.
        let (status, _) = http_with("GET", &format!("{base}/api/world"), "", "").await;
        assert_eq!(status, 200);
        let (status, v) = wismo_tests::http("POST", &format!("{base}/api/plans"), plan).await;
        assert_eq!(status, 201, "{v}");
    });
    let answer = raw(
        &server.url,
        "POST /api/plans HTTP/1.1\r\nHost: {host}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
    );
    assert!(
        answer
            .to_ascii_lowercase()
            .contains("www-authenticate: bearer"),
        "{answer}"
    );
}

#[test]
fn a_non_loopback_bind_guards_reads_and_refuses_a_weak_token() {
    let _machine = wismo_tests::shared();
    // A weak token: refused before listening.
    let out = Command::new(wismo_bin())
        .current_dir(repo_root())
        .args([
            "serve",
            "--port",
            "0",
            "--bind",
            "0.0.0.0",
            "--no-recording",
        ])
        .env("WISMO_TOKEN", "short")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not loopback") && err.contains("at least 32"),
        "{err}"
    );

    // A strong one: served, and reads need it too.
    let server = Server::start("space-lab", &["--bind", "0.0.0.0", "--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (status, v) = http_with("GET", &format!("{base}/api/world"), "", "").await;
        assert_eq!(status, 401, "{v}");
        let (status, _) = wismo_tests::http("GET", &format!("{base}/api/world"), "").await;
        assert_eq!(status, 200);
    });
}

#[test]
fn a_generated_token_is_printed_in_the_url_and_stored_owner_only() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("wismo/token");
    let start = |expect_new: bool| {
        let mut child = Command::new(wismo_bin())
            .current_dir(repo_root())
            .args(["serve", "--port", "0", "--no-recording", "--token-file"])
            .arg(&file)
            .env_remove("WISMO_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let mut printed = Vec::new();
        for _ in 0..3 {
            printed.push(lines.next().unwrap().unwrap());
        }
        let _ = child.kill();
        let _ = child.wait();
        let text = printed.join("\n");
        assert_eq!(text.contains("token      new"), expect_new, "{text}");
        text.split("#token=")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .map(str::to_owned)
            .unwrap_or_else(|| panic!("no #token= in {text}"))
    };
    let first = start(true);
    assert_eq!(first.len(), 64, "{first}");
    let stored = std::fs::read_to_string(&file).unwrap();
    assert_eq!(stored.trim(), first);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = std::fs::metadata(&file).unwrap().permissions().mode();
        assert_eq!(mode & 0o077, 0, "token file mode {mode:o}");
    }
    // The next start reads it back instead of making a new one.
    assert_eq!(start(false), first);
}

#[test]
fn websocket_upgrades_from_another_origin_are_refused() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let base = server.url.trim_end_matches('/').to_owned();
    rt.block_on(async {
        let plan = r#"{"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "run": false}"#;
        let (status, _) = wismo_tests::http("POST", &format!("{base}/api/plans"), plan).await;
        assert_eq!(status, 201);
    });
    let host = server
        .url
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_owned();
    let upgrade = |origin: &str| {
        raw(
            &server.url,
            &format!(
                "GET /api/sessions/1/events HTTP/1.1\r\nHost: {{host}}\r\nUpgrade: websocket\r\n\
                 Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
                 Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n{origin}\r\n"
            ),
        )
    };
    for origin in [
        "Origin: http://evil.example\r\n",
        "Origin: null\r\n",
        "Origin: http://127.0.0.1.evil.example\r\n",
    ] {
        let answer = upgrade(origin);
        assert_eq!(status_of(&answer), 403, "{origin}: {answer}");
        assert!(body_of(&answer).contains("\"error\""), "{answer}");
    }
    // The page's own origin, and clients that send none, get the stream.
    let own = format!("Origin: http://{host}\r\n");
    let mut s = TcpStream::connect(&host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(
        format!(
            "GET /api/sessions/1/events HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n\
             Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n{own}\r\n"
        )
        .as_bytes(),
    )
    .unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).unwrap();
    assert_eq!(&head, b"HTTP/1.1 101", "{}", String::from_utf8_lossy(&head));
}

#[test]
fn no_cors_headers_and_static_files_stay_in_web() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let preflight = raw(
        &server.url,
        "OPTIONS /api/plans HTTP/1.1\r\nHost: {host}\r\nOrigin: http://evil.example\r\n\
         Access-Control-Request-Method: POST\r\nConnection: close\r\n\r\n",
    );
    let get = raw(
        &server.url,
        "GET /api/world HTTP/1.1\r\nHost: {host}\r\nOrigin: http://evil.example\r\nConnection: close\r\n\r\n",
    );
    for answer in [&preflight, &get] {
        assert!(
            !answer.to_ascii_lowercase().contains("access-control-allow"),
            "{answer}"
        );
    }
    assert!(status_of(&preflight) >= 400, "{preflight}");
    // The repository's Cargo.toml and the system's passwd are outside `web/`.
    for path in [
        "/../Cargo.toml",
        "/%2e%2e/Cargo.toml",
        "/..%2fCargo.toml",
        "/%2e%2e%2fCargo.toml",
        "/style.css/../../Cargo.toml",
        "//etc/passwd",
        "/%2fetc%2fpasswd",
        "/..%5cCargo.toml",
        "/viewer/..%2f..%2fCargo.toml",
    ] {
        let answer = raw(
            &server.url,
            &format!("GET {path} HTTP/1.1\r\nHost: {{host}}\r\nConnection: close\r\n\r\n"),
        );
        assert!(
            !answer.contains("[workspace]") && !answer.contains("root:"),
            "{path} leaked a file: {answer}"
        );
        assert!(status_of(&answer) >= 400, "{path}: {answer}");
    }
}

#[test]
fn oversized_bodies_and_slow_headers_are_cut_off() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let big = "x".repeat(wismo_runtime::MAX_BODY_BYTES + 1);
    let answer = raw(
        &server.url,
        &format!(
            "POST /api/plans HTTP/1.1\r\nHost: {{host}}\r\nContent-Type: text/plain\r\n{}\
             Content-Length: {}\r\nConnection: close\r\n\r\n{big}",
            wismo_tests::auth_line(),
            big.len()
        ),
    );
    assert_eq!(
        status_of(&answer),
        413,
        "{}",
        &answer[..answer.len().min(300)]
    );
    let v: serde_json::Value = serde_json::from_str(body_of(&answer).trim()).unwrap();
    assert!(v["error"].is_string(), "{v}");

    // Headers that never end: the connection is closed after the header timeout.
    let host = server
        .url
        .trim_start_matches("http://")
        .trim_end_matches('/');
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(b"GET /api/world HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        .unwrap();
    let t0 = Instant::now();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let waited = t0.elapsed();
    assert!(
        waited >= Duration::from_secs(9) && waited <= Duration::from_secs(25),
        "closed after {waited:?}"
    );
    let text = String::from_utf8_lossy(&out);
    assert!(text.is_empty() || status_of(&text) == 408, "{text}");
    // Still serving.
    let answer = raw(
        &server.url,
        "GET /api/world HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n",
    );
    assert_eq!(status_of(&answer), 200);
}

#[test]
fn a_foreign_host_gets_no_data_on_any_route() {
    let _machine = wismo_tests::shared();
    let server = Server::start(
        "space-lab",
        &["--no-recording", "--allowed-host", "cell.lab"],
    );
    let get = |path: &str, host: &str| {
        raw(
            &server.url,
            &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
        )
    };
    let answer = get("/api/openapi.json", "{host}");
    assert_eq!(status_of(&answer), 200, "{answer}");
    let doc: serde_json::Value = serde_json::from_str(body_of(&answer)).unwrap();
    // Every documented route and method, the pages and the viewer; with the token, so that
    // only the Host can refuse them.
    let mut requests: Vec<(String, String)> = Vec::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        let mut concrete = String::new();
        let mut in_param = false;
        for c in path.chars() {
            match c {
                '{' => in_param = true,
                '}' => {
                    in_param = false;
                    concrete.push('1');
                }
                _ if !in_param => concrete.push(c),
                _ => {}
            }
        }
        for method in item.as_object().unwrap().keys() {
            requests.push((method.to_uppercase(), concrete.clone()));
        }
    }
    assert!(
        requests.len() > 20,
        "the document lists the routes: {requests:?}"
    );
    for page in [
        "/",
        "/index.html",
        "/teach.html",
        "/rules.html",
        "/app.js",
        "/viewer/",
    ] {
        requests.push(("GET".to_owned(), page.to_owned()));
    }
    for host in [
        "evil.example",
        "evil.example:8080",
        "localhost.evil.example",
        "10.0.0.1",
    ] {
        for (method, path) in &requests {
            let body = "{}";
            let answer = raw(
                &server.url,
                &format!(
                    "{method} {path} HTTP/1.1\r\nHost: {host}\r\n{}Content-Type: application/json\r\n\
                     Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
                    auth_line(),
                    body.len()
                ),
            );
            assert_eq!(
                status_of(&answer),
                403,
                "{method} {path} as {host}: {answer}"
            );
            let v: serde_json::Value = serde_json::from_str(body_of(&answer))
                .unwrap_or_else(|e| panic!("{method} {path}: not JSON ({e}): {answer}"));
            let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
            assert_eq!(
                keys,
                ["error"],
                "{method} {path}: nothing but the error: {v}"
            );
            assert!(
                v["error"].as_str().unwrap().contains("--allowed-host"),
                "{method} {path}: the error says how to allow a name: {v}"
            );
        }
        // The event stream's upgrade too.
        let answer = raw(
            &server.url,
            &format!(
                "GET /api/sessions/1/events HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\n\
                 Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
                 Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
            ),
        );
        assert_eq!(status_of(&answer), 403, "upgrade as {host}: {answer}");
    }
    // Loopback names and the allowed name are served.
    let port = server
        .url
        .trim_end_matches('/')
        .rsplit(':')
        .next()
        .unwrap()
        .to_owned();
    for host in [
        format!("localhost:{port}"),
        format!("127.0.0.1:{port}"),
        format!("[::1]:{port}"),
        format!("CELL.lab:{port}"),
        "cell.lab".to_owned(),
    ] {
        let answer = get("/api/world", &host);
        assert_eq!(status_of(&answer), 200, "as {host}: {answer}");
        assert!(
            body_of(&answer).contains("space-lab"),
            "as {host}: {answer}"
        );
    }
}
