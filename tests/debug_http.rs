//! Debugging a REST plan session as CLIPS users do: a breakpoint on a rule pauses the session
//! before that rule fires (the session document and its events say so), the agenda shown at
//! that moment lists the waiting activations in the order they then fire, the watch log
//! filters the firings, and bad breakpoints and filters are refused naming the field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use wismo_tests::{Server, http, wait_final};

/// Polls the session until `done` holds for its document (at most 120 s).
async fn wait_for(base: &str, id: u64, done: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let (_, v) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
        if done(&v) {
            return v;
        }
        assert!(Instant::now() < deadline, "waited in vain: {v}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

fn names(list: &Value, key: &str) -> Vec<String> {
    list.as_array()
        .unwrap()
        .iter()
        .map(|a| a[key].as_str().unwrap().to_owned())
        .collect()
}

#[test]
fn a_rule_breakpoint_pauses_a_plan_session_and_the_agenda_tells_what_fires_next() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording", "--speed", "0"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let plan = json!({"operations": [
            {"operator": "put", "gripped": "probe_1", "target": "freezer"}
        ], "run": false});
        let created = wismo_tests::post_plan(&base, &plan).await;
        let id = created["session"].as_u64().unwrap();
        let bp = format!("{base}/api/sessions/{id}/breakpoints");

        // Bad breakpoints: each refused at its field, nothing set.
        for (body, field) in [
            (json!({"breakpoints": [{"kind": "rule", "name": "pick_grip"}, {"kind": "when", "name": "x"}]}), "breakpoints[1].kind"),
            (json!({"breakpoints": [{"kind": "action", "name": "teleport"}]}), "breakpoints[0].name"),
            (json!({"breakpoints": [{"kind": "deviation", "name": "late"}]}), "breakpoints[0].name"),
            (json!({"breakpoints": [{"kind": "rule", "name": "no_such_rule"}]}), "breakpoints[0].name"),
            (json!({"breakpoints": [{"kind": "rule"}]}), "breakpoints[0]"),
        ] {
            let (status, v) = http("PUT", &bp, &body.to_string()).await;
            assert_eq!(status, 400, "{body} → {v}");
            assert!(v["field"].as_str().unwrap().starts_with(field), "{body} → {v}");
        }
        let (_, v) = http("GET", &bp, "").await;
        assert_eq!(v["breakpoints"], json!([]), "{v}");

        // A breakpoint on the action rule that grips.
        let (status, v) = http(
            "PUT",
            &bp,
            &json!({"breakpoints": [{"kind": "rule", "name": "pick_grip"}]}).to_string(),
        )
        .await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["breakpoints"], json!([{"kind": "rule", "name": "pick_grip"}]));
        let (status, v) = http("POST", &format!("{base}/api/sessions/{id}/run"), "{}").await;
        assert_eq!(status, 200, "{v}");
        let doc = wait_for(&base, id, |v| !v["breakpoint"].is_null()).await;
        assert_eq!(doc["state"], "paused", "{doc}");
        assert_eq!(doc["breakpoint"]["breakpoint"], json!({"kind": "rule", "name": "pick_grip"}));
        assert_eq!(doc["breakpoint"]["phase"], "select");
        // The event stream has it, before the pause.
        let events = doc["events"].as_array().unwrap();
        let hit = events.iter().position(|e| e["kind"] == "breakpoint_hit").expect("breakpoint_hit event");
        assert_eq!(events[hit]["hit"]["breakpoint"]["name"], "pick_grip");
        assert!(
            events[hit + 1..].iter().any(|e| e["kind"] == "status" && e["state"] == "paused"),
            "{:?}",
            &events[hit..]
        );
        // pick_grip has not fired yet.
        let (_, fired) = http("GET", &format!("{base}/api/sessions/{id}/firings?rule=pick_grip"), "").await;
        assert_eq!(fired["firings"], json!([]), "{fired}");
        let fired_before = fired["total"].as_u64().unwrap();
        assert!(fired_before > 0);

        // The agenda: pick_grip first, each activation with the keys of the order.
        let (status, agenda) = http("GET", &format!("{base}/api/sessions/{id}/agenda"), "").await;
        assert_eq!(status, 200, "{agenda}");
        assert_eq!(agenda["phase"], "select");
        let activations = agenda["activations"].as_array().unwrap();
        assert_eq!(activations[0]["rule"], "pick_grip", "{agenda}");
        for a in activations {
            for key in ["tier", "salience", "class_depth", "conditions", "recency", "phase", "facts"] {
                assert!(!a[key].is_null(), "{key} missing in {a}");
            }
        }
        let listed: Vec<String> = activations
            .iter()
            .filter(|a| a["held_back"] == false)
            .map(|a| a["rule"].as_str().unwrap().to_owned())
            .collect();

        // Kept on resume: step once (past it), then clear it and run to the end.
        let (status, v) = http("POST", &format!("{base}/api/sessions/{id}/step"), "{}").await;
        assert_eq!(status, 200, "{v}");
        let (_, v) = http("GET", &bp, "").await;
        assert_eq!(v["breakpoints"].as_array().unwrap().len(), 1, "kept: {v}");
        assert!(v["hit"].is_null(), "{v}");
        let (_, after) = http(
            "GET",
            &format!("{base}/api/sessions/{id}/firings?limit=10000"),
            "",
        )
        .await;
        let fired: Vec<String> = after["firings"].as_array().unwrap()[fired_before as usize..]
            .iter()
            .map(|f| f["rule"].as_str().unwrap().to_owned())
            .collect();
        assert_eq!(fired[0], "pick_grip", "{fired:?}");
        let mut at = 0;
        for f in &fired {
            match listed[at..].iter().position(|n| n == f) {
                Some(p) => at += p + 1,
                None => assert!(
                    !listed[..at].contains(f),
                    "`{f}` fired out of the listed order {listed:?}: {fired:?}"
                ),
            }
        }
        let (status, _) = http("PUT", &bp, &json!({"breakpoints": []}).to_string()).await;
        assert_eq!(status, 200);
        http("POST", &format!("{base}/api/sessions/{id}/run"), "{}").await;
        let end = wait_final(&base, id).await;
        assert_eq!(end["state"], "completed", "{end}");

        // The watch log: by rule, kind, object, operation; bad filters refused.
        let watch = |q: &str| {
            let u = format!("{base}/api/sessions/{id}/firings?{q}");
            async move { http("GET", &u, "").await }
        };
        let (_, v) = watch("rule=pick_grip,pick_lift").await;
        let rules = names(&v["firings"], "rule");
        assert_eq!(rules, ["pick_grip", "pick_lift"], "{v}");
        let (_, v) = watch("kind=classify").await;
        assert!(names(&v["firings"], "rule_kind").iter().all(|k| k == "classify"), "{v}");
        assert!(!v["firings"].as_array().unwrap().is_empty());
        let (_, v) = watch("object=probe_1&limit=3").await;
        assert_eq!(v["firings"].as_array().unwrap().len(), 3, "{v}");
        let (_, v) = watch("operation=1").await;
        assert_eq!(v["firings"], json!([]), "{v}");
        for (q, field) in [("kind=magic", "kind"), ("limit=0", "limit")] {
            let (status, v) = watch(q).await;
            assert_eq!((status, v["field"].as_str()), (400, Some(field)), "{q} → {v}");
        }
        let (status, _) = watch("colour=red").await;
        assert_eq!(status, 400);
    });
}
