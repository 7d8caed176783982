//! The OpenAPI document (`GET /api/openapi.json`) against the router's definition and a real
//! `wismo serve`:
//!
//! - every route of the router (read from `server/wismo/src/routes/mod.rs`, the one place routes
//!   are defined) is an operation of the document with the same method, and every operation of
//!   the document is a route: a request to it reaches a handler, not the API's fallback (404 "no
//!   API endpoint") or its 405;
//! - the commands of `POST /api/sessions/{id}/{command}` and the rule changes the document lists
//!   are the ones the handlers match (read from their source), and each is routed to its handler;
//! - the document validates with `openapi-spec-validator` (PyPI), and real answers — successes
//!   and errors, of every kind of operation — validate against the schemas it declares for them,
//!   as do the requests made from its own examples, which the server accepts: the plan request
//!   for space-lab plans a motion, and the `choose` bodies teach the first steps of `put,
//!   probe_1, freezer` (`tests/openapi_check.py` does the validating);
//! - the page `web/api.html` renders it in headless Chromium (`tests/browser/api.mjs`).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::collections::BTreeSet;
use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::process::Command;
use std::time::Duration;

use serde_json::{Value, json};
use wismo_tests::{Server, auth_line, repo_root, run_browser_script};

const METHODS: &[&str] = &[
    "get", "put", "post", "delete", "patch", "head", "options", "trace",
];

/// One answer: status, content type and body.
struct Answer {
    status: u16,
    content_type: String,
    body: Vec<u8>,
}

impl Answer {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {} {}",
                self.status,
                String::from_utf8_lossy(&self.body)
            )
        })
    }
}

/// One HTTP/1.1 request with the test token on a fresh connection.
fn call(server: &Server, method: &str, path: &str, content_type: &str, body: &str) -> Answer {
    let url: axum::http::Uri = server.url.parse().unwrap();
    let host = url.authority().unwrap().as_str().to_owned();
    let mut stream = TcpStream::connect(&host).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(120)))
        .unwrap();
    let request = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: {content_type}\r\n\
         {}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        auth_line(),
        body.len()
    );
    stream.write_all(request.as_bytes()).unwrap();
    let mut out = Vec::new();
    stream.read_to_end(&mut out).unwrap();
    let split = out
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a header block");
    let head = String::from_utf8_lossy(&out[..split]).into_owned();
    let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    let content_type = head
        .lines()
        .find_map(|l| {
            let (name, value) = l.split_once(':')?;
            name.eq_ignore_ascii_case("content-type")
                .then(|| value.trim().to_owned())
        })
        .unwrap_or_default();
    let mut body = out[split + 4..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = dechunk(&body);
    }
    Answer {
        status,
        content_type,
        body,
    }
}

fn dechunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let line_end = data.windows(2).position(|w| w == b"\r\n").unwrap();
        let size_text = String::from_utf8_lossy(&data[..line_end]);
        let size = usize::from_str_radix(size_text.split(';').next().unwrap().trim(), 16).unwrap();
        data = &data[line_end + 2..];
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&data[..size]);
        data = &data[size + 2..];
    }
}

/// The document as the server answers it.
fn document(server: &Server) -> Value {
    let a = call(server, "GET", "/api/openapi.json", "application/json", "");
    assert_eq!(a.status, 200);
    assert!(
        a.content_type.starts_with("application/json"),
        "{}",
        a.content_type
    );
    a.json()
}

/// Every `(method, path)` of the document.
fn operations(doc: &Value) -> BTreeSet<(String, String)> {
    doc["paths"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(path, item)| {
            METHODS
                .iter()
                .filter(|m| item.get(**m).is_some())
                .map(move |m| ((*m).to_owned(), path.clone()))
        })
        .collect()
}

/// The text between the `(` at `open` and its matching `)`.
fn parenthesised(text: &str, open: usize) -> &str {
    let mut depth = 0usize;
    for (i, c) in text[open..].char_indices() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    return &text[open + 1..open + i];
                }
            }
            _ => {}
        }
    }
    panic!("unbalanced parentheses after byte {open}");
}

/// Every `(method, /api path)` the router defines: each `.route("PATH", get(h).post(h))` of
/// `routes()` in `server/wismo/src/routes/mod.rs`.
fn router_routes() -> BTreeSet<(String, String)> {
    let source = std::fs::read_to_string(repo_root().join("server/wismo/src/routes/mod.rs"))
        .expect("the router's source");
    let start = source
        .find("fn routes()")
        .expect("`fn routes()` in routes/mod.rs");
    let text = &source[start..];
    let end = text.find("\n}\n").expect("the end of `fn routes()`");
    let text = &text[..end];
    let mut routes = BTreeSet::new();
    let mut at = 0;
    while let Some(found) = text[at..].find(".route(") {
        let open = at + found + ".route".len();
        let args = parenthesised(text, open);
        at = open + args.len();
        let args = args.trim();
        assert!(args.starts_with('"'), "a route path literal: {args}");
        let path_end = args[1..].find('"').unwrap() + 1;
        let path = &args[1..path_end];
        let handlers = &args[path_end + 1..];
        let mut methods = 0;
        for method in METHODS {
            let mut from = 0;
            while let Some(i) = handlers[from..].find(&format!("{method}(")) {
                let i = from + i;
                let before = handlers[..i].chars().last();
                if !before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                    routes.insert(((*method).to_owned(), format!("/api{path}")));
                    methods += 1;
                }
                from = i + method.len();
            }
        }
        assert!(methods > 0, "no method router in `.route({args})`");
    }
    assert!(
        routes.len() > 20,
        "read {} routes: {routes:?}",
        routes.len()
    );
    routes
}

/// The string literals of a `match` on a path segment in a handler's source: `"name" =>` arms
/// between `fn <handler>(` and the next `\n}\n`.
fn matched_literals(file: &str, handler: &str) -> BTreeSet<String> {
    let source = std::fs::read_to_string(repo_root().join(file)).unwrap();
    let start = source
        .find(&format!("fn {handler}("))
        .unwrap_or_else(|| panic!("fn {handler} in {file}"));
    let text = &source[start..];
    let text = &text[..text.find("\n}\n").unwrap()];
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix('"')
            && let Some((name, tail)) = rest.split_once('"')
            && tail.trim_start().starts_with("=>")
        {
            out.insert(name.to_owned());
        }
        // `if command == "faults"` handles one command before the match.
        if let Some((_, rest)) = line.split_once("command == \"") {
            out.insert(rest.split('"').next().unwrap().to_owned());
        }
    }
    out
}

/// The `enum` of a path parameter of an operation, resolved through its `$ref`.
fn path_enum(doc: &Value, path: &str, method: &str, name: &str) -> BTreeSet<String> {
    let params = doc["paths"][path][method]["parameters"].as_array().unwrap();
    let p = params.iter().find(|p| p["name"] == name).unwrap();
    let mut schema = &p["schema"];
    if let Some(r) = schema["$ref"].as_str() {
        let name = r.rsplit('/').next().unwrap();
        schema = &doc["components"]["schemas"][name];
    }
    schema["enum"]
        .as_array()
        .unwrap_or_else(|| panic!("{path} {name}: no enum in {schema}"))
        .iter()
        .map(|v| v.as_str().unwrap().to_owned())
        .collect()
}

/// The path with every `{param}` replaced by a value of the right shape.
fn concrete(path: &str) -> String {
    path.replace("{id}", "999999")
        .replace("{command}", "run")
        .replace("{change}", "disable")
        .replace("{name}", "no_such_name")
        .replace("{demonstration}", "no-such-session%2Fop1")
        .replace("{file}", "no-such-session.log")
        .replace("{log}", "no-such-session")
}

/// The document's example of a request body (`examples.<name>`, or `example` for `None`).
fn example(doc: &Value, path: &str, content_type: &str, name: Option<&str>) -> Value {
    let media = &doc["paths"][path]["post"]["requestBody"]["content"][content_type];
    let value = match name {
        Some(name) => media["examples"][name]["value"].clone(),
        None => media["example"].clone(),
    };
    assert!(
        !value.is_null(),
        "no example {name:?} of {path} {content_type}"
    );
    value
}

/// The exchanges to validate against the document.
#[derive(Default)]
struct Exchanges(Vec<Value>);

impl Exchanges {
    /// Records a JSON answer of the operation `method path_template`.
    fn answer(&mut self, method: &str, template: &str, a: &Answer) -> Value {
        let body = a.json();
        let content_type = a.content_type.split(';').next().unwrap().trim().to_owned();
        self.0.push(json!({
            "kind": "response", "method": method, "path": template, "status": a.status,
            "content_type": content_type, "body": body,
        }));
        body
    }

    /// Records a request body sent to `method path_template`; `valid`: whether the document's
    /// schema must accept it (a deliberately bad one must be refused by it too).
    fn request(
        &mut self,
        method: &str,
        template: &str,
        content_type: &str,
        body: &Value,
        valid: bool,
    ) {
        let kind = if valid { "request" } else { "invalid_request" };
        self.0.push(json!({
            "kind": kind, "method": method, "path": template, "status": 0,
            "content_type": content_type, "body": body,
        }));
    }
}

/// Sends `body` (recorded as a request) and records the JSON answer.
fn post(
    server: &Server,
    ex: &mut Exchanges,
    template: &str,
    path: &str,
    body: &Value,
) -> (u16, Value) {
    ex.request("post", template, "application/json", body, true);
    let a = call(server, "POST", path, "application/json", &body.to_string());
    (a.status, ex.answer("post", template, &a))
}

/// Like [`post`] with a body the document's schema must refuse, as the server does.
fn post_invalid(
    server: &Server,
    ex: &mut Exchanges,
    template: &str,
    path: &str,
    body: &Value,
) -> (u16, Value) {
    ex.request("post", template, "application/json", body, false);
    let a = call(server, "POST", path, "application/json", &body.to_string());
    (a.status, ex.answer("post", template, &a))
}

/// `GET path` until the session waits for someone (not running on after `run`).
fn settle(server: &Server, ex: &mut Exchanges, id: u64) -> Value {
    let deadline = std::time::Instant::now() + Duration::from_secs(300);
    loop {
        let a = call(server, "GET", &format!("/api/teach/{id}"), "", "");
        assert_eq!(a.status, 200);
        let v = a.json();
        if !(v["state"] == "running" || (v["state"] == "paused" && v["driving"] == "run")) {
            ex.answer("get", "/api/teach/{id}", &a);
            return v;
        }
        assert!(std::time::Instant::now() < deadline, "session runs on: {v}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn validate(doc: &Value, ex: &Exchanges) {
    let dir = tempfile::tempdir().unwrap();
    let doc_file = dir.path().join("openapi.json");
    let ex_file = dir.path().join("exchanges.json");
    std::fs::write(&doc_file, serde_json::to_string_pretty(doc).unwrap()).unwrap();
    std::fs::write(&ex_file, serde_json::to_string(&ex.0).unwrap()).unwrap();
    let out = Command::new("python3")
        .arg(repo_root().join("tests/openapi_check.py"))
        .arg(&doc_file)
        .arg(&ex_file)
        .output()
        .expect("python3 (the check needs `pip install openapi-spec-validator`)");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    assert!(
        !text.contains("No module named"),
        "a Python module is missing: `pip install openapi-spec-validator` (or run .ci/run)\n{text}"
    );
    assert!(
        out.status.success(),
        "the document or an exchange is invalid:\n{text}"
    );
    assert!(text.contains("document valid"), "{text}");
}

#[test]
fn the_document_covers_the_router_validates_and_describes_real_answers() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &[]);
    let doc = document(&server);
    assert_eq!(doc["openapi"], "3.1.0");

    // The router and the document name the same operations.
    let routes = router_routes();
    let documented = operations(&doc);
    let missing: Vec<_> = routes.difference(&documented).collect();
    assert!(
        missing.is_empty(),
        "routes without an operation in the document: {missing:?}"
    );
    let extra: Vec<_> = documented.difference(&routes).collect();
    assert!(extra.is_empty(), "operations that are no route: {extra:?}");

    // The enumerated path segments are the handlers' own.
    let commands = path_enum(&doc, "/api/sessions/{id}/{command}", "post", "command");
    assert_eq!(
        commands,
        matched_literals("server/wismo/src/routes/sessions.rs", "command"),
        "the session commands"
    );
    let changes = path_enum(&doc, "/api/rules/{name}/{change}", "post", "change");
    assert_eq!(
        changes,
        matched_literals("server/wismo/src/routes/rules.rs", "change_rule"),
        "the rule changes"
    );

    // Every operation reaches its handler, and every error answered is documented.
    let mut ex = Exchanges::default();
    for (method, path) in &documented {
        let a = call(
            &server,
            &method.to_uppercase(),
            &concrete(path),
            "application/json",
            "",
        );
        assert_ne!(a.status, 405, "{method} {path}");
        let body = if a.content_type.starts_with("application/json") {
            a.json()
        } else {
            Value::Null
        };
        assert!(
            !body["error"]
                .as_str()
                .unwrap_or("")
                .starts_with("no API endpoint"),
            "{method} {path}: {body}"
        );
        if a.content_type.starts_with("application/json") {
            ex.answer(method, path, &a);
        }
    }
    // Each command and rule change is routed to its handler (a missing session, or a missing
    // rule, not an unknown command).
    for command in &commands {
        let a = call(
            &server,
            "POST",
            &format!("/api/sessions/999999/{command}"),
            "application/json",
            "{}",
        );
        assert_eq!(a.status, 404, "{command}");
        assert!(
            a.json()["error"].as_str().unwrap().contains("999999"),
            "{command}: {}",
            a.json()
        );
    }

    // Reads.
    for path in [
        "/api/world",
        "/api/robot/state",
        "/api/viz",
        "/api/world/obstacles",
        "/api/sessions",
        "/api/rules",
        "/api/recordings",
    ] {
        let a = call(&server, "GET", path, "", "");
        assert_eq!(a.status, 200, "{path}");
        ex.answer("get", path, &a);
    }

    // The plan examples plan motions in space-lab.
    for name in ["space-lab", "coordinates"] {
        let body = example(&doc, "/api/plan", "application/json", Some(name));
        let (status, v) = post(&server, &mut ex, "/api/plan", "/api/plan", &body);
        assert_eq!(status, 200, "{name}: {v}");
        assert!(!v["cells"].as_array().unwrap().is_empty(), "{name}: {v}");
    }
    let (status, v) = post(
        &server,
        &mut ex,
        "/api/plan",
        "/api/plan",
        &json!({"from": "probe_1.pre", "to": "nowhere.pre"}),
    );
    assert_eq!(status, 400, "{v}");

    // Boxes: dropped from the example, moved, refused, removed.
    let body = example(&doc, "/api/world/obstacles", "application/json", None);
    let (status, v) = post(
        &server,
        &mut ex,
        "/api/world/obstacles",
        "/api/world/obstacles",
        &body,
    );
    assert_eq!(status, 201, "{v}");
    let (status, v) = post(
        &server,
        &mut ex,
        "/api/world/obstacles",
        "/api/world/obstacles",
        &body,
    );
    assert_eq!(status, 409, "the same name again: {v}");
    let name = body["name"].as_str().unwrap();
    let moved = call(
        &server,
        "PUT",
        &format!("/api/world/obstacles/{name}"),
        "application/json",
        &doc["paths"]["/api/world/obstacles/{name}"]["put"]["requestBody"]["content"]
            ["application/json"]["example"]
            .to_string(),
    );
    assert_eq!(moved.status, 200);
    ex.answer("put", "/api/world/obstacles/{name}", &moved);
    let removed = call(
        &server,
        "DELETE",
        &format!("/api/world/obstacles/{name}"),
        "",
        "",
    );
    assert_eq!(removed.status, 204);

    // A plan session from the example runs to its end.
    let body = example(&doc, "/api/plans", "application/json", Some("space-lab"));
    let (status, created) = post(&server, &mut ex, "/api/plans", "/api/plans", &body);
    assert_eq!(status, 201, "{created}");
    let (status, v) = post_invalid(
        &server,
        &mut ex,
        "/api/plans",
        "/api/plans",
        &json!({"operations": [], "oops": 1}),
    );
    assert_eq!(status, 400, "{v}");

    // A teaching session from the example, taught with the `choose` examples: they are the
    // first steps of `put, probe_1, freezer` in space-lab.
    let teach = "/api/teach";
    let body = example(&doc, teach, "application/json", None);
    let (status, created) = post(&server, &mut ex, teach, teach, &body);
    assert_eq!(status, 201, "{created}");
    assert_eq!(created["state"], "paused", "{created}");
    let id = created["session"].as_u64().unwrap();
    let cmd = "/api/teach/{id}/{command}";
    let at = |c: &str| format!("/api/teach/{id}/{c}");
    let control = example(
        &doc,
        "/api/sessions/{id}/{command}",
        "application/json",
        Some("control"),
    );
    let (status, v) = post(&server, &mut ex, cmd, &at("control"), &control);
    assert_eq!(status, 200, "{v}");
    let (status, v) = post(
        &server,
        &mut ex,
        cmd,
        &at("run"),
        &json!({"operator": "ada"}),
    );
    assert_eq!(status, 200, "{v}");
    let (status, v) = post(
        &server,
        &mut ex,
        cmd,
        &at("run"),
        &json!({"operator": "bob"}),
    );
    assert_eq!(status, 409, "{v}");
    assert_eq!(v["controller"], "ada");
    let confirm = example(
        &doc,
        "/api/sessions/{id}/{command}",
        "application/json",
        Some("confirm"),
    );
    let steps = [
        Some("choose"),
        None, // open_gripper: no parameters, no example of its own
        Some("choose-number"),
        Some("choose-attribute"),
    ];
    for step in steps {
        let doc_now = settle(&server, &mut ex, id);
        assert_eq!(doc_now["state"], "needs_instruction", "{doc_now}");
        let choice = match step {
            Some(name) => example(
                &doc,
                "/api/sessions/{id}/{command}",
                "application/json",
                Some(name),
            ),
            None => json!({"operator": "ada", "action": "open_gripper", "params": []}),
        };
        let offered: Vec<&str> = doc_now["question"]["offers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["action"].as_str().unwrap())
            .collect();
        assert!(
            offered.contains(&choice["action"].as_str().unwrap()),
            "{step:?}: {} is offered ({offered:?})",
            choice["action"]
        );
        let (status, v) = post(&server, &mut ex, cmd, &at("choose"), &choice);
        assert_eq!(status, 200, "{step:?}: {v}");
        assert_eq!(v["state"], "confirming", "{step:?}: {v}");
        assert_eq!(v["outcome"]["batch"]["state"], "completed", "{step:?}: {v}");
        let (status, v) = post(&server, &mut ex, cmd, &at("confirm"), &confirm);
        assert_eq!(status, 200, "{step:?}: {v}");
    }
    let after = settle(&server, &mut ex, id);
    assert_eq!(
        after["symbolic_state"]["gripper.holding"], "probe_1",
        "{after}"
    );
    // A bad parameter value names the field.
    let (status, v) = post_invalid(
        &server,
        &mut ex,
        cmd,
        &at("choose"),
        &json!({"operator": "ada", "action": "gross_motion", "params": [{"name": "target", "value": {"place": 1}}]}),
    );
    assert_eq!(status, 400, "{v}");
    assert!(
        v["field"].as_str().unwrap().starts_with("params[0].value"),
        "{v}"
    );
    // The fault example arms a fault (201 and the fault).
    let fault = example(
        &doc,
        "/api/sessions/{id}/{command}",
        "application/json",
        Some("faults"),
    );
    let (status, v) = post(&server, &mut ex, cmd, &at("faults"), &fault);
    assert_eq!(status, 201, "{v}");
    assert_eq!(v["kind"], "slip");
    let full = call(&server, "GET", &format!("/api/sessions/{id}"), "", "");
    assert_eq!(full.status, 200);
    ex.answer("get", "/api/sessions/{id}", &full);
    let (status, _) = post(
        &server,
        &mut ex,
        cmd,
        &at("abort"),
        &json!({"operator": "ada"}),
    );
    assert_eq!(status, 200);

    validate(&doc, &ex);
}

#[test]
fn the_api_page_renders_every_operation() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &[]);
    run_browser_script("api.mjs", &server);
    assert!(wismo_tests::output_dir().join("api-page.png").is_file());
}

/// The session document with every part present (events, the instruction log's records, the
/// progress of an action under way) validates against the schema, and the schema describes
/// the events and records item by item.
#[test]
fn the_session_document_with_events_records_and_progress_validates() {
    let _machine = wismo_tests::shared();
    // Slower than real time, so that the action is still under way when the document is read.
    let server = Server::start("space-lab", &["--speed", "0.2"]);
    let doc = document(&server);
    let props = &doc["components"]["schemas"]["SessionDto"]["properties"];
    for (field, item) in [("events", "EventDto"), ("records", "Record")] {
        let text = props[field].to_string();
        assert!(
            text.contains(&format!("#/components/schemas/{item}")),
            "`{field}` items are not {item}: {text}"
        );
    }
    let record = doc["components"]["schemas"]["Record"].to_string();
    for kind in ["started", "taught", "fault_armed", "rule_set", "followed"] {
        assert!(record.contains(&format!("\"{kind}\"")), "{kind}: {record}");
    }

    let mut ex = Exchanges::default();
    let a = call(
        &server,
        "POST",
        "/api/teach?operator=ada",
        "text/plain",
        "put, probe_1, freezer",
    );
    assert_eq!(a.status, 201);
    let id = ex.answer("post", "/api/teach", &a)["session"]
        .as_u64()
        .unwrap();
    let run = json!({ "operator": "ada" });
    let (status, _) = post(
        &server,
        &mut ex,
        "/api/teach/{id}/{command}",
        &format!("/api/teach/{id}/run"),
        &run,
    );
    assert_eq!(status, 200);
    let asking = settle(&server, &mut ex, id);
    assert_eq!(asking["state"], "needs_instruction", "{}", asking["reason"]);
    let choose = json!({"operator": "ada", "action": "gross_motion", "params": [
        {"name": "target", "value": {"position": {"kind": "pre", "of": "gripped"}}}
    ]});
    let during = std::thread::scope(|scope| {
        let chosen = scope.spawn(|| {
            call(
                &server,
                "POST",
                &format!("/api/teach/{id}/choose"),
                "application/json",
                &choose.to_string(),
            )
        });
        let deadline = std::time::Instant::now() + Duration::from_secs(120);
        let during = loop {
            let a = call(&server, "GET", &format!("/api/teach/{id}"), "", "");
            assert_eq!(a.status, 200);
            if a.json().get("progress").is_some() {
                break a;
            }
            assert!(std::time::Instant::now() < deadline, "no progress seen");
            std::thread::sleep(Duration::from_millis(20));
        };
        let after = chosen.join().unwrap();
        assert_eq!(after.status, 200);
        ex.answer("post", "/api/teach/{id}/{command}", &after);
        during
    });
    let body = ex.answer("get", "/api/teach/{id}", &during);
    assert_eq!(
        body["progress"]["action"], "gross_motion",
        "{}",
        body["progress"]
    );
    let records = body["records"].as_array().unwrap();
    assert!(
        records.iter().any(|r| r["type"] == "started")
            && records.iter().any(|r| r["type"] == "rule_set"),
        "{records:?}"
    );
    assert!(!body["events"].as_array().unwrap().is_empty());
    validate(&doc, &ex);
}
