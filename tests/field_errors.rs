//! Refusals of the instruction dialog for the person at the field: a bad value in a taught
//! choice keeps its `field` path and `error` for programs and adds a `message` in plain words —
//! the parameter named in words, the limit and the value with units, no JSON path, no code
//! quotes, no Rust debug text (`tests/browser` shows it next to the field).

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_tests::{Server, http, wait_final};

/// No internals in what a person reads.
#[track_caller]
fn plain(message: &str) {
    for internal in ["params[", "`", "CCell", "Some(", "::", "value.number"] {
        assert!(!message.contains(internal), "{internal:?} in {message:?}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_bad_value_in_the_dialog_is_refused_in_words_with_units() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let (status, created) = http(
        "POST",
        &format!("{base}/api/teach"),
        &json!({"operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}], "operator": "ada"}).to_string(),
    )
    .await;
    assert_eq!(status, 201, "{created}");
    let id = created["session"].as_u64().unwrap();
    let command = |name: &str, body: Value| {
        let url = format!("{base}/api/sessions/{id}/{name}");
        async move { http("POST", &url, &body.to_string()).await }
    };
    let (status, v) = command("run", json!({"operator": "ada"})).await;
    assert_eq!(status, 200, "{v}");
    let doc = wait_final(&base, id).await;
    assert_eq!(doc["state"], "needs_instruction", "{doc}");

    // Every offered parameter with a bound (the grip force, the force guard, the torque limit,
    // the search radius), given a negative number.
    let offers = doc["question"]["offers"].as_array().unwrap();
    let mut numbers = 0;
    for offer in offers {
        for p in offer["params"].as_array().unwrap() {
            let (Some(unit), true) = (p["unit"].as_str(), p["number_allowed"] == true) else {
                continue;
            };
            let bounded = ["force_n", "force_limit_n", "max_torque_nm", "radius_m"];
            if unit.is_empty() || !bounded.contains(&p["name"].as_str().unwrap_or("")) {
                continue;
            }
            // The bad number first (so its path is `params[0]`), the other required
            // parameters with their first offered value.
            let mut params = vec![json!({"name": p["name"], "value": {"number": -50.0}})];
            for other in offer["params"].as_array().unwrap() {
                if other["name"] != p["name"] && other["required"] == true {
                    params.push(
                        json!({"name": other["name"], "value": other["options"][0]["value"]}),
                    );
                }
            }
            let choice = json!({"operator": "ada", "action": offer["action"], "params": params});
            let (status, v) = command("choose", choice).await;
            assert_eq!(status, 400, "{v}");
            assert_eq!(v["field"], "params[0].value.number", "the path stays: {v}");
            let message = v["message"].as_str().unwrap();
            plain(message);
            assert!(
                message.contains("you entered −50") && message.contains(&format!(" {unit}")),
                "{message}"
            );
            assert!(message.contains("must be more than"), "{message}");
            numbers += 1;
        }
    }
    assert!(numbers > 0, "no numeric parameter offered: {offers:?}");

    // A position with an offset far out of bounds names the offset, not the path.
    let (status, v) = command(
        "choose",
        json!({"operator": "ada", "action": "gross_motion", "params": [{"name": "target",
            "value": {"position": {"kind": "pre", "of": "gripped", "offset_m": [0.0, 0.0, 5.0]}}}]}),
    )
    .await;
    assert_eq!(status, 400, "{v}");
    assert!(v["field"].as_str().unwrap().starts_with("params[0]"), "{v}");
    plain(v["message"].as_str().unwrap());

    // The refusals changed nothing: the question is still open.
    let (_, doc) = http("GET", &format!("{base}/api/sessions/{id}"), "").await;
    assert_eq!(doc["state"], "needs_instruction", "{doc}");
    drop(server);
}

/// The same refusal on the page: next to the grip force, in words, cleared by the next answer.
#[test]
fn a_bad_grip_force_is_shown_next_to_its_field_on_the_page() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    wismo_tests::run_browser_script("field_errors.mjs", &server);
}
