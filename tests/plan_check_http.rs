//! `POST /api/plans/check` against the real `wismo` binary: a plan's text is checked against a
//! world line by line as a session would check it before anything moves — syntax, operator,
//! objects, their classes, room in the containers — with blank and comment lines passed over,
//! on the server's world and on another listed one; a bad request is a 400 on its field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use serde_json::{Value, json};
use wismo_tests::{Server, http};

fn line(v: &Value, n: usize) -> &Value {
    &v["lines"][n - 1]
}

#[test]
fn a_plan_is_checked_line_by_line_against_a_world() {
    let _machine = wismo_tests::shared();
    let server = Server::start("space-lab", &["--no-recording"]);
    let base = server.url.trim_end_matches('/').to_owned();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let check = |body: Value| {
            let u = format!("{base}/api/plans/check");
            async move { http("POST", &u, &body.to_string()).await }
        };
        // A good plan: every operation line fine, the comment and the blank line passed over.
        let (status, v) = check(json!({"text": "# stow two\nput, probe_1, freezer\n\nput, probe_2, freezer_b"})).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["world"], "space-lab");
        assert_eq!(v["ok"], true, "{v}");
        assert_eq!(v["operations"], 2, "{v}");
        let kinds: Vec<&str> = v["lines"].as_array().unwrap().iter().map(|l| l["kind"].as_str().unwrap()).collect();
        assert_eq!(kinds, ["blank", "operation", "blank", "operation"], "{v}");

        // Each bad line named with its reason; the good ones beside them stay fine.
        let (status, v) = check(json!({"text": "put, probe_1, freezer\nput probe_2\nfly, probe_2, freezer\nput, probe_3, nowhere\nput, probe_4, rack_1"})).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["ok"], false, "{v}");
        assert_eq!(line(&v, 1)["problems"], json!([]), "{v}");
        let reason = |n: usize| line(&v, n)["problems"][0].as_str().unwrap_or_default().to_owned();
        assert!(reason(2).contains("operator, gripped, target"), "{v}");
        assert!(reason(3).contains("fly"), "{v}");
        assert!(reason(4).contains("nowhere"), "{v}");
        assert!(reason(5).contains("container"), "rack_1 is no container: {v}");
        for n in 2..=5 {
            assert_eq!(line(&v, n)["kind"], "error", "line {n}: {v}");
        }

        // Room by then: the fourth probe into a freezer of three places is refused on its line.
        let (status, v) = check(json!({"world": "space-lab", "text": "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\nput, probe_4, freezer"})).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["ok"], false, "{v}");
        assert_eq!(line(&v, 3)["problems"], json!([]), "{v}");
        assert!(line(&v, 4)["problems"][0].as_str().unwrap().contains("freezer"), "{v}");

        // Another listed world; an empty plan; bad requests.
        let (status, v) = check(json!({"world": "assembly", "text": "put, probe_1, freezer"})).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["world"], "assembly");
        assert_eq!(v["ok"], false, "space-lab's objects are not in assembly: {v}");
        let (status, v) = check(json!({"text": "\n# nothing\n"})).await;
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["ok"], false, "{v}");
        assert!(v["problems"][0].as_str().unwrap().contains("no operations"), "{v}");
        for (body, field) in [
            (json!({"world": "nope", "text": "put, probe_1, freezer"}), "world"),
            (json!({"text": 3}), "text"),
            (json!({"text": "", "plan": "x"}), ""),
        ] {
            let (status, v) = check(body.clone()).await;
            assert_eq!(status, 400, "{body}: {v}");
            assert!(v["field"].as_str().unwrap_or_default().starts_with(field), "{body}: {v}");
        }
    });
}
