//! The HTTP API (axum), versioned under `/api/v1`, with `/metrics`
//! (Prometheus text) and `/openapi.json` generated from the types.
//!
//! Every error is JSON `{error, detail, field?}` with its 4xx/5xx code.
//! Bodies are limited in size; with an API token configured, every mutating
//! route (PUT, POST, DELETE) needs `Authorization: Bearer TOKEN`. With a read
//! token too (the observer's), reading `/api/...` and `/metrics` needs one of
//! the two (as a header, or `?access_token=` for an `EventSource`), and the
//! read token's mutations are 403. The page, its files and `/openapi.json`
//! stay open.

use std::convert::Infallible;

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use serde_json::Value;

use axum::body::Bytes;
use axum::extract::{FromRequest, Path, Query, Request, State};
use axum::http::{HeaderMap, Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use utoipa::OpenApi;

use crate::api::{
    ErrorBody, EstopBody, FallView, FootstepView, GOAL_RANGE, Goal, ModeName, ModeRequest,
    ModeView, PlanBody, PluginSpecBody, PushBody, SlotView, SwapResult,
};
use crate::app::{ApiError, App, RobotEntry, StatusResponse, TerrainGrid};
use crate::planning::PlanOutcome;

/// Largest request body accepted, bytes.
pub const BODY_LIMIT: usize = 64 * 1024;

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let code = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        (code, Json(self.body)).into_response()
    }
}

/// A JSON body whose errors name the field (`serde_path_to_error`) and come back as [`ErrorBody`].
#[derive(Debug)]
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        let json_type = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.starts_with("application/json"));
        if !json_type {
            return Err(ApiError::new(
                415,
                "unsupported_media_type",
                "the body must be application/json",
                None,
            ));
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            let status = e.status().as_u16();
            let kind = if status == 413 { "payload_too_large" } else { "bad_request" };
            ApiError::new(
                status,
                kind,
                format!("{} (limit {BODY_LIMIT} bytes)", e.body_text()),
                None,
            )
        })?;
        parse_json(&bytes).map(ApiJson)
    }
}

/// Parses JSON, naming the failing field: syntax errors are 400, shape errors 422.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        // A missing field is reported at its parent's path: name the field itself.
        let missing = inner
            .to_string()
            .strip_prefix("missing field `")
            .and_then(|rest| rest.split_once('`'))
            .map(|(name, _)| name.to_owned());
        let field = match (path.as_str(), missing) {
            (".", Some(name)) => Some(name),
            (_, Some(name)) => Some(format!("{path}.{name}")),
            (".", None) => None,
            (_, None) => Some(path),
        };
        if inner.is_syntax() || inner.is_eof() {
            ApiError::new(400, "bad_request", format!("malformed JSON: {inner}"), None)
        } else {
            ApiError::new(422, "invalid_field", inner.to_string(), field)
        }
    })
}

/// The bearer token of a request: the `Authorization` header, or for a read
/// the `access_token` query parameter (RFC 6750 §2.3: an `EventSource`
/// cannot set headers).
fn bearer(headers: &HeaderMap, req: &Request, read: bool) -> Option<String> {
    let header = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::to_owned);
    let query = || {
        let Query(mut q) =
            Query::<std::collections::HashMap<String, String>>::try_from_uri(req.uri()).ok()?;
        q.remove("access_token")
    };
    header.or_else(|| if read { query() } else { None })
}

async fn require_token(
    State(app): State<Arc<App>>,
    headers: HeaderMap,
    req: Request,
    next: Next,
) -> Response {
    app.counters.http_requests.fetch_add(1, Ordering::Relaxed);
    let mutating = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    let path = req.uri().path();
    let guarded_read = path.starts_with("/api/") || path == "/metrics";
    let is = |given: Option<&str>, token: Option<&str>| {
        given.zip(token).is_some_and(|(g, t)| constant_time_eq(g.as_bytes(), t.as_bytes()))
    };
    let (write, read) = (app.token.as_deref(), app.read_token.as_deref());
    // The query is parsed only where a read token could be in it.
    let given = bearer(&headers, &req, !mutating && read.is_some());
    let given = given.as_deref();
    let refusal = if mutating && write.is_some() && !is(given, write) {
        Some(if is(given, read) {
            ApiError::new(
                403,
                "forbidden",
                "the read token changes nothing: use the API token",
                None,
            )
        } else {
            ApiError::new(
                401,
                "unauthorized",
                "this route needs `Authorization: Bearer <token>`",
                None,
            )
        })
    } else if !mutating && guarded_read && read.is_some() && !is(given, read) && !is(given, write) {
        Some(ApiError::new(
            401,
            "unauthorized",
            "reading needs `Authorization: Bearer <token>` (the read or the API token)",
            None,
        ))
    } else {
        None
    };
    if let Some(e) = refusal {
        app.counters.http_unauthorized.fetch_add(1, Ordering::Relaxed);
        if let Some(held) = app.counters.rejection_log.allow() {
            tracing::warn!(method = %req.method(), path = %req.uri().path(), held_back = held, status = e.status, "HTTP request refused: no valid token");
        }
        return e.into_response();
    }
    next.run(req).await
}

/// Compares without an early exit, so the time taken does not reveal a prefix of the token.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The whole router over one robot's [`App`].
pub fn router(app: Arc<App>) -> Router {
    fleet_router(vec![app])
}

/// Where robot `name`'s routes live besides the default robot's `/api/v1`.
pub fn robot_prefix(name: &str) -> String {
    format!("/api/v1/robots/{name}")
}

/// One robot's API under `prefix` (`/api/v1` for the default robot,
/// [`robot_prefix`] for each).
fn robot_routes(prefix: &str, app: Arc<App>) -> Router {
    let at = |path: &str| format!("{prefix}{path}");
    Router::new()
        .route(&at("/status"), get(status))
        .route(&at("/plugins"), get(plugins))
        .route(&at("/plugins/{slot}"), get(plugin_slot).put(swap_plugin))
        .route(&at("/goal"), get(get_goal).put(put_goal).delete(delete_goal))
        .route(&at("/params"), get(get_params).put(put_params))
        .route(&at("/params/schema"), get(get_params_schema))
        .route(&at("/plan"), axum::routing::post(post_plan))
        .route(&at("/mode"), get(get_mode).put(put_mode))
        .route(&at("/estop"), get(get_estop).put(put_estop).post(put_estop))
        .route(&at("/push"), axum::routing::post(post_push))
        .route(&at("/telemetry"), get(telemetry))
        .route(&at("/terrain"), get(terrain))
        .with_state(app)
}

/// The robots of a server and its default one (the first).
#[derive(Debug, Clone)]
struct Fleet(Arc<[Arc<App>]>);

/// The router of a server with several robots: each robot's routes under
/// `/api/v1/robots/{name}`, the first robot's also under `/api/v1` (the
/// single-robot form), `/api/v1/robots` listing them, `/metrics` with a
/// `robot` label when there is more than one. Tokens are the server's
/// (every robot's `App` carries the same).
pub fn fleet_router(apps: Vec<Arc<App>>) -> Router {
    assert!(!apps.is_empty(), "a server has at least one robot");
    let app = apps[0].clone();
    let fleet = Fleet(apps.into());
    let mut router = robot_routes("/api/v1", app.clone());
    // A robot config's name that is no URL segment gets no routes of its own
    // (a `[[robots]]` name always is one: the config checks).
    for a in fleet.0.iter().filter(|a| crate::config::valid_robot_name(&a.name)) {
        router = router.merge(robot_routes(&robot_prefix(&a.name), a.clone()));
    }
    let shared = Router::new()
        .route("/api/v1/robots", get(robots))
        .route("/api/v1/robots/{robot}", get(no_robot))
        .route("/api/v1/robots/{robot}/{*rest}", axum::routing::any(no_robot))
        .route("/metrics", get(metrics))
        .route("/openapi.json", get(openapi))
        .with_state(fleet);
    let dashboard = Router::new()
        .route("/", get(dashboard_index))
        .route("/dashboard/{*path}", get(dashboard_file))
        .with_state(app.clone());
    router
        .merge(shared)
        .merge(dashboard)
        .fallback(|| async {
            ApiError::new(404, "not_found", "no such route (see /openapi.json)", None)
        })
        // axum keeps the `Allow` header on this answer.
        .method_not_allowed_fallback(|method: Method| async move {
            ApiError::new(
                405,
                "method_not_allowed",
                format!("{method} is not allowed on this route (see the Allow header)"),
                None,
            )
        })
        .layer(middleware::from_fn_with_state(app, require_token))
        .layer(axum::extract::DefaultBodyLimit::max(BODY_LIMIT))
}

/// A robot name the server does not have (the known names' routes match first).
async fn no_robot(
    State(fleet): State<Fleet>,
    Path(params): Path<Vec<(String, String)>>,
) -> ApiError {
    let name = params.first().map(|(_, v)| v.as_str()).unwrap_or_default();
    let known: Vec<&str> = fleet.0.iter().map(|a| a.name.as_str()).collect();
    if known.contains(&name) {
        return ApiError::new(404, "not_found", "no such route (see /openapi.json)", None);
    }
    ApiError::new(
        404,
        "not_found",
        format!("no robot `{name}` here (robots: {})", known.join(", ")),
        Some("robot".into()),
    )
}

#[utoipa::path(get, path = "/api/v1/robots", responses((status = 200, body = Vec<RobotEntry>)))]
async fn robots(State(fleet): State<Fleet>) -> Json<Vec<RobotEntry>> {
    Json(fleet.0.iter().map(|a| a.entry()).collect())
}

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ApiError::new(500, "internal", e.to_string(), None))
}

#[utoipa::path(get, path = "/api/v1/status", responses((status = 200, body = StatusResponse)))]
async fn status(State(app): State<Arc<App>>) -> Json<StatusResponse> {
    Json(app.status())
}

#[utoipa::path(get, path = "/api/v1/plugins", responses((status = 200, body = [SlotView])))]
async fn plugins(State(app): State<Arc<App>>) -> Json<Vec<SlotView>> {
    Json(app.slots())
}

#[utoipa::path(get, path = "/api/v1/plugins/{slot}", params(("slot" = String, Path, description = "surface, planner or controller")),
    responses((status = 200, body = SlotView), (status = 404, body = ErrorBody)))]
async fn plugin_slot(
    State(app): State<Arc<App>>,
    Path(slot): Path<String>,
) -> Result<Json<SlotView>, ApiError> {
    app.slot(&slot).map(Json)
}

#[utoipa::path(put, path = "/api/v1/plugins/{slot}", params(("slot" = String, Path, description = "surface, planner or controller")),
    request_body = PluginSpecBody,
    responses((status = 200, body = SwapResult), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody), (status = 401, body = ErrorBody)))]
async fn swap_plugin(
    State(app): State<Arc<App>>,
    Path(slot): Path<String>,
    ApiJson(spec): ApiJson<PluginSpecBody>,
) -> Result<Json<SwapResult>, ApiError> {
    blocking(move || app.swap(&slot, spec)).await?.map(Json)
}

/// The goal, or `null` when none is set.
#[utoipa::path(get, path = "/api/v1/goal", responses((status = 200, body = Goal, description = "the goal, `null` when none is set")))]
async fn get_goal(State(app): State<Arc<App>>) -> Json<Option<Goal>> {
    Json(app.goal())
}

#[utoipa::path(put, path = "/api/v1/goal", request_body = Goal, responses((status = 200, body = Goal), (status = 422, body = ErrorBody)))]
async fn put_goal(
    State(app): State<Arc<App>>,
    ApiJson(goal): ApiJson<Goal>,
) -> Result<Json<Goal>, ApiError> {
    app.set_goal(goal).map(Json)
}

#[utoipa::path(delete, path = "/api/v1/goal", responses((status = 204)))]
async fn delete_goal(State(app): State<Arc<App>>) -> StatusCode {
    app.clear_goal();
    StatusCode::NO_CONTENT
}

/// The gait parameters (phase durations, swing, planning, start-up, falls),
/// every member with its value; `GET /api/v1/params/schema` documents them.
#[utoipa::path(get, path = "/api/v1/params", responses((status = 200, description = "the gait parameters", body = Object)))]
async fn get_params(State(app): State<Arc<App>>) -> Json<Value> {
    Json(serde_json::to_value(app.gait()).unwrap_or_default())
}

#[utoipa::path(get, path = "/api/v1/params/schema", responses((status = 200, description = "JSON schema of the gait parameters, with their defaults", body = Object)))]
async fn get_params_schema(State(app): State<Arc<App>>) -> Json<Value> {
    Json(app.gait_schema())
}

#[utoipa::path(put, path = "/api/v1/params", request_body(content = Object, description = "a whole set; omitted members take their defaults"), responses((status = 200, description = "the gait parameters now", body = Object), (status = 422, body = ErrorBody)))]
async fn put_params(
    State(app): State<Arc<App>>,
    ApiJson(p): ApiJson<Value>,
) -> Result<Json<Value>, ApiError> {
    let gait = blocking(move || app.set_gait(&p)).await??;
    Ok(Json(serde_json::to_value(gait).unwrap_or_default()))
}

#[utoipa::path(post, path = "/api/v1/plan", request_body = PlanBody,
    responses((status = 200, description = "the plan, with `source`: `planner`, or `fallback` and its `reason`"), (status = 422, body = ErrorBody)))]
async fn post_plan(
    State(app): State<Arc<App>>,
    ApiJson(body): ApiJson<PlanBody>,
) -> Result<Json<PlanOutcome>, ApiError> {
    blocking(move || app.plan(body)).await?.map(Json)
}

#[utoipa::path(get, path = "/api/v1/mode", responses((status = 200, body = ModeView)))]
async fn get_mode(State(app): State<Arc<App>>) -> Json<ModeView> {
    Json(app.mode())
}

#[utoipa::path(put, path = "/api/v1/mode", request_body = ModeRequest, responses((status = 200, body = ModeView), (status = 409, description = "not allowed now (e-stop engaged, fallen, a posture controller in the slot); `detail` says why", body = ErrorBody)))]
async fn put_mode(
    State(app): State<Arc<App>>,
    ApiJson(m): ApiJson<ModeRequest>,
) -> Result<Json<ModeView>, ApiError> {
    blocking(move || app.set_mode(m)).await?.map(Json)
}

#[utoipa::path(get, path = "/api/v1/estop", responses((status = 200, body = EstopBody)))]
async fn get_estop(State(app): State<Arc<App>>) -> Json<EstopBody> {
    Json(EstopBody { engaged: app.estop_engaged() })
}

#[utoipa::path(put, path = "/api/v1/estop", request_body = EstopBody, responses((status = 200, body = EstopBody), (status = 503, body = ErrorBody)))]
async fn put_estop(
    State(app): State<Arc<App>>,
    ApiJson(b): ApiJson<EstopBody>,
) -> Result<Json<EstopBody>, ApiError> {
    let engaged = b.engaged;
    blocking(move || app.set_estop(engaged)).await??;
    Ok(Json(EstopBody { engaged }))
}

#[utoipa::path(post, path = "/api/v1/push", request_body = PushBody,
    responses((status = 200, body = PushBody, description = "the push as sent, its link named"), (status = 400, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn post_push(
    State(app): State<Arc<App>>,
    ApiJson(b): ApiJson<PushBody>,
) -> Result<Json<PushBody>, ApiError> {
    Ok(Json(blocking(move || app.push(b)).await??))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TelemetryQuery {
    /// Events per second, 1..=200 (default 20).
    rate_hz: Option<f64>,
    /// The bearer token, for an `EventSource` (read by `require_token`).
    #[serde(rename = "access_token")]
    _access_token: Option<String>,
}

#[utoipa::path(get, path = "/api/v1/telemetry", params(("rate_hz" = Option<f64>, Query, description = "events per second, 1 to 200 (default 20)")),
    responses((status = 200, description = "server-sent events, one status JSON per event")))]
async fn telemetry(
    State(app): State<Arc<App>>,
    query: Result<Query<TelemetryQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Sse<impl futures_core::Stream<Item = Result<Event, Infallible>>>, ApiError> {
    let Query(q) = query.map_err(|e| {
        let text = e.body_text();
        // Name the offending parameter: an unknown one by its name, else `rate_hz`.
        let field = text
            .split_once("unknown field `")
            .and_then(|(_, rest)| rest.split_once('`'))
            .map_or("rate_hz", |(name, _)| name);
        ApiError::new(400, "bad_request", text.clone(), Some(field.into()))
    })?;
    let rate = q.rate_hz.unwrap_or(20.0);
    if !(TELEMETRY_MIN_HZ..=TELEMETRY_MAX_HZ).contains(&rate) {
        return Err(ApiError::field(
            "rate_hz",
            format!("{rate} is outside [{TELEMETRY_MIN_HZ}, {TELEMETRY_MAX_HZ}]"),
        ));
    }
    let period = Duration::from_secs_f64(1.0 / rate);
    let stream = async_stream(app, period);
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}

fn async_stream(
    app: Arc<App>,
    period: Duration,
) -> impl futures_core::Stream<Item = Result<Event, Infallible>> {
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    futures_util::stream::unfold((app, interval), |(app, mut interval)| async move {
        interval.tick().await;
        let body = serde_json::to_string(&app.status()).unwrap_or_default();
        Some((Ok(Event::default().event("status").data(body)), (app, interval)))
    })
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TerrainQuery {
    x0: Option<f64>,
    x1: Option<f64>,
    y0: Option<f64>,
    y1: Option<f64>,
    n: Option<usize>,
    /// The bearer token in the query (read by `require_token`).
    #[serde(rename = "access_token")]
    _access_token: Option<String>,
}

/// Largest side of a terrain grid.
pub const TERRAIN_MAX_N: usize = 200;
/// Telemetry event rates, Hz.
pub const TELEMETRY_MIN_HZ: f64 = 1.0;
pub const TELEMETRY_MAX_HZ: f64 = 200.0;

#[utoipa::path(get, path = "/api/v1/terrain",
    params(
        ("x0" = Option<f64>, Query, description = "first column's x, m (default -2)"),
        ("x1" = Option<f64>, Query, description = "last column's x, m (default 2)"),
        ("y0" = Option<f64>, Query, description = "first row's y, m (default -2)"),
        ("y1" = Option<f64>, Query, description = "last row's y, m (default 2)"),
        ("n" = Option<usize>, Query, minimum = 2, maximum = 200, description = "samples per side, 2 to 200 (default 64)"),
    ),
    responses((status = 200, body = TerrainGrid, description = "ground heights on an n × n grid"), (status = 400, body = ErrorBody)))]
async fn terrain(
    State(app): State<Arc<App>>,
    query: Result<Query<TerrainQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Json<TerrainGrid>, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::new(400, "bad_request", e.body_text(), None))?;
    let x = [q.x0.unwrap_or(-2.0), q.x1.unwrap_or(2.0)];
    let y = [q.y0.unwrap_or(-2.0), q.y1.unwrap_or(2.0)];
    let n = q.n.unwrap_or(64);
    for (name, v) in [("x0", x[0]), ("x1", x[1]), ("y0", y[0]), ("y1", y[1])] {
        if !(v.abs() <= GOAL_RANGE) {
            return Err(ApiError::field(name, format!("{v} is outside ±{GOAL_RANGE} m")));
        }
    }
    if !(2..=TERRAIN_MAX_N).contains(&n) {
        return Err(ApiError::field("n", format!("{n} is outside [2, {TERRAIN_MAX_N}]")));
    }
    Ok(Json(app.terrain_grid(x, y, n)))
}

async fn dashboard_index(State(app): State<Arc<App>>) -> Response {
    dashboard_asset(&app, "index.html")
}

async fn dashboard_file(State(app): State<Arc<App>>, Path(path): Path<String>) -> Response {
    dashboard_asset(&app, &path)
}

fn dashboard_asset(app: &App, path: &str) -> Response {
    match app.dashboard.get(path) {
        Some(bytes) => (
            [
                (header::CONTENT_TYPE, crate::dashboard::content_type(path)),
                // Always revalidate: a new server build serves a new page.
                (header::CACHE_CONTROL, "no-cache"),
            ],
            bytes,
        )
            .into_response(),
        None => ApiError::new(404, "not_found", format!("no dashboard file `{path}`"), None)
            .into_response(),
    }
}

async fn metrics(State(fleet): State<Fleet>) -> impl IntoResponse {
    let text = match &*fleet.0 {
        [one] => one.metrics(),
        several => crate::app::fleet_metrics(
            &several.iter().map(|a| (a.name.as_str(), a.metrics())).collect::<Vec<_>>(),
        ),
    };
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text)
}

#[derive(Debug, OpenApi)]
#[openapi(
    // The description, with the body limit, is `openapi::document`'s.
    info(title = "Pointfoot control server"),
    paths(
        status,
        plugins,
        plugin_slot,
        swap_plugin,
        get_goal,
        put_goal,
        delete_goal,
        get_params,
        get_params_schema,
        put_params,
        post_plan,
        get_mode,
        put_mode,
        get_estop,
        put_estop,
        post_push,
        telemetry,
        terrain,
        robots
    ),
    components(schemas(
        ErrorBody,
        PushBody,
        PluginSpecBody,
        SlotView,
        SwapResult,
        Goal,
        PlanBody,
        ModeRequest,
        ModeName,
        ModeView,
        FallView,
        FootstepView,
        EstopBody,
        StatusResponse,
        TerrainGrid,
        RobotEntry
    ))
)]
pub struct ApiDoc;

async fn openapi(State(fleet): State<Fleet>) -> Json<Value> {
    let names: Vec<&str> = fleet.0.iter().map(|a| a.name.as_str()).collect();
    Json(crate::openapi::document(ApiDoc::openapi(), &fleet.0[0], &names))
}
