//! The Zenoh API: the HTTP API's resources under `<ns>/ctl/server/<route>`,
//! the status published on `<ns>/data/server/status`, and the server's
//! liveliness token `<ns>/alive/server`. The key table is in
//! `pointfoot_bridge::keys` (with the bridge's keys) and `docs/zenoh-api.md`.
//!
//! A **query** is a request with a reply: without a payload it reads the
//! resource (GET); with a payload it writes it (PUT, or POST for `plan`);
//! the selector parameter `method=GET|PUT|POST|DELETE` makes the verb
//! explicit. Replies carry the HTTP response body; errors are `reply_err`
//! with `{status, error, detail, field?}`. A **put** or **delete** sample on
//! the same key is the fire-and-forget form of PUT or DELETE; a rejected one
//! is counted in `/metrics` and logged. With an API token configured, every
//! mutating request carries the attachment `Bearer TOKEN`.
//!
//! Requests run on tokio's blocking pool, never on Zenoh's callback threads
//! (a controller swap can wait for a tick boundary).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pointfoot_bridge::keys::Keys;
use serde::Serialize;
use serde_json::Value;
use zenoh::Wait;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::sample::{Sample, SampleKind};

use crate::api::{EstopBody, ModeRequest, PlanBody, PluginSpecBody};
use crate::app::{ApiError, App};
use crate::http::{BODY_LIMIT, constant_time_eq, parse_json};

/// A request verb, as in the HTTP API.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Get,
    Put,
    Post,
    Delete,
}

impl Method {
    fn parse(s: &str) -> Result<Method, ApiError> {
        match s.to_ascii_uppercase().as_str() {
            "GET" => Ok(Method::Get),
            "PUT" => Ok(Method::Put),
            "POST" => Ok(Method::Post),
            "DELETE" => Ok(Method::Delete),
            _ => Err(ApiError::new(
                400,
                "bad_request",
                format!("method `{s}` is not one of GET, PUT, POST, DELETE"),
                Some("method".into()),
            )),
        }
    }

    fn mutating(self) -> bool {
        self != Method::Get
    }
}

/// What a request answers.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    Json(Value),
    /// Prometheus text (`metrics`).
    Text(String),
}

fn json<T: Serialize>(v: T) -> Result<Answer, ApiError> {
    serde_json::to_value(v)
        .map(Answer::Json)
        .map_err(|e| ApiError::new(500, "internal", e.to_string(), None))
}

/// An error reply: the HTTP error body plus its status code.
#[derive(Debug, Serialize)]
struct ErrorReply<'a> {
    status: u16,
    #[serde(flatten)]
    body: &'a crate::api::ErrorBody,
}

/// Answers one request on `route` (the key below `<ns>/ctl/server/`).
/// Shared by queries and put/delete samples; the transport-free core that
/// the tests drive directly.
pub fn dispatch(
    app: &App,
    method: Method,
    route: &str,
    payload: Option<&[u8]>,
    attachment: Option<&[u8]>,
) -> Result<Answer, ApiError> {
    if let Some(p) = payload
        && p.len() > BODY_LIMIT
    {
        return Err(ApiError::new(
            413,
            "payload_too_large",
            format!("the payload is {} bytes (limit {BODY_LIMIT} bytes)", p.len()),
            None,
        ));
    }
    if method.mutating()
        && let Some(token) = app.token.as_deref()
    {
        let given = attachment.map(|a| a.strip_prefix(b"Bearer ").unwrap_or(a));
        if !given.is_some_and(|g| constant_time_eq(g, token.as_bytes())) {
            app.counters.zenoh_unauthorized.fetch_add(1, Ordering::Relaxed);
            return Err(ApiError::new(
                401,
                "unauthorized",
                "this request needs the attachment `Bearer <token>`",
                None,
            ));
        }
    }
    let body = || {
        payload.ok_or_else(|| {
            ApiError::new(400, "bad_request", "this request needs a JSON payload", None)
        })
    };
    let not_allowed = || {
        ApiError::new(
            405,
            "method_not_allowed",
            format!("`{route}` does not take {method:?}"),
            Some("method".into()),
        )
    };
    match (route, method) {
        ("status", Method::Get) => json(app.status()),
        ("plugins", Method::Get) => json(app.slots()),
        // `null` when no goal is set, as over HTTP.
        ("goal", Method::Get) => json(app.goal()),
        ("goal", Method::Put) => json(app.set_goal(parse_json(body()?)?)?),
        ("goal", Method::Delete) => {
            app.clear_goal();
            Ok(Answer::Json(Value::Null))
        }
        ("params", Method::Get) => json(app.gait()),
        ("params/schema", Method::Get) => json(app.gait_schema()),
        ("params", Method::Put) => json(app.set_gait(&parse_json::<Value>(body()?)?)?),
        ("plan", Method::Post | Method::Put) => json(app.plan(parse_json::<PlanBody>(body()?)?)?),
        ("mode", Method::Get) => json(app.mode()),
        ("mode", Method::Put) => json(app.set_mode(parse_json::<ModeRequest>(body()?)?)?),
        ("estop", Method::Get) => json(EstopBody { engaged: app.estop_engaged() }),
        ("estop", Method::Put | Method::Post) => {
            let b: EstopBody = parse_json(body()?)?;
            app.set_estop(b.engaged)?;
            json(b)
        }
        ("push", Method::Post | Method::Put) => json(app.push(parse_json(body()?)?)?),
        ("metrics", Method::Get) => Ok(Answer::Text(app.metrics())),
        (r, m) if r.starts_with("plugins/") => {
            let slot = &r["plugins/".len()..];
            match m {
                Method::Get => json(app.slot(slot)?),
                Method::Put => json(app.swap(slot, parse_json::<PluginSpecBody>(body()?)?)?),
                _ => Err(not_allowed()),
            }
        }
        (
            "status" | "plugins" | "goal" | "params" | "params/schema" | "plan" | "mode" | "estop"
            | "push" | "metrics",
            _,
        ) => Err(not_allowed()),
        _ => Err(ApiError::new(
            404,
            "not_found",
            format!(
                "no resource `{route}` (status, plugins, plugins/<slot>, goal, params, params/schema, plan, mode, estop, push, metrics)"
            ),
            Some("key".into()),
        )),
    }
}

/// The declared Zenoh API; undeclared when dropped.
pub struct ZenohApi {
    stop: Arc<AtomicBool>,
    _queryable: zenoh::query::Queryable<()>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl std::fmt::Debug for ZenohApi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohApi").finish_non_exhaustive()
    }
}

impl Drop for ZenohApi {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

fn route_of<'a>(prefix: &str, key: &'a str) -> Option<&'a str> {
    // Wildcard queries (a generic `<ns>/**` browser) get no reply rather than an error.
    if key.contains(['*', '$']) {
        return None;
    }
    key.strip_prefix(prefix)
}

fn answer_query(app: &App, prefix: &str, query: Query) {
    let key = query.key_expr().as_str().to_owned();
    let Some(route) = route_of(prefix, &key) else { return };
    let payload = query.payload().map(|p| p.to_bytes().into_owned());
    let attachment = query.attachment().map(|a| a.to_bytes().into_owned());
    let method = match query.parameters().get("method") {
        Some(m) => Method::parse(m),
        None if payload.is_none() => Ok(Method::Get),
        None if route == "plan" => Ok(Method::Post),
        None => Ok(Method::Put),
    };
    app.counters.zenoh_requests.fetch_add(1, Ordering::Relaxed);
    let result =
        method.and_then(|m| dispatch(app, m, route, payload.as_deref(), attachment.as_deref()));
    let sent = match result {
        Ok(Answer::Json(v)) => query
            .reply(&key, serde_json::to_vec(&v).unwrap_or_default())
            .encoding(Encoding::APPLICATION_JSON)
            .wait(),
        Ok(Answer::Text(t)) => query.reply(&key, t).encoding(Encoding::TEXT_PLAIN).wait(),
        Err(e) => {
            app.counters.zenoh_rejected.fetch_add(1, Ordering::Relaxed);
            if e.status == 401
                && let Some(held) = app.counters.rejection_log.allow()
            {
                tracing::warn!(key, held_back = held, "Zenoh query refused: no valid token");
            }
            let body = serde_json::to_vec(&ErrorReply { status: e.status, body: &e.body })
                .unwrap_or_default();
            query.reply_err(body).encoding(Encoding::APPLICATION_JSON).wait()
        }
    };
    if let Err(e) = sent {
        tracing::warn!(key, "zenoh reply failed: {e}");
    }
}

fn apply_sample(app: &App, prefix: &str, sample: Sample) {
    let key = sample.key_expr().as_str().to_owned();
    let Some(route) = route_of(prefix, &key) else { return };
    let (method, payload) = match sample.kind() {
        SampleKind::Put => (
            if route == "plan" { Method::Post } else { Method::Put },
            Some(sample.payload().to_bytes().into_owned()),
        ),
        SampleKind::Delete => (Method::Delete, None),
    };
    let attachment = sample.attachment().map(|a| a.to_bytes().into_owned());
    app.counters.zenoh_requests.fetch_add(1, Ordering::Relaxed);
    if let Err(e) = dispatch(app, method, route, payload.as_deref(), attachment.as_deref()) {
        app.counters.zenoh_rejected.fetch_add(1, Ordering::Relaxed);
        if let Some(held) = app.counters.rejection_log.allow() {
            tracing::warn!(key, status = e.status, field = ?e.body.field, held_back = held, "rejected Zenoh {method:?}: {}", e.body.detail);
        }
    }
}

/// Declares the API on `session` for namespace `ns`: the queryable and the
/// put/delete subscriber on `<ns>/ctl/server/**`, the liveliness token, and
/// (when `status_period` is set) the status publication, driven by
/// `runtime`.
pub fn serve(
    session: &zenoh::Session,
    ns: &str,
    app: Arc<App>,
    runtime: &tokio::runtime::Handle,
    status_period: Option<Duration>,
) -> anyhow::Result<ZenohApi> {
    let keys = Keys::new(ns);
    let prefix = format!("{}/", keys.server_ctl);
    let all = format!("{}/**", keys.server_ctl);
    let queryable = {
        let (app, prefix, rt) = (app.clone(), prefix.clone(), runtime.clone());
        session
            .declare_queryable(&all)
            .callback(move |query| {
                let (app, prefix) = (app.clone(), prefix.clone());
                rt.spawn_blocking(move || answer_query(&app, &prefix, query));
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the queryable {all}: {e}"))?
    };
    let subscriber = {
        let (app, prefix, rt) = (app.clone(), prefix.clone(), runtime.clone());
        session
            .declare_subscriber(&all)
            .callback(move |sample| {
                let (app, prefix) = (app.clone(), prefix.clone());
                rt.spawn_blocking(move || apply_sample(&app, &prefix, sample));
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {all}: {e}"))?
    };
    let token = session
        .liveliness()
        .declare_token(&keys.server_alive)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.server_alive))?;
    let stop = Arc::new(AtomicBool::new(false));
    if let Some(period) = status_period {
        let publisher = session
            .declare_publisher(keys.server_status.clone())
            .encoding(Encoding::APPLICATION_JSON)
            .priority(Priority::DataLow)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.server_status))?;
        let stop = stop.clone();
        runtime.spawn(async move {
            let mut interval = tokio::time::interval(period);
            interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            while !stop.load(Ordering::Acquire) {
                interval.tick().await;
                let body = serde_json::to_vec(&app.status()).unwrap_or_default();
                if let Err(e) = publisher.put(ZBytes::from(body)).await {
                    tracing::warn!("publishing status: {e}");
                }
            }
        });
    }
    Ok(ZenohApi { stop, _queryable: queryable, _subscriber: subscriber, _token: token })
}
