//! Kill -9 during teaching, repeated: a real `wismo serve` is killed with SIGKILL at random
//! points of a teaching session over REST, twenty times, and restarted on the same recordings
//! and learned-rules folders.
//!
//! After every kill: every record the server acknowledged (it was in a 2xx answer or a
//! snapshot) is in the instruction log, which decodes as the server decodes it (a torn last
//! line is cut); the learned rule files are absent or complete, and hold every accept
//! acknowledged; the `.rrd` recordings of earlier server runs are byte for byte what they were
//! when their server died, and every whole message in them decodes (the run just killed may
//! leave a torn last message, which is counted, not refused). After
//! every restart the interrupted session is listed as interrupted, resumes from its log and,
//! if the log holds exactly what it held when the last question was shown, asks that question
//! again. The last restart teaches to the end and the learned rules then run a new pair
//! without a question.
//!
//! The seed is fixed: the kill points vary from round to round but are the same on every run
//! of the test (up to the timing of an in-flight request).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use crate::teach_support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use teach_support::{choice_json, oracle, question};
use wismo_planning::{Library, RuleOracle, decode_log};
use wismo_robot::World;
use wismo_tests::{Server, repo_root};

const WORLD: &str = "assembly";
const ROUNDS: usize = 20;
const SEED: u64 = 0x00c0_ffee_dead_beef;

/// What is taught, one session after the other: screwing (22 questions, 4 reviews), then
/// peg-in-hole (9 questions, 1 review).
const PLANS: [&str; 2] = [
    "place, screw_1, thread_1\npick_tool, screwdriver, tool_holder\n\
     screw, screwdriver, thread_1\nreturn_tool, screwdriver, tool_holder",
    "mate, peg_1, hole_3",
];

/// Rules the two plans teach (the same figures as `tests/teach_http.rs`).
// Screwing (41 rules alone) then peg-in-hole (16 alone): the peg's grasp reuses the substrategy
// the screwing taught, so the two together are fewer.
const RULES_TAUGHT: usize = 48;

/// One HTTP/1.1 request on a fresh connection: the status and the JSON body, or why there is
/// no answer (the server was killed before it answered).
fn call(
    base: &str,
    method: &str,
    path: &str,
    content_type: &str,
    body: &str,
) -> Result<(u16, Value), String> {
    let out = wismo_tests::request_blocking(
        base,
        method,
        path,
        content_type,
        body,
        Duration::from_secs(120),
    )
    .map_err(|e| format!("{e}"))?;
    let (status, body) = wismo_tests::split_response(&out);
    if status == 0 {
        return Err(format!(
            "no complete answer: {:?}",
            String::from_utf8_lossy(&out)
        ));
    }
    let value = serde_json::from_str(body.trim()).map_err(|e| format!("not JSON ({e}): {body}"))?;
    Ok((status, value))
}

/// A request that must be answered with `want`.
fn must(base: &str, method: &str, path: &str, ct: &str, body: &str, want: u16) -> Value {
    let (status, v) =
        call(base, method, path, ct, body).unwrap_or_else(|e| panic!("{method} {path}: {e}"));
    assert_eq!(status, want, "{method} {path} {body}: {v}");
    v
}

/// The snapshot of session `id` once it waits for someone: not running on after Run.
fn settle(base: &str, id: u64) -> Value {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let v = must(
            base,
            "GET",
            &format!("/api/teach/{id}"),
            "application/json",
            "",
            200,
        );
        if !(v["state"] == "running" || (v["state"] == "paused" && v["driving"] == "run")) {
            return v;
        }
        assert!(Instant::now() < deadline, "session {id} runs on: {v}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn world() -> Arc<World> {
    Arc::new(World::load(&repo_root().join("worlds").join(WORLD)).unwrap())
}

/// The command the operator sends next in the state of `doc` (`None`: the session is over),
/// and whether it answers the session (choose, confirm, accept) rather than drives it (run).
fn next_command(doc: &Value, oracle: &RuleOracle) -> Option<(&'static str, Value, bool)> {
    match doc["state"].as_str().unwrap() {
        "paused" => Some(("run", json!({}), false)),
        "needs_instruction" => {
            let (op, state) = question(doc);
            let chosen = oracle.answer(&op, &state).expect("the oracle knows");
            Some(("choose", choice_json(&chosen), true))
        }
        "confirming" => Some(("confirm", json!({ "corrections": [] }), true)),
        "reviewing" => Some(("accept", json!({}), true)),
        "completed" => None,
        other => panic!("unexpected state {other}: {doc}"),
    }
}

/// What a question or review shows the operator: equal before a kill and after resuming.
fn shown(doc: &Value) -> Value {
    json!({
        "state": doc["state"],
        "operation_index": doc["operation_index"],
        "question": doc["question"],
        "proposal_text": doc["proposal"]["text"],
        "symbolic_state": doc["symbolic_state"],
    })
}

/// A 2xx answer: what was sent, and the records the answer showed (durable by then).
struct Ack {
    log: String,
    command: String,
    body: Value,
    status: u16,
    records: Vec<Value>,
}

/// SplitMix64: a small seeded generator, enough to pick kill points.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `range` (inclusive).
    fn in_range(&mut self, range: std::ops::RangeInclusive<u64>) -> u64 {
        range.start() + self.next() % (range.end() - range.start() + 1)
    }
}

/// The session being taught across kills.
struct Current {
    name: String,
    id: u64,
    /// The last snapshot seen.
    doc: Value,
    /// The last question or review shown, with the records at that moment.
    pending: Option<(Value, Vec<Value>)>,
}

impl Current {
    fn saw(&mut self, doc: Value) {
        if matches!(
            doc["state"].as_str(),
            Some("needs_instruction" | "reviewing")
        ) {
            self.pending = Some((shown(&doc), doc["records"].as_array().unwrap().clone()));
        }
        self.doc = doc;
    }
}

/// Forgets the session once it has completed (its log is finished); whether it had.
fn finished(current: &mut Option<Current>) -> bool {
    let done = current
        .as_ref()
        .is_some_and(|c| c.doc["state"] == "completed");
    if done {
        *current = None;
    }
    done
}

/// Records equal up to the last bit of a float: a number that went through JSON text twice
/// (the log, then a snapshot) may come back one unit in the last place off, since `serde_json`
/// does not round-trip every float exactly.
fn same_records(a: &[Value], b: &[Value]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same_json(x, y))
}

/// JSON values equal up to the last bit of their floats.
fn same_json(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same_json(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => a == b,
    }
}

/// The instruction log as the server reads it: the records (as JSON) and the torn tail.
fn read_log(path: &Path) -> (Vec<Value>, usize) {
    let bytes = std::fs::read(path).unwrap();
    let (records, tail) = decode_log(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(tail.valid_len + tail.torn_bytes, bytes.len());
    (
        records
            .iter()
            .map(|r| serde_json::to_value(r).unwrap())
            .collect(),
        tail.torn_bytes,
    )
}

/// Rule names of the `Accepted` records of a log.
fn accepted_rules(records: &[Value]) -> BTreeSet<String> {
    records
        .iter()
        .filter(|r| r["type"] == "accepted")
        .flat_map(|r| r["rules"].as_array().unwrap().iter())
        .map(|n| n.as_str().unwrap().to_owned())
        .collect()
}

/// The learned folder: every `*.rules` file parses, and is the canonical text of what it
/// parses to (a file cut at a line would not print back the same). Returns the rule names.
fn learned_rules(dir: &Path) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let path = e.path();
        let file = e.file_name().to_string_lossy().into_owned();
        // The accept history is comments only (what each accept replaced, for its undo).
        if !file.ends_with(".rules")
            || file.starts_with('.')
            || file == wismo_planning::HISTORY_FILE
        {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let lib = Library::parse(&[(file.as_str(), text.as_str())])
            .unwrap_or_else(|e| panic!("{file} does not parse: {e}\n{text}"));
        assert!(!lib.is_empty(), "{file} holds no rule:\n{text}");
        assert_eq!(
            lib.files().get(&file),
            Some(&text),
            "{file} is not a whole version"
        );
        for r in lib.rules() {
            assert!(names.insert(r.name().to_owned()), "{} twice", r.name());
        }
    }
    names
}

/// An `.rrd` file: its size, the messages the decoder reads, and its frames.
#[derive(Clone, Debug, PartialEq, Eq)]
struct RrdSeen {
    bytes: u64,
    messages: usize,
    /// Complete messages by the framing.
    frames: usize,
    /// Bytes after the last complete message.
    torn_bytes: usize,
    /// A hash of the content.
    digest: u64,
}

/// Reads an `.rrd` file. The decoder stops without an error where a file is cut, so whether
/// it ends in a torn message is told by walking the frames.
fn rrd_seen(path: &Path) -> RrdSeen {
    use rerun::external::re_log_encoding::DecoderApp;
    let bytes = std::fs::read(path).unwrap();
    let mut messages = 0;
    for msg in DecoderApp::decode_lazy(bytes.as_slice()) {
        let _msg = msg.unwrap_or_else(|e| panic!("{}: message {messages}: {e}", path.display()));
        messages += 1;
    }
    let (frames, torn_bytes) = rrd_frames(&bytes);
    let digest = {
        use std::hash::{Hash as _, Hasher as _};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        bytes.hash(&mut h);
        h.finish()
    };
    RrdSeen {
        bytes: bytes.len() as u64,
        messages,
        frames,
        torn_bytes,
        digest,
    }
}

/// Walks the frames of an `.rrd` stream (a 12-byte stream header, then messages of a 16-byte
/// header, kind and length as little-endian `u64`, and the payload, up to an end message): the
/// number of complete messages and the bytes after the last one (a torn tail).
fn rrd_frames(bytes: &[u8]) -> (usize, usize) {
    const STREAM_HEADER: usize = 12;
    const MESSAGE_HEADER: usize = 16;
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
    if bytes.len() < STREAM_HEADER {
        return (0, bytes.len());
    }
    let (mut pos, mut messages) = (STREAM_HEADER, 0);
    loop {
        if pos + MESSAGE_HEADER > bytes.len() {
            return (messages, bytes.len() - pos);
        }
        let (kind, len) = (word(pos), word(pos + 8));
        if kind == 0 {
            // The end message; a footer may follow.
            return (messages, 0);
        }
        assert!(
            kind <= 3,
            "not an rrd message header at byte {pos}: kind {kind}"
        );
        let end = pos + MESSAGE_HEADER + usize::try_from(len).unwrap();
        if end > bytes.len() {
            return (messages, bytes.len() - pos);
        }
        messages += 1;
        pos = end;
    }
}

fn files_with(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    out.sort();
    out
}

fn serve(recordings: &Path, learned: &Path) -> Server {
    let dir = learned.to_str().unwrap().to_owned();
    Server::start_in(WORLD, recordings, &["--learned", &dir])
}

#[derive(Default, Debug)]
struct Figures {
    rounds: usize,
    answers_acknowledged: usize,
    commands_acknowledged: usize,
    kills_settled: usize,
    kills_right_after_answer: usize,
    kills_in_flight: usize,
    in_flight_answered_before_kill: usize,
    in_flight_durable_unanswered: usize,
    torn_log_tails: usize,
    resumes: usize,
    resumes_same_question: usize,
    resumes_past_last_question: usize,
    sessions_started: usize,
    sessions_completed: usize,
    rrd_torn_tails: usize,
    rrd_clean: usize,
}

#[test]
fn kill_9_during_teaching_loses_nothing_acknowledged() {
    let _machine = wismo_tests::shared();
    let started = Instant::now();
    let recordings = tempfile::tempdir().unwrap();
    let learned = tempfile::tempdir().unwrap();
    let (rec_dir, learned_dir) = (recordings.path(), learned.path());
    let world = world();
    let oracle = oracle(&world);
    let mut rng = SplitMix64(SEED);
    let mut figures = Figures::default();
    let mut acks: Vec<Ack> = Vec::new();
    let mut rrds: BTreeMap<PathBuf, RrdSeen> = BTreeMap::new();
    let mut next_plan = 0;
    let mut current: Option<Current> = None;
    // Whether the log, at the last kill, held exactly the records of the last question shown.
    let mut log_at_last_question = false;

    for round in 0..=ROUNDS {
        let last = round == ROUNDS;
        let operator = ["ada", "bob"][round % 2];
        let before: BTreeSet<PathBuf> = files_with(rec_dir, "rrd").into_iter().collect();
        let server = serve(rec_dir, learned_dir);
        let base = server.url.clone();
        let this_rrd: Vec<PathBuf> = files_with(rec_dir, "rrd")
            .into_iter()
            .filter(|p| !before.contains(p))
            .collect();
        assert_eq!(this_rrd.len(), 1, "one new recording per server run");

        // The interrupted session is offered for resuming, and only it.
        let listing = must(&base, "GET", "/api/recordings", "application/json", "", 200);
        let interrupted: Vec<&str> = listing["recordings"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["kind"] == "session" && r["outcome"] == "interrupted")
            .map(|r| r["name"].as_str().unwrap())
            .collect();
        let expected: Vec<&str> = current.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            interrupted,
            expected,
            "interrupted teaching sessions offered; the teaching entries: {:?}",
            listing["recordings"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|r| r["kind"] == "session")
                .map(|r| (&r["name"], &r["outcome"], &r["note"]))
                .collect::<Vec<_>>()
        );

        if let Some(cur) = current.as_mut() {
            let body = json!({ "resume": cur.name, "operator": operator }).to_string();
            let resumed = must(&base, "POST", "/api/teach", "application/json", &body, 201);
            figures.resumes += 1;
            assert_eq!(resumed["controller"], operator);
            let (log, _) = read_log(&rec_dir.join(format!("{}.log", cur.name)));
            let records = resumed["records"].as_array().unwrap();
            assert!(records.len() >= log.len());
            assert!(
                same_records(&records[..log.len()], &log),
                "round {round}: not resumed from the whole log"
            );
            // Rules the log says were accepted are on disk once the session is resumed.
            let on_disk = learned_rules(learned_dir);
            let missing: Vec<String> = accepted_rules(&log).difference(&on_disk).cloned().collect();
            assert!(
                missing.is_empty(),
                "accepted in the log, not on disk: {missing:?}"
            );
            cur.id = resumed["session"].as_u64().unwrap();
            let mut doc = resumed;
            if doc["state"] == "paused" {
                let path = format!("/api/teach/{}/run", cur.id);
                let body = json!({ "operator": operator }).to_string();
                must(&base, "POST", &path, "application/json", &body, 200);
                doc = settle(&base, cur.id);
            }
            let (want, _) = cur.pending.clone().expect("a question was shown before");
            if log_at_last_question {
                assert!(
                    same_json(&shown(&doc), &want),
                    "round {round}: another question after resuming:\n{}\nbefore the kill:\n{want}",
                    shown(&doc)
                );
                figures.resumes_same_question += 1;
            } else {
                // The log went on after the last question shown (an answer in flight, or
                // running on after one): the session resumes from there.
                assert!(
                    matches!(
                        doc["state"].as_str(),
                        Some("needs_instruction" | "reviewing" | "completed")
                    ),
                    "{doc}"
                );
                figures.resumes_past_last_question += 1;
            }
            cur.pending = None;
            cur.saw(doc);
            if finished(&mut current) {
                figures.sessions_completed += 1;
            }
        }

        // Teach for a random number of answers (the last round: to the end).
        let answers = if last {
            usize::MAX
        } else {
            rng.in_range(1..=4) as usize
        };
        // 0: kill once the session waits; 1: right after an answer's 2xx; 2: during a request.
        let mode = if last { 0 } else { rng.in_range(0..=2) };
        let mut answered = 0;
        while answered < answers {
            if current.is_none() {
                let Some(plan) = PLANS.get(next_plan) else {
                    break;
                };
                next_plan += 1;
                let path = format!("/api/teach?operator={operator}");
                let doc = must(&base, "POST", &path, "text/plain", plan, 201);
                figures.sessions_started += 1;
                let mut c = Current {
                    name: doc["name"].as_str().unwrap().to_owned(),
                    id: doc["session"].as_u64().unwrap(),
                    doc: Value::Null,
                    pending: None,
                };
                c.saw(doc);
                current = Some(c);
            }
            let cur = current.as_mut().unwrap();
            let (command, fields, answer) =
                next_command(&cur.doc, &oracle).expect("an open session waits for a command");
            let mut body = fields.clone();
            body["operator"] = json!(operator);
            let path = format!("/api/teach/{}/{command}", cur.id);
            let reply = must(
                &base,
                "POST",
                &path,
                "application/json",
                &body.to_string(),
                200,
            );
            acks.push(Ack {
                log: cur.name.clone(),
                command: command.to_owned(),
                body,
                status: 200,
                records: reply["records"].as_array().unwrap().clone(),
            });
            figures.commands_acknowledged += 1;
            if answer {
                answered += 1;
                figures.answers_acknowledged += 1;
            }
            let doc = if mode == 1 && answered == answers {
                reply
            } else {
                settle(&base, cur.id)
            };
            cur.saw(doc);
            if finished(&mut current) {
                figures.sessions_completed += 1;
            }
        }

        if last {
            drop(server);
            break;
        }

        // The kill: now, or while a request is on its way.
        match mode {
            0 => figures.kills_settled += 1,
            1 => figures.kills_right_after_answer += 1,
            _ => figures.kills_in_flight += 1,
        }
        let in_flight = match current.as_ref() {
            Some(cur) if mode == 2 => next_command(&cur.doc, &oracle).map(|(command, f, _)| {
                let mut body = f;
                body["operator"] = json!(operator);
                let path = format!("/api/teach/{}/{command}", cur.id);
                let (base, text) = (base.clone(), body.to_string());
                let request = std::thread::spawn(move || {
                    call(&base, "POST", &path, "application/json", &text)
                });
                (command, body, request)
            }),
            _ => None,
        };
        if in_flight.is_some() {
            std::thread::sleep(Duration::from_millis(rng.in_range(0..=25)));
        }
        drop(server); // SIGKILL, then wait for the exit.
        let mut unanswered = false;
        if let Some((command, body, request)) = in_flight {
            let cur = current.as_mut().unwrap();
            match request.join().unwrap() {
                Ok((status, reply)) => {
                    assert!((200..300).contains(&status), "{command}: {status} {reply}");
                    figures.in_flight_answered_before_kill += 1;
                    figures.commands_acknowledged += 1;
                    acks.push(Ack {
                        log: cur.name.clone(),
                        command: command.to_owned(),
                        body,
                        status,
                        records: reply["records"].as_array().unwrap().clone(),
                    });
                    cur.saw(reply);
                    if finished(&mut current) {
                        figures.sessions_completed += 1;
                    }
                }
                Err(e) => {
                    unanswered = true;
                    println!("round {round}: {command} unanswered ({e})");
                }
            }
        }

        // (1) Every acknowledged record is in its log.
        let mut logs: BTreeMap<String, Vec<Value>> = BTreeMap::new();
        for path in files_with(rec_dir, "log") {
            let (records, torn) = read_log(&path);
            if torn > 0 {
                figures.torn_log_tails += 1;
                println!(
                    "round {round}: {} has a torn tail of {torn} bytes",
                    path.display()
                );
            }
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            logs.insert(stem, records);
        }
        for ack in &acks {
            let log = &logs[&ack.log];
            assert!(
                log.len() >= ack.records.len()
                    && same_records(&log[..ack.records.len()], &ack.records),
                "round {round}: {} {} ({}) acknowledged with {} records; the log has {}",
                ack.command,
                ack.body,
                ack.status,
                ack.records.len(),
                log.len()
            );
        }
        // The session may have finished durably after the last answer the test saw: a command
        // killed in flight, or a server running on after an answer, wrote `finished`. Then
        // there is nothing left to resume.
        if current.as_ref().is_some_and(|cur| {
            logs[&cur.name]
                .last()
                .is_some_and(|r| r["type"] == "finished")
        }) {
            if unanswered {
                figures.in_flight_durable_unanswered += 1;
            }
            figures.sessions_completed += 1;
            println!("round {round}: the session finished after the last answer seen");
            current = None;
        }
        log_at_last_question = match current.as_ref() {
            Some(cur) => {
                let log = &logs[&cur.name];
                if unanswered && log.len() > cur.doc["records"].as_array().unwrap().len() {
                    figures.in_flight_durable_unanswered += 1;
                }
                cur.pending
                    .as_ref()
                    .is_some_and(|(_, at_question)| same_records(log, at_question))
            }
            None => false,
        };

        // (2) Rule files: absent or whole, with every acknowledged accept in them.
        let on_disk = learned_rules(learned_dir);
        for ack in acks.iter().filter(|a| a.command == "accept") {
            let missing: Vec<String> = accepted_rules(&ack.records)
                .difference(&on_disk)
                .cloned()
                .collect();
            assert!(
                missing.is_empty(),
                "round {round}: acknowledged, not on disk: {missing:?}"
            );
        }

        // (3) Earlier recordings unchanged; this run's may end torn.
        for path in files_with(rec_dir, "rrd") {
            let seen = rrd_seen(&path);
            assert_eq!(
                seen.messages,
                seen.frames,
                "{}: every whole message decodes",
                path.display()
            );
            if let Some(before) = rrds.get(&path) {
                assert_eq!(&seen, before, "round {round}: {} changed", path.display());
            } else {
                // This run's recording, or a live recording of a session this run ran.
                let live = path.file_name().is_some_and(|f| {
                    wismo_runtime::store::live_file_session(&f.to_string_lossy()).is_some()
                });
                assert!(
                    path == this_rrd[0] || live,
                    "an unknown recording: {}",
                    path.display()
                );
                if seen.torn_bytes > 0 {
                    println!(
                        "round {round}: {} ends in a torn message of {} bytes",
                        path.display(),
                        seen.torn_bytes
                    );
                    figures.rrd_torn_tails += 1;
                } else {
                    figures.rrd_clean += 1;
                }
                rrds.insert(path, seen);
            }
        }
        for journal in files_with(rec_dir, "json") {
            let text = std::fs::read_to_string(&journal).unwrap();
            let _: Value = serde_json::from_str(&text)
                .unwrap_or_else(|e| panic!("{}: {e}\n{text}", journal.display()));
        }
        figures.rounds += 1;
    }

    // The end: everything taught, the rules saved whole, and they run a new pair alone.
    assert!(current.is_none(), "the last round taught to the end");
    assert_eq!(figures.sessions_completed, PLANS.len());
    let on_disk = learned_rules(learned_dir);
    let mut accepted = BTreeSet::new();
    for path in files_with(rec_dir, "log") {
        let (records, torn) = read_log(&path);
        assert_eq!(torn, 0, "{}", path.display());
        assert_eq!(records.last().unwrap()["type"], "finished");
        accepted.extend(accepted_rules(&records));
    }
    assert_eq!(
        on_disk, accepted,
        "the learned folder holds what was accepted"
    );
    assert_eq!(on_disk.len(), RULES_TAUGHT);
    for (path, seen) in &rrds {
        assert_eq!(&rrd_seen(path), seen, "{} changed", path.display());
    }
    let server = serve(rec_dir, learned_dir);
    let doc = must(
        &server.url,
        "POST",
        "/api/teach?operator=ada",
        "text/plain",
        "mate, peg_2, hole_1",
        201,
    );
    let id = doc["session"].as_u64().unwrap();
    let body = json!({ "operator": "ada" }).to_string();
    must(
        &server.url,
        "POST",
        &format!("/api/teach/{id}/run"),
        "application/json",
        &body,
        200,
    );
    let end = settle(&server.url, id);
    assert_eq!(end["state"], "completed", "{}", end["current_operation"]);
    assert_eq!(end["questions"], 0);
    drop(server);

    println!(
        "crash: {} rounds (seed {SEED:#x}), {} answers and {} commands acknowledged, kills: {} \
         settled, {} right after an answer, {} in flight ({} answered before the kill, {} durable \
         but unanswered), {} torn log tails, {} resumes ({} asked the same question, {} resumed \
         past it), {} sessions started, {} completed, {} rules learned, recordings: {} with a torn \
         tail, {} clean, in {:.1} s",
        figures.rounds,
        figures.answers_acknowledged,
        figures.commands_acknowledged,
        figures.kills_settled,
        figures.kills_right_after_answer,
        figures.kills_in_flight,
        figures.in_flight_answered_before_kill,
        figures.in_flight_durable_unanswered,
        figures.torn_log_tails,
        figures.resumes,
        figures.resumes_same_question,
        figures.resumes_past_last_question,
        figures.sessions_started,
        figures.sessions_completed,
        on_disk.len(),
        figures.rrd_torn_tails,
        figures.rrd_clean,
        started.elapsed().as_secs_f64()
    );
}
