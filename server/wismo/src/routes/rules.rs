//! The rule base over REST: `GET /api/rules` lists every rule with where it is written, its
//! provenance and how often it fired; `GET /api/rules/graph?demonstration=<session>/op<N>` draws
//! the substrategy a demonstration showed as a graph of situations and actions.
//!
//! The rules are the server's one library ([`wismo_runtime::library`]): the hand-written files under
//! `rules/handling/` and the learned folder, whose provenance comments say which demonstration
//! produced each rule, who taught it and when it was accepted. Firing and success counts are
//! those of the sessions this server ran. Learned rules are managed here too: disable, enable,
//! delete a rule or a whole demonstration, undo the last accept (writes need the token).
//!
//! A graph comes from replaying the demonstration's instruction log ([`wismo_runtime::replay`]), so it
//! shows what was done, step by step, generalised to `?g` and `?t` as the recorder saw it. The
//! listing and the graphs are built by [`wismo_runtime::catalogue`]; this module parses and answers.

use axum::Json;
use axum::extract::{Path as UrlPath, Query, State};
use wismo_planning::{Demonstration, Library};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::library::Change;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{ByQuery, GraphDto, GraphQuery, LibraryChangeDto, RulesDto};

/// `GET /api/rules`.
#[utoipa::path(
    get,
    path = "/api/rules",
    operation_id = "list_rules",
    tag = "rules",
    responses((status = 200, description = "Every rule with its file, provenance and counts", body = RulesDto))
)]
pub(super) async fn index(State(state): State<AppState>) -> Result<Json<RulesDto>, ApiError> {
    let library = state.library().current();
    let counts = state.sessions().rule_totals();
    let recordings = state.store().dir().to_path_buf();
    let world = state.world_arc();
    let dto = tokio::task::spawn_blocking(move || {
        wismo_runtime::catalogue::catalogue(&library, &counts, &recordings, &world)
    })
    .await
    .map_err(|e| AppError::Internal(anyhow::anyhow!("reading the rules: {e}")))?;
    Ok(Json(dto))
}

async fn change(
    state: &AppState,
    f: impl FnOnce(&Library) -> Result<(Library, Change, ()), AppError> + Send + 'static,
) -> Result<Json<LibraryChangeDto>, AppError> {
    let library = state.library().clone();
    let (version, change) = tokio::task::spawn_blocking(move || {
        let mut seen = None;
        let (v, ()) = library.change(|current| {
            let (next, change, ()) = f(current)?;
            seen = Some(change.clone());
            Ok((next, change, ()))
        })?;
        Ok::<_, AppError>((v, seen))
    })
    .await
    .map_err(|e| AppError::internal(format!("changing the library: {e}")))??;
    let change = change.ok_or_else(|| AppError::internal("no change recorded"))?;
    Ok(Json(LibraryChangeDto {
        change: change.kind,
        changed: change.rules,
        learned: version.learned.len(),
        version: version.version,
    }))
}

/// A refusal of the library as an API error.
fn library_error(e: wismo_planning::LibraryError) -> AppError {
    use wismo_planning::LibraryError as E;
    match e {
        e @ (E::UnknownRule(_) | E::UnknownDemonstration(_)) => AppError::NotFound(e.to_string()),
        e @ E::NothingAccepted => AppError::Conflict(e.to_string()),
        e => AppError::internal(e),
    }
}

fn learned_rule<'a>(
    current: &'a Library,
    name: &str,
) -> Result<&'a wismo_planning::LearnedRule, AppError> {
    current.get(name).ok_or_else(|| {
        AppError::NotFound(format!(
            "no learned rule `{name}` (hand-written rules are changed in their files)"
        ))
    })
}

/// The changes of `POST /api/rules/{name}/{change}`, as the API document lists them.
#[derive(utoipa::ToSchema)]
#[schema(rename_all = "lowercase")]
#[allow(dead_code)] // Described, never constructed: the handler matches the path segment.
pub(super) enum RuleChange {
    /// The rule stays in the library but does not fire.
    Disable,
    /// A disabled rule fires again.
    Enable,
}

/// `POST /api/rules/{name}/{disable|enable}`: a learned rule is disabled in its file; a
/// hand-written one is switched off for this server's library (its file untouched; the learned
/// folder's `disabled-handwritten.txt` keeps the list), so no session loads it.
#[utoipa::path(
    post,
    path = "/api/rules/{name}/{change}",
    operation_id = "change_rule",
    tag = "rules",
    params(
        ("name" = String, Path, description = "A rule's name (learned or hand-written)"),
        ("change" = RuleChange, Path, description = "`disable` or `enable`"),
        ByQuery
    ),
    responses(
        (status = 200, description = "The library changed", body = LibraryChangeDto),
        (status = 404, description = "No rule of that name, or no such change", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn change_rule(
    State(state): State<AppState>,
    UrlPath((name, what)): UrlPath<(String, String)>,
    Query(q): Query<ByQuery>,
) -> Result<Json<LibraryChangeDto>, ApiError> {
    let enable = match what.as_str() {
        "disable" => false,
        "enable" => true,
        other => {
            return Err(ApiError(AppError::NotFound(format!(
                "no rule change `{other}` (disable, enable)"
            ))));
        }
    };
    let who = q.who();
    if state.library().current().learned.get(&name).is_none() {
        // A hand-written rule: switched off (or on) for this library, its file untouched.
        let library = state.library().clone();
        let (n, w) = (name.clone(), who.clone());
        let v =
            tokio::task::spawn_blocking(move || library.set_handwritten_enabled(&n, enable, &w))
                .await
                .map_err(|e| AppError::internal(format!("changing the library: {e}")))??;
        return Ok(Json(LibraryChangeDto {
            change: if enable {
                "enabled_handwritten"
            } else {
                "disabled_handwritten"
            }
            .to_owned(),
            changed: vec![name],
            learned: v.learned.len(),
            version: v.version,
        }));
    }
    Ok(change(&state, move |current| {
        learned_rule(current, &name)?;
        let mut next = current.clone();
        let done = if enable {
            next.enable(&name)
        } else {
            next.disable(&name)
        }
        .map_err(library_error)?;
        let kind = if enable { "enabled" } else { "disabled" };
        Ok((next, Change::new(kind, &who, done.changed(), None), ()))
    })
    .await?)
}

/// `DELETE /api/rules/{name}`.
#[utoipa::path(
    delete,
    path = "/api/rules/{name}",
    operation_id = "delete_rule",
    tag = "rules",
    params(("name" = String, Path, description = "A learned rule's name"), ByQuery),
    responses(
        (status = 200, description = "The rule is gone", body = LibraryChangeDto),
        (status = 404, description = "No learned rule of that name", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn delete_rule(
    State(state): State<AppState>,
    UrlPath(name): UrlPath<String>,
    Query(q): Query<ByQuery>,
) -> Result<Json<LibraryChangeDto>, ApiError> {
    let who = q.who();
    Ok(change(&state, move |current| {
        learned_rule(current, &name)?;
        let mut next = current.clone();
        let done = next.delete(&name).map_err(library_error)?;
        Ok((next, Change::new("deleted", &who, done.changed(), None), ()))
    })
    .await?)
}

/// `DELETE /api/rules/demonstrations/{demonstration}`: every rule a demonstration produced
/// (a rule that other demonstrations were merged into keeps them as its provenance).
#[utoipa::path(
    delete,
    path = "/api/rules/demonstrations/{demonstration}",
    operation_id = "delete_demonstration",
    tag = "rules",
    params(
        ("demonstration" = String, Path, description = "`<session>/op<N>`, URL-encoded"),
        ByQuery
    ),
    responses(
        (status = 200, description = "Its rules are gone", body = LibraryChangeDto),
        (status = 404, description = "No such demonstration", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn delete_demonstration(
    State(state): State<AppState>,
    UrlPath(demonstration): UrlPath<String>,
    Query(q): Query<ByQuery>,
) -> Result<Json<LibraryChangeDto>, ApiError> {
    let who = q.who();
    Ok(change(&state, move |current| {
        let mut next = current.clone();
        let done = next
            .delete_demonstration(&demonstration)
            .map_err(library_error)?;
        Ok((
            next,
            Change::new(
                "deleted_demonstration",
                &who,
                done.changed(),
                Some(demonstration),
            ),
            (),
        ))
    })
    .await?)
}

/// `POST /api/rules/undo-accept`: the rules the last accept added go, the rules it replaced
/// come back.
#[utoipa::path(
    post,
    path = "/api/rules/undo-accept",
    operation_id = "undo_accept",
    tag = "rules",
    params(ByQuery),
    responses(
        (status = 200, description = "The last accept is undone", body = LibraryChangeDto),
        (status = 409, description = "Nothing was accepted", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn undo_accept(
    State(state): State<AppState>,
    Query(q): Query<ByQuery>,
) -> Result<Json<LibraryChangeDto>, ApiError> {
    let who = q.who();
    Ok(change(&state, move |current| {
        let mut next = current.clone();
        let done = next.undo_last_accept().map_err(library_error)?;
        Ok((
            next,
            Change::new("undo_accept", &who, done.changed(), Some(done.describe())),
            (),
        ))
    })
    .await?)
}

/// `GET /api/rules/graph?demonstration=<session>/op<N>`.
#[utoipa::path(
    get,
    path = "/api/rules/graph",
    operation_id = "demonstration_graph",
    tag = "rules",
    params(GraphQuery),
    responses(
        (status = 200, description = "The demonstration's substrategy graph", body = GraphDto),
        (status = 400, description = "No or a malformed `demonstration`", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such log or demonstration", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "The log cannot be replayed", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn graph(
    State(state): State<AppState>,
    Query(q): Query<GraphQuery>,
) -> Result<Json<GraphDto>, ApiError> {
    let Some(id) = q.demonstration else {
        return Err(ApiError(AppError::BadRequest(
            "give `?demonstration=<session>/op<N>` (GET /api/rules lists them)".into(),
        )));
    };
    Ok(Json(demonstration(&state, &id).await?.0))
}

/// A demonstration by its id (`<session>/op<N>`) and its graph ([`wismo_runtime::catalogue::demonstration`]).
pub(super) async fn demonstration(
    state: &AppState,
    id: &str,
) -> Result<(GraphDto, std::sync::Arc<Demonstration>), AppError> {
    let (st, id) = (state.clone(), id.to_owned());
    tokio::task::spawn_blocking(move || wismo_runtime::catalogue::demonstration(&st, &id))
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("replay: {e}")))?
}

/// `POST /api/rules/reload`: reads every rule file again from disk (hand-written files, operator
/// declarations, the learned folder) and replaces the library at once if all of them load; else
/// the library stays as it was and the answer is a 400 listing every problem as
/// `file:line:col: …` (`diagnostics`). The server also reloads by itself when a file changes.
#[utoipa::path(
    post,
    path = "/api/rules/reload",
    operation_id = "reload_rules",
    tag = "rules",
    responses(
        (status = 200, description = "Reloaded (or nothing had changed)", body = wismo_runtime::wire::ReloadDto),
        (status = 400, description = "A file does not load: the old library kept (`diagnostics`)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn reload(
    State(state): State<AppState>,
) -> Result<Json<wismo_runtime::wire::ReloadDto>, ApiError> {
    let library = state.library().clone();
    Ok(tokio::task::spawn_blocking(move || library.reload())
        .await
        .map_err(|e| AppError::internal(format!("rule library: {e}")))?
        .map(|(v, changed)| {
            Json(wismo_runtime::wire::ReloadDto {
                version: v.version,
                changed,
                files: v.handwritten.len(),
            })
        })
        .map_err(reload_refused)?)
}

/// A reload that kept the old library, as a 400 listing the problems.
pub(crate) fn reload_refused(e: wismo_runtime::library::ReloadError) -> AppError {
    let mut detail = serde_json::Map::new();
    detail.insert(
        "diagnostics".into(),
        serde_json::Value::Array(e.0.iter().cloned().map(serde_json::Value::String).collect()),
    );
    AppError::BadRequestWith {
        message: format!(
            "the rule files do not load, so the library is as it was: {}",
            e.0.join("; ")
        ),
        detail,
    }
}

/// `PUT /api/rules/{name}`: a learned rule's text changed, checked as an accept is — it must
/// parse (`diagnostics` as `file:line:col`), the library must load with it, and the review's
/// checks against every other rule in force must find no conflict (409 with `conflicts`: both
/// rules) — then saved and journalled; every new session, and every running one at its next
/// action, uses it. `check_only` checks without saving (the page's live diagnostics).
#[utoipa::path(
    put,
    path = "/api/rules/{name}",
    operation_id = "edit_rule",
    tag = "rules",
    params(("name" = String, Path, description = "A learned rule's name"), ByQuery),
    request_body(content = wismo_runtime::wire::EditRuleDto),
    responses(
        (status = 200, description = "Saved (or checked): the review's findings", body = wismo_runtime::wire::RuleEditedDto),
        (status = 400, description = "It does not parse or load (`diagnostics`), or is not one rule of that name (`field`)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No learned rule of that name", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "It conflicts with another rule (`conflicts`: both rules)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn edit_rule(
    State(state): State<AppState>,
    UrlPath(name): UrlPath<String>,
    Query(q): Query<ByQuery>,
    body: axum::body::Bytes,
) -> Result<Json<wismo_runtime::wire::RuleEditedDto>, ApiError> {
    let req: wismo_runtime::wire::EditRuleDto = super::parse_json(&body)?;
    let who = q.who();
    let library = state.library().clone();
    let world = state.world_arc();
    let check_only = req.check_only;
    let n = name.clone();
    let (v, findings) = tokio::task::spawn_blocking(move || {
        library.edit_learned(&n, &req.text, &world, req.check_only, &who)
    })
    .await
    .map_err(|e| AppError::internal(format!("changing the library: {e}")))??;
    Ok(Json(wismo_runtime::wire::RuleEditedDto {
        rule: name,
        saved: !check_only,
        version: v.version,
        findings: findings
            .iter()
            .map(wismo_runtime::wire::FindingDto::from_finding)
            .collect(),
    }))
}
