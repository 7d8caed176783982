//! Operators as data over HTTP (`GET /api/operators`, `POST /api/operators`) and the learned
//! rules' deletion (`DELETE /api/rules/{name}`), through `tower::ServiceExt::oneshot` on the
//! in-process router, with a learned folder the test can read.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use std::path::Path;

use axum::Router;
use serde_json::{Value, json};

/// `inspect`, a verb the repository does not ship (`tests/fixtures/inspect.rules`).
fn inspect() -> String {
    std::fs::read_to_string(wismo_tests::repo_root().join("tests/fixtures/inspect.rules")).unwrap()
}

/// The ten shipped operators, in declaration order.
const SHIPPED: &[&str] = &[
    "get",
    "put",
    "place",
    "insert",
    "mate",
    "remove",
    "pick_tool",
    "return_tool",
    "screw",
    "unscrew",
];

async fn call(app: &Router, method: &str, uri: &str, body: Option<Value>) -> (u16, Value) {
    wismo_tests::call_app(app, method, uri, body).await
}

/// `POST /api/plans` of one operation, paused.
async fn post_plan(app: &Router, operator: &str, gripped: &str, target: &str) -> (u16, Value) {
    let plan = json!({
        "operations": [{"operator": operator, "gripped": gripped, "target": target}],
        "run": false
    });
    call(app, "POST", "/api/plans", Some(plan)).await
}

fn names(list: &Value) -> Vec<String> {
    list.as_array()
        .expect("a JSON list")
        .iter()
        .map(|o| o["name"].as_str().unwrap().to_owned())
        .collect()
}

#[tokio::test]
async fn the_shipped_operators_are_listed_with_roles_goal_and_checks() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    let app = wismo_tests::in_process_app_in(dir.path(), false);
    let (status, list) = call(&app, "GET", "/api/operators", None).await;
    assert_eq!(status, 200, "{list}");
    assert_eq!(names(&list), SHIPPED);
    let put = &list[1];
    assert_eq!(
        put["roles"],
        json!([
            {"role": "gripped", "variable": "?g", "class": "part"},
            {"role": "target", "variable": "?t", "class": "container"}
        ])
    );
    assert_eq!(
        put["goal"],
        json!([
            "?g.location == ?t",
            "gripper.holding == none",
            "robot.at == pre(?t)"
        ])
    );
    assert_eq!(put["checks"], json!(["room(?t, ?g)"]));
    assert_eq!(put["source"], "shipped");
    assert_eq!(put["origin"], "rules/operators/handling.rules:13");
    // `get` takes the object in hand: no room to check.
    assert_eq!(list[0]["checks"], json!([]));
    assert_eq!(list[0]["roles"][1]["class"], "object");
}

#[tokio::test]
async fn a_declared_operator_is_saved_listed_and_planned_at_once() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    let app = wismo_tests::in_process_app_in(dir.path(), false);

    // Not declared yet: the plan check refuses the verb, naming the declared ones.
    let (status, refused) = post_plan(&app, "inspect", "probe_1", "camera_mast").await;
    assert_eq!(status, 400, "{refused}");
    assert_eq!(
        refused["error"],
        format!(
            "plan line 1: unknown operator `inspect` (known: {})",
            SHIPPED.join(", ")
        )
    );

    let (status, declared) = call(
        &app,
        "POST",
        "/api/operators?operator=ada",
        Some(json!({ "text": inspect() })),
    )
    .await;
    assert_eq!(status, 201, "{declared}");
    assert_eq!(declared["name"], "inspect");
    assert_eq!(declared["source"], "declared");
    assert_eq!(
        declared["origin"],
        "rules/learned/operators/inspect.rules:1"
    );
    assert_eq!(
        declared["goal"],
        json!([
            "?g.inspected_at == ?t",
            "gripper.holding == none",
            "robot.at == pre(?g)"
        ])
    );
    assert_eq!(declared["roles"][1]["class"], "mast");

    // Saved as learned rules are: a file of its own, journalled.
    let file = dir.path().join("learned/operators/inspect.rules");
    let text = std::fs::read_to_string(&file).unwrap();
    assert_eq!(text, declared["text"].as_str().unwrap());
    assert!(text.starts_with("operator inspect\n"), "{text}");
    let journal = std::fs::read_to_string(dir.path().join("learned/changes.log")).unwrap();
    let last: Value = serde_json::from_str(journal.lines().last().unwrap()).unwrap();
    assert_eq!(last["change"], "declared_operator");
    assert_eq!(last["by"], "ada");
    assert_eq!(last["detail"], "inspect");

    let (_, list) = call(&app, "GET", "/api/operators", None).await;
    let mut want: Vec<&str> = SHIPPED.to_vec();
    want.push("inspect");
    assert_eq!(names(&list), want);

    // Planned at once: the plan check accepts it, a session starts (paused, on the rules,
    // which know nothing of `inspect`).
    let (status, session) = post_plan(&app, "inspect", "probe_1", "camera_mast").await;
    assert_eq!(status, 201, "{session}");
    assert_eq!(session["state"], "paused", "{session}");
    // Its roles' classes are checked like the shipped operators' ...
    let (status, wrong) = post_plan(&app, "inspect", "probe_1", "freezer").await;
    assert_eq!(status, 400, "{wrong}");
    assert_eq!(
        wrong["error"],
        "plan line 1: `inspect` needs a target object of class `mast`, but `freezer` is a `freezer_unit`"
    );
    // ... and an unknown verb is refused naming every declared operator, `inspect` among them.
    let (status, unknown) = post_plan(&app, "juggle", "probe_1", "camera_mast").await;
    assert_eq!(status, 400, "{unknown}");
    assert_eq!(
        unknown["error"],
        format!(
            "plan line 1: unknown operator `juggle` (known: {})",
            want.join(", ")
        )
    );

    // A server started again on the same folder knows it.
    let again = wismo_tests::in_process_app_in(dir.path(), false);
    let (_, list) = call(&again, "GET", "/api/operators", None).await;
    assert_eq!(names(&list), want);
}

#[tokio::test]
async fn bad_declarations_are_refused_and_change_nothing() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    let app = wismo_tests::in_process_app_in(dir.path(), false);
    let cases: Vec<(Value, u16, &str)> = vec![
        // Malformed: the diagnostics say where, the file being the field.
        (
            json!({"text": "operator weigh\n  summary \"weigh it\"\n  roles gripped ?g isa part, target ?t isa scale\n  goal state ?g.weight > 3\n"}),
            400,
            "at `text`: text:4:8: error: expected `==` in a goal condition, found `>`",
        ),
        (
            json!({"text": "operator weigh\n  summary weigh\n"}),
            400,
            "at `text`: text:2:11: error: expected a quoted summary",
        ),
        // Taken: a shipped name.
        (
            json!({"text": inspect().replace("operator inspect", "operator put")}),
            409,
            "operator `put` is already declared at rules/operators/handling.rules:13: choose another name",
        ),
        // Nothing but the declaration.
        (
            json!({"text": format!("{}\nrule r kind action when operation inspect ?g ?t then action open_gripper\n", inspect())}),
            400,
            "at `text`: expected the `operator` declaration alone",
        ),
        (
            json!({"text": "# nothing\n"}),
            400,
            "at `text`: expected exactly one `operator` declaration, found 0",
        ),
        (json!({}), 400, "at `.`: missing field `text`"),
        (json!({"text": 3}), 400, "at `text`: invalid type"),
    ];
    for (body, status, error) in cases {
        let (got, answer) = call(&app, "POST", "/api/operators", Some(body.clone())).await;
        assert_eq!(got, status, "{body}: {answer}");
        let message = answer["error"].as_str().unwrap_or_default();
        assert!(message.starts_with(error), "{body}: {answer}");
    }
    let (_, malformed) = call(
        &app,
        "POST",
        "/api/operators",
        Some(json!({"text": "operator weigh\n  summary \"\"\n  roles gripped ?g isa part, target ?g isa scale\n  goal state ?g.at == x\n"})),
    )
    .await;
    assert_eq!(malformed["field"], "text");
    assert_eq!(
        malformed["diagnostics"],
        json!([
            "text:1:10: error: expected a summary that says what the operator does, found an empty one",
            "text:3:37: error: expected a target variable other than the gripped one, found `?g` again"
        ])
    );
    let (_, list) = call(&app, "GET", "/api/operators", None).await;
    assert_eq!(names(&list), SHIPPED);
    assert!(!dir.path().join("learned/operators").exists());
}

/// A learned rule, as the library writes it.
fn write_learned_rule(dir: &Path) {
    let learned = dir.join("learned");
    std::fs::create_dir_all(&learned).unwrap();
    std::fs::write(
        learned.join("put_probe_freezer_unit.rules"),
        "# provenance: demonstration=s1/op1 step=1 operator=ada at=2026-12-24T00:00:00Z operation=\"put, probe_1, freezer\"\n\
         rule put_probe_freezer_unit_open kind action\n  when operation put ?g ?t\n      ?g isa probe\n      state gripper.state == closed\n  then action open_gripper\n",
    )
    .unwrap();
}

#[tokio::test]
async fn delete_rule_removes_a_learned_rule_and_refuses_the_others() {
    let _machine = wismo_tests::shared();
    let dir = tempfile::tempdir().unwrap();
    write_learned_rule(dir.path());
    let app = wismo_tests::in_process_app_in(dir.path(), false);
    let learned_names = wismo_tests::learned_rule_names;
    let (status, rules) = call(&app, "GET", "/api/rules", None).await;
    assert_eq!(status, 200, "{rules}");
    assert_eq!(learned_names(&rules), ["put_probe_freezer_unit_open"]);

    let (status, change) = call(
        &app,
        "DELETE",
        "/api/rules/put_probe_freezer_unit_open?operator=ada",
        None,
    )
    .await;
    assert_eq!(status, 200, "{change}");
    assert_eq!(change["change"], "deleted", "{change}");
    assert_eq!(
        change["changed"],
        json!(["put_probe_freezer_unit_open"]),
        "{change}"
    );
    assert_eq!(change["learned"], 0, "{change}");

    let (_, rules) = call(&app, "GET", "/api/rules", None).await;
    assert!(learned_names(&rules).is_empty(), "{rules}");
    // Gone from the file too, and journalled.
    let file =
        std::fs::read_to_string(dir.path().join("learned/put_probe_freezer_unit.rules")).unwrap();
    assert!(!file.contains("rule put_probe_freezer_unit_open"), "{file}");
    let journal = std::fs::read_to_string(dir.path().join("learned/changes.log")).unwrap();
    let last: Value = serde_json::from_str(journal.lines().last().unwrap()).unwrap();
    assert_eq!(last["change"], "deleted");
    assert_eq!(last["by"], "ada");
    assert_eq!(last["rules"], json!(["put_probe_freezer_unit_open"]));

    // Deleted once: a second delete, a hand-written rule and an unknown name are 404s.
    for name in [
        "put_probe_freezer_unit_open",
        "pick_approach",
        "no_such_rule",
    ] {
        let (status, refused) = call(&app, "DELETE", &format!("/api/rules/{name}"), None).await;
        assert_eq!(status, 404, "{name}: {refused}");
        assert!(
            refused["error"].as_str().unwrap().contains(name),
            "{name}: {refused}"
        );
    }
}
