//! The Zenoh transport: one query on `<ns>/ctl/server/<route>?method=VERB`
//! per request (`docs/zenoh-api.md`), the status subscription on
//! `<ns>/data/server/status`. Blocking API only (`zenoh::Wait`): no tokio
//! runtime of our own.
//!
//! Every session has multicast scouting and gossip off, listens nowhere and
//! connects to explicit endpoints (default `tcp/127.0.0.1:7447`), whatever
//! the configuration file says.

use std::path::Path;
use std::time::{Duration, Instant};

use serde_json::Value;
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::Sample;

use crate::transport::{Answer, ClientError, Method, StatusStream, Transport};

/// Where the server listens by default (`pointfoot serve`'s `zenoh.listen`).
pub const DEFAULT_CONNECT: &str = "tcp/127.0.0.1:7447";

/// The client's Zenoh configuration: the file's (JSON5) or a peer with no
/// listeners; `connect` (or the default endpoint when neither the flag nor
/// the file names one); multicast scouting and gossip always off. The
/// connection is tried for `timeout` and then the session fails to open.
pub fn client_config(
    file: Option<&Path>,
    connect: Option<&str>,
    timeout: Duration,
) -> Result<zenoh::Config, ClientError> {
    let build = |connect: &[String]| {
        let spec = pointfoot_net::SessionSpec {
            file,
            connect_timeout: Some(timeout),
            ..pointfoot_net::SessionSpec::peer(&[], connect)
        };
        pointfoot_net::zenoh_config(&spec).map_err(|e| ClientError::Usage(e.to_string()))
    };
    let given: Vec<String> = connect.map(str::to_owned).into_iter().collect();
    let c = build(&given)?;
    let connects = c
        .get_json("connect/endpoints")
        .ok()
        .and_then(|s| serde_json::from_str::<Value>(&s).ok())
        .is_some_and(|v| v.as_array().is_some_and(|a| !a.is_empty()));
    if connects { Ok(c) } else { build(&[DEFAULT_CONNECT.to_owned()]) }
}

pub struct ZenohTransport {
    session: zenoh::Session,
    namespace: String,
    token: Option<String>,
    timeout: Duration,
}

impl std::fmt::Debug for ZenohTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohTransport").field("namespace", &self.namespace).finish_non_exhaustive()
    }
}

impl ZenohTransport {
    pub fn open(
        config: zenoh::Config,
        namespace: &str,
        token: Option<String>,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        let endpoints = config.get_json("connect/endpoints").unwrap_or_default();
        let session = zenoh::open(config).wait().map_err(|e| {
            ClientError::Transport(format!("opening a Zenoh session to {endpoints}: {e}"))
        })?;
        Ok(ZenohTransport { session, namespace: namespace.to_owned(), token, timeout })
    }

    fn key(&self, route: &str) -> String {
        format!("{}/ctl/server/{route}", self.namespace)
    }
}

impl Drop for ZenohTransport {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
    }
}

fn answer_of(sample: &Sample) -> Result<Answer, ClientError> {
    let bytes = sample.payload().to_bytes();
    if sample.encoding() == &Encoding::TEXT_PLAIN {
        return Ok(Answer::Text(String::from_utf8_lossy(&bytes).into_owned()));
    }
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(Answer::Json(Value::Null));
    }
    serde_json::from_slice(&bytes).map(Answer::Json).map_err(|e| {
        ClientError::Protocol(format!("the reply on {} is not JSON: {e}", sample.key_expr()))
    })
}

impl Transport for ZenohTransport {
    fn request(
        &self,
        method: Method,
        route: &str,
        body: Option<&Value>,
    ) -> Result<Answer, ClientError> {
        let key = self.key(route);
        let selector = format!("{key}?method={}", method.as_str());
        let payload = body
            .map(serde_json::to_vec)
            .transpose()
            .map_err(|e| ClientError::Usage(e.to_string()))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let mut get = self.session.get(&selector).timeout(left.max(Duration::from_millis(1)));
            if let Some(p) = &payload {
                get = get.payload(p.clone()).encoding(Encoding::APPLICATION_JSON);
            }
            if let Some(t) = &self.token {
                get = get.attachment(format!("Bearer {t}"));
            }
            let replies =
                get.wait().map_err(|e| ClientError::Transport(format!("query {selector}: {e}")))?;
            // The channel closes after the last reply, or at once when no queryable matches
            // (the server's declaration not yet known): that one is retried until the deadline.
            match replies.recv_deadline(deadline + Duration::from_millis(200)) {
                Ok(Some(reply)) => {
                    return match reply.result() {
                        Ok(sample) => answer_of(sample),
                        Err(e) => Err(ClientError::from_error_body(0, &e.payload().to_bytes())),
                    };
                }
                Ok(None) => {
                    return Err(ClientError::Transport(format!(
                        "no reply to {selector} within {:?}",
                        self.timeout
                    )));
                }
                Err(_) if Instant::now() + Duration::from_millis(50) < deadline => {
                    std::thread::sleep(Duration::from_millis(50));
                }
                Err(_) => {
                    return Err(ClientError::Transport(format!(
                        "no reply to {selector} within {:?}: is `pointfoot serve` running with \
                         robot namespace `{}` and reachable?",
                        self.timeout, self.namespace
                    )));
                }
            }
        }
    }

    fn robots(&self) -> Result<Value, ClientError> {
        let key = "**/alive/server";
        let deadline = Instant::now() + self.timeout;
        let mut namespaces = Vec::new();
        // Asked again until one answers: a session just opened may not yet
        // know the tokens its router holds.
        while namespaces.is_empty() && Instant::now() < deadline {
            let left = deadline.saturating_duration_since(Instant::now());
            let replies = self
                .session
                .liveliness()
                .get(key)
                .timeout(left.min(Duration::from_secs(1)))
                .wait()
                .map_err(|e| ClientError::Transport(format!("liveliness query {key}: {e}")))?;
            while let Ok(Some(reply)) = replies.recv_deadline(deadline) {
                if let Ok(sample) = reply.result()
                    && let Some(ns) = sample.key_expr().as_str().strip_suffix("/alive/server")
                {
                    namespaces.push(ns.to_owned());
                }
            }
            if namespaces.is_empty() {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        namespaces.sort();
        namespaces.dedup();
        Ok(Value::Array(
            namespaces.into_iter().map(|ns| serde_json::json!({"namespace": ns})).collect(),
        ))
    }

    fn status_stream(&self, interval: Duration) -> Result<Box<dyn StatusStream + '_>, ClientError> {
        let key = format!("{}/data/server/status", self.namespace);
        let subscriber = self
            .session
            .declare_subscriber(&key)
            .wait()
            .map_err(|e| ClientError::Transport(format!("subscribing to {key}: {e}")))?;
        Ok(Box::new(Subscription { key, subscriber, interval, timeout: self.timeout, last: None }))
    }
}

/// The status publication, thinned to one sample per interval (the newest one).
struct Subscription {
    key: String,
    subscriber: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    interval: Duration,
    timeout: Duration,
    last: Option<Instant>,
}

impl StatusStream for Subscription {
    fn next_status(&mut self) -> Result<Value, ClientError> {
        if let Some(last) = self.last {
            let due = last + self.interval;
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        // Drop what queued while we waited: show the newest status.
        let mut newest = None;
        while let Ok(Some(s)) = self.subscriber.try_recv() {
            newest = Some(s);
        }
        let sample = match newest {
            Some(s) => s,
            None => self
                .subscriber
                .recv_timeout(self.timeout)
                .map_err(|e| ClientError::Transport(format!("{}: {e}", self.key)))?
                .ok_or_else(|| {
                    ClientError::Transport(format!(
                        "no status on {} within {:?}",
                        self.key, self.timeout
                    ))
                })?,
        };
        self.last = Some(Instant::now());
        match answer_of(&sample)? {
            Answer::Json(v) => Ok(v),
            Answer::Text(t) => {
                Err(ClientError::Protocol(format!("{}: expected JSON, got text {t:?}", self.key)))
            }
        }
    }
}
