//! Durability of the instruction log and the learned rule files under kill -9.
//!
//! The test re-runs its own binary as a child writer (selected by an environment variable), kills
//! it with SIGKILL at random moments, and checks that every record the child acknowledged (it
//! prints the index after `append` returned) is in the log, that the log reopens cleanly, and that
//! the rule file is always one complete version.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use wismo_planning::Record;
use wismo_runtime::persist::{InstructionLog, interrupted_sessions, write_atomically};

const CHILD: &str = "WISMO_PERSIST_CHILD_DIR";

fn record(i: usize) -> Record {
    Record::Control {
        operator: format!("operator-{i}"),
        taken: i.is_multiple_of(2),
    }
}

fn rule_version(i: usize) -> String {
    // Large enough that a torn write would be visible.
    format!(
        "# version {i}\n{}\n# end {i}\n",
        "rule r kind update\n  when state a.b == c\n  then set a.b = d\n".repeat(200)
    )
}

/// The child: append records one by one, rewriting the rule file between them, and print each
/// acknowledged index. It runs until killed.
fn child_writer(dir: &std::path::Path) -> ! {
    // Resume after the last durable record, as a restarted server would.
    let (mut log, mut i) = match InstructionLog::reopen(&dir.join("teach.log")) {
        Ok((log, records)) => (log, records.len()),
        Err(_) => (InstructionLog::create(dir, "teach").unwrap(), 0),
    };
    loop {
        log.append(&[record(i)]).unwrap();
        println!("ack {i}");
        write_atomically(&dir.join("learned.rules"), rule_version(i).as_bytes()).unwrap();
        i += 1;
    }
}

#[test]
fn kill_9_loses_nothing_acknowledged() {
    if let Some(dir) = std::env::var_os(CHILD) {
        child_writer(std::path::Path::new(&dir));
    }
    let dir = tempfile::tempdir().unwrap();
    let exe = std::env::current_exe().unwrap();
    let mut acknowledged: Vec<usize> = Vec::new();
    // A fixed seed: the kill moments vary but the test is repeatable in what it checks.
    let mut seed: u64 = 0x5eed;
    for round in 0..20 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let delay_ms = 5 + (seed >> 33) % 60;
        let mut child = Command::new(&exe)
            .args([
                "--exact",
                "kill_9_loses_nothing_acknowledged",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD, dir.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (first_ack, first_acked) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            let mut acks = Vec::new();
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if let Some(i) = line
                    .strip_prefix("ack ")
                    .and_then(|s| s.parse::<usize>().ok())
                {
                    if acks.is_empty() {
                        let _ = first_ack.send(());
                    }
                    acks.push(i);
                }
            }
            acks
        });
        // The kill comes mid-writing: `delay_ms` after the child's first acknowledgement
        // (however long the process took to start on a loaded machine).
        first_acked
            .recv_timeout(Duration::from_secs(60))
            .expect("the child acknowledged a record");
        std::thread::sleep(Duration::from_millis(delay_ms));
        // SIGKILL: no destructors, no flush.
        child.kill().unwrap();
        child.wait().unwrap();
        let acks = reader.join().unwrap();
        acknowledged.extend(acks);

        let (_, records) = InstructionLog::reopen(&dir.path().join("teach.log")).unwrap();
        let present: Vec<Record> = records;
        for i in &acknowledged {
            assert!(
                present.contains(&record(*i)),
                "round {round}: acknowledged record {i} lost"
            );
        }
        // Nothing is duplicated or reordered: the log is exactly records 0, 1, 2, ….
        assert_eq!(
            present,
            (0..present.len()).map(record).collect::<Vec<_>>(),
            "round {round}"
        );
        // Nothing is duplicated: records are unique by index.
        let mut seen = BTreeMap::new();
        for r in &present {
            *seen.entry(format!("{r:?}")).or_insert(0) += 1;
        }
        assert!(
            seen.values().all(|n| *n == 1),
            "round {round}: duplicated records"
        );
        // The rule file is one complete version (or absent before the first write).
        if let Ok(text) = std::fs::read_to_string(dir.path().join("learned.rules")) {
            let first = text.lines().next().unwrap();
            let v: usize = first.strip_prefix("# version ").unwrap().parse().unwrap();
            assert_eq!(text, rule_version(v), "round {round}: partial rule file");
        }
    }
    assert!(
        acknowledged.len() > 20,
        "the child made progress: {} records",
        acknowledged.len()
    );
    // The session never finished: a restarted server offers it for resuming.
    assert_eq!(
        interrupted_sessions(dir.path()),
        vec![dir.path().join("teach.log")]
    );
}

#[test]
fn a_finished_session_is_not_offered_for_resuming() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = InstructionLog::create(dir.path(), "done").unwrap();
    log.append(&[
        record(0),
        Record::Finished {
            status: "completed".into(),
        },
    ])
    .unwrap();
    assert!(interrupted_sessions(dir.path()).is_empty());
    // An earlier log is never overwritten.
    assert!(InstructionLog::create(dir.path(), "done").is_err());
}
