//! `GET /api/openapi.json`: the OpenAPI 3.1 document of `/api`, made from the handlers' own
//! `#[utoipa::path]` attributes and the wire types' `ToSchema` derives (their doc comments are
//! the descriptions); `web/api.html` renders it.
//!
//! What the attributes do not say is added here, once for every operation, as the middleware
//! in front of `/api` ([`crate::router`]) does it:
//!
//! - the bearer scheme: every write needs `Authorization: Bearer <token>`, a read needs it on a
//!   bind other than loopback ([`crate::access`]);
//! - the refusals any operation may get from that middleware: 401 (no or a wrong token), 408
//!   (over [`wismo_runtime::limits::REQUEST_TIMEOUT`]), 413 (a body over [`wismo_runtime::MAX_BODY_BYTES`]);
//! - the `/api/teach/...` aliases, which are routed to the handlers of `/api/sessions/...`.
//!
//! *Invariant:* every route of [`super::routes`] is a path of the document (a test reads the
//! router's definition and compares).

use std::sync::LazyLock;

use axum::http::header;
use axum::response::{IntoResponse, Response};
use utoipa::OpenApi as _;
use utoipa::openapi::path::{Operation, PathItem};
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme};
use utoipa::openapi::{Content, Ref, RefOr, ResponseBuilder};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;

/// The name of the bearer scheme in `components.securitySchemes`.
const BEARER: &str = "bearer";

/// The paths the `/api/teach/...` routes share with `/api/sessions/...` (the router sends them
/// to the same handlers).
const TEACH_ALIASES: &[&str] = &[
    "/api/sessions/{id}",
    "/api/sessions/{id}/events",
    "/api/sessions/{id}/{command}",
];

#[derive(utoipa::OpenApi)]
#[openapi(
    info(
        title = "WISMO teach-in workbench",
        description = "The REST and WebSocket API of the WISMO teach-in workbench: the world \
                       and the robot, the worlds a user creates and edits, boxes dropped into the cell, gross-motion planning, plan \
                       and teaching sessions, the rule library and the recordings. Every body \
                       is JSON (a plan may also be text); every failure answers a status and \
                       an `Error` body. Units are in the field names (`_m`, `_rad`, `_n`, `_s`).",
    ),
    paths(
        super::world::world,
        super::world::robot_state,
        super::world::viz,
        super::obstacles::list,
        super::obstacles::drop_obstacle,
        super::obstacles::move_obstacle,
        super::obstacles::remove_obstacle,
        super::plan::plan,
        super::sessions::create,
        super::plan_check::check,
        super::sessions::list,
        super::sessions::get,
        super::sessions::events,
        super::sessions::command,
        super::sessions::create_teaching,
        super::debug::agenda,
        super::debug::breakpoints,
        super::debug::set_breakpoints,
        super::debug::firings,
        super::debug::situation,
        super::operators::list,
        super::operators::declare,
        super::rules::index,
        super::rules::graph,
        super::rules::undo_accept,
        super::rules::reload,
        super::rules::edit_rule,
        super::rules::delete_demonstration,
        super::rules::delete_rule,
        super::rules::change_rule,
        super::recordings::index,
        super::recordings::download,
        super::recordings::recreate,
        super::worlds::list,
        super::worlds::create,
        super::worlds::get,
        super::worlds::replace,
        super::worlds::delete,
        super::worlds::undo,
        super::worlds::control,
        super::worlds::put_mesh,
        super::worlds::part_upload,
        super::worlds::release,
        super::worlds::history,
        super::worlds::put_part,
        super::worlds::delete_part,
        super::worlds::put_position,
        super::worlds::delete_position,
        super::worlds::put_initial_state,
        super::worlds::put_initial_subject,
        super::worlds::delete_initial_subject,
        super::jog::arm,
        super::jog::jog,
        super::jog::capture,
        document,
    ),
    components(schemas(
        wismo_runtime::wire::EventDto,
        wismo_runtime::wire::SessionDto,
        wismo_runtime::wire::ErrorBodyDto,
        wismo_runtime::wire::SessionCommand,
        super::rules::RuleChange,
    )),
    modifiers(&Access, &TeachAliases),
    tags(
        (name = "world", description = "The loaded world, the robot and the viewer"),
        (name = "obstacles", description = "Boxes users drop into the cell (only the radar sees them)"),
        (name = "plan", description = "One gross motion planned in the world's c-space"),
        (name = "sessions", description = "Plan sessions: the rule-driven cycle on the simulated cell"),
        (name = "teach", description = "Teaching sessions: the operator answers the questions"),
        (name = "debugging", description = "A session's agenda, breakpoints and firing log"),
        (name = "operators", description = "The declared operators: the verbs a plan may use"),
        (name = "rules", description = "The rule library: hand-written and learned rules"),
        (name = "recordings", description = "Recordings and instruction logs of past sessions"),
        (name = "worlds", description = "The shipped worlds and the user's: created, edited by part, undone"),
        (name = "meta", description = "This document"),
    )
)]
struct ApiDoc;

/// The document, as `GET /api/openapi.json` answers it.
pub fn document_json() -> Result<String, AppError> {
    static JSON: LazyLock<Result<String, String>> = LazyLock::new(|| {
        ApiDoc::openapi()
            .to_pretty_json()
            .map_err(|e| e.to_string())
    });
    JSON.clone()
        .map_err(|e| AppError::internal(format!("the API document: {e}")))
}

/// `GET /api/openapi.json`: this document (OpenAPI 3.1), made from the handlers and the wire
/// types; `/api.html` shows it.
#[utoipa::path(
    get,
    path = "/api/openapi.json",
    operation_id = "openapi_document",
    tag = "meta",
    responses((status = 200, description = "The OpenAPI 3.1 document", body = serde_json::Value))
)]
pub(super) async fn document() -> Result<Response, ApiError> {
    Ok((
        [(header::CONTENT_TYPE, "application/json")],
        document_json()?,
    )
        .into_response())
}

/// Every operation with its method.
fn operations(item: &mut PathItem) -> impl Iterator<Item = (&'static str, &mut Operation)> {
    [
        ("get", item.get.as_mut()),
        ("put", item.put.as_mut()),
        ("post", item.post.as_mut()),
        ("delete", item.delete.as_mut()),
        ("patch", item.patch.as_mut()),
        ("head", item.head.as_mut()),
        ("options", item.options.as_mut()),
        ("trace", item.trace.as_mut()),
    ]
    .into_iter()
    .filter_map(|(method, op)| op.map(|op| (method, op)))
}

/// A response with an `Error` body.
fn error_response(description: &str) -> RefOr<utoipa::openapi::Response> {
    ResponseBuilder::new()
        .description(description)
        .content(
            "application/json",
            Content::new(Some(Ref::from_schema_name("Error"))),
        )
        .build()
        .into()
}

/// The bearer scheme, the operations that need it and the middleware's refusals.
struct Access;

impl utoipa::Modify for Access {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        let components = doc.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            BEARER,
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some(
                        "The server's access token (`$WISMO_TOKEN`, or the token file the \
                         server prints at start). Every write needs it; reads need it unless \
                         the server is bound to loopback.",
                    ))
                    .build(),
            ),
        );
        for item in doc.paths.paths.values_mut() {
            for (method, op) in operations(item) {
                let read = method == "get" || method == "head";
                // `{}` makes the token optional: a loopback server answers reads without it.
                op.security = Some(if read {
                    vec![
                        SecurityRequirement::default(),
                        SecurityRequirement::new(BEARER, Vec::<String>::new()),
                    ]
                } else {
                    vec![SecurityRequirement::new(BEARER, Vec::<String>::new())]
                });
                let responses = &mut op.responses.responses;
                let unauthorized = if read {
                    "No or a wrong token (a server bound to another address than loopback)"
                } else {
                    "No or a wrong token"
                };
                responses
                    .entry("401".into())
                    .or_insert_with(|| error_response(unauthorized));
                responses.entry("408".into()).or_insert_with(|| {
                    error_response(&format!(
                        "The request took longer than the server allows ({} s)",
                        wismo_runtime::limits::REQUEST_TIMEOUT.as_secs()
                    ))
                });
                if op.request_body.is_some() {
                    responses.entry("413".into()).or_insert_with(|| {
                        error_response(&format!(
                            "The body is larger than the server reads ({} KiB)",
                            wismo_runtime::MAX_BODY_BYTES / 1024
                        ))
                    });
                }
            }
        }
    }
}

/// The `/api/teach/...` routes: the same operations as `/api/sessions/...`, tagged `teach`.
struct TeachAliases;

impl utoipa::Modify for TeachAliases {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        let paths = std::mem::take(&mut doc.paths.paths);
        let mut aliases = Vec::new();
        for (path, item) in &paths {
            if TEACH_ALIASES.contains(&path.as_str()) {
                let mut alias = item.clone();
                for (_, op) in operations(&mut alias) {
                    op.tags = Some(vec!["teach".into()]);
                    op.operation_id = op.operation_id.as_ref().map(|id| format!("teach_{id}"));
                    op.description = Some(format!(
                        "The teaching alias of `{path}`: the same command on the same \
                         sessions.\n\n{}",
                        op.description.as_deref().unwrap_or_default()
                    ));
                }
                aliases.push((path.replacen("/api/sessions/", "/api/teach/", 1), alias));
            }
        }
        // The aliases follow `POST /api/teach`, as in the router.
        for (path, item) in paths {
            let teach = path == "/api/teach";
            doc.paths.paths.insert(path, item);
            if teach {
                for (path, item) in aliases.drain(..) {
                    doc.paths.paths.insert(path, item);
                }
            }
        }
        for (path, item) in aliases {
            doc.paths.paths.insert(path, item);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use wismo_runtime::wire::ErrorBodyDto;

    fn doc() -> serde_json::Value {
        serde_json::from_str(&document_json().unwrap()).unwrap()
    }

    #[test]
    fn every_error_body_is_an_error_of_the_document() {
        let mut controller = serde_json::Map::new();
        controller.insert("controller".into(), "ada".into());
        let mut conflicts = serde_json::Map::new();
        conflicts.insert("conflicts".into(), serde_json::json!([]));
        let errors = [
            AppError::NotFound("x".into()),
            AppError::BadRequest("x".into()),
            AppError::BadField {
                field: "params[0].value".into(),
                message: "x".into(),
            },
            AppError::ConflictWith {
                message: "x".into(),
                detail: controller,
            },
            AppError::ConflictWith {
                message: "x".into(),
                detail: conflicts,
            },
            AppError::Conflict("x".into()),
            AppError::Unprocessable("x".into()),
            AppError::Unauthorized("x".into()),
            AppError::Forbidden("x".into()),
            AppError::TooManyRequests("x".into()),
            AppError::Unavailable("x".into()),
            AppError::MethodNotAllowed("x".into()),
            AppError::internal("x"),
        ];
        let doc = doc();
        let properties = doc["components"]["schemas"]["Error"]["properties"]
            .as_object()
            .unwrap();
        for e in errors {
            let body = e.body();
            // Unknown keys are refused: a new key of an error body must be documented.
            let parsed: ErrorBodyDto =
                serde_json::from_value(body.clone()).unwrap_or_else(|err| panic!("{body}: {err}"));
            assert_eq!(parsed.error, e.to_string());
            for key in body.as_object().unwrap().keys() {
                assert!(properties.contains_key(key), "{key} of {body}");
            }
        }
    }

    #[test]
    fn writes_need_the_token_and_reads_may_have_it() {
        let doc = doc();
        assert_eq!(doc["openapi"], "3.1.0");
        assert_eq!(
            doc["components"]["securitySchemes"][BEARER]["scheme"],
            "bearer"
        );
        let plan = &doc["paths"]["/api/plan"]["post"];
        assert_eq!(plan["security"], serde_json::json!([{ BEARER: [] }]));
        assert!(plan["responses"]["413"].is_object());
        let world = &doc["paths"]["/api/world"]["get"];
        assert_eq!(world["security"], serde_json::json!([{}, { BEARER: [] }]));
        assert!(world["responses"]["401"].is_object());
        assert!(world["responses"].get("413").is_none());
    }

    #[test]
    fn the_teaching_aliases_are_their_own_operations() {
        let doc = doc();
        let paths = doc["paths"].as_object().unwrap();
        for path in TEACH_ALIASES {
            let alias = path.replacen("/api/sessions/", "/api/teach/", 1);
            let (a, b) = (&paths[*path], &paths[&alias]);
            let method = if path.ends_with("{command}") {
                "post"
            } else {
                "get"
            };
            assert_eq!(b[method]["tags"], serde_json::json!(["teach"]), "{alias}");
            assert_eq!(
                b[method]["operationId"],
                format!("teach_{}", a[method]["operationId"].as_str().unwrap())
            );
            assert_eq!(a[method]["responses"], b[method]["responses"]);
        }
        let keys: Vec<&String> = paths.keys().collect();
        let teach = keys.iter().position(|k| *k == "/api/teach").unwrap();
        assert_eq!(keys[teach + 1], "/api/teach/{id}");
    }
}
