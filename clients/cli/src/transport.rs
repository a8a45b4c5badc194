//! What every command talks to: a [`Transport`] that sends one request to a
//! resource of the server's API and returns its answer, over HTTP
//! (`/api/v1/<route>`) or Zenoh (`<ns>/ctl/server/<route>`). Commands name
//! routes and never care which transport they hold.

use std::time::Duration;

use serde_json::Value;

/// A request verb, as in the HTTP API.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Get,
    Put,
    Post,
    Delete,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Get => "GET",
            Method::Put => "PUT",
            Method::Post => "POST",
            Method::Delete => "DELETE",
        }
    }
}

/// What the server answered.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// A JSON body; `null` for an empty one (HTTP 204, a Zenoh clear).
    Json(Value),
    /// A text body (Prometheus metrics).
    Text(String),
}

impl Answer {
    /// The JSON body, or the text as a JSON string.
    pub fn into_json(self) -> Value {
        match self {
            Answer::Json(v) => v,
            Answer::Text(t) => Value::String(t),
        }
    }
}

/// Why a request did not succeed. The exit code of `pointfootctl` follows the kind.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ClientError {
    /// The server answered with an error body `{error, detail, field?}`.
    #[error("{error}: {detail}{}", field.as_ref().map(|f| format!(" (field {f})")).unwrap_or_default())]
    Server { status: u16, error: String, detail: String, field: Option<String> },
    /// The request could not be sent or its answer did not arrive (refused, timed out, unreachable).
    #[error("transport: {0}")]
    Transport(String),
    /// The answer arrived but is not what the API promises.
    #[error("protocol: {0}")]
    Protocol(String),
    /// The command line or a file it names is wrong.
    #[error("usage: {0}")]
    Usage(String),
}

impl ClientError {
    /// The process exit code: 1 server errors, 2 usage, 3 transport failures.
    pub fn exit_code(&self) -> u8 {
        match self {
            ClientError::Server { .. } => 1,
            ClientError::Usage(_) => 2,
            ClientError::Transport(_) | ClientError::Protocol(_) => 3,
        }
    }

    /// A server error from an error body (`{status?, error, detail, field?}`); a
    /// body that is not one becomes a `http_<status>` error with the text as detail.
    pub fn from_error_body(status: u16, body: &[u8]) -> ClientError {
        let parsed: Option<Value> = serde_json::from_slice(body).ok();
        let text = |v: &Value, k: &str| v.get(k).and_then(Value::as_str).map(str::to_owned);
        match parsed {
            Some(v) if v.get("error").is_some() => ClientError::Server {
                status: v.get("status").and_then(Value::as_u64).map_or(status, |s| s as u16),
                error: text(&v, "error").unwrap_or_else(|| format!("http_{status}")),
                detail: text(&v, "detail").unwrap_or_default(),
                field: text(&v, "field"),
            },
            _ => ClientError::Server {
                status,
                error: format!("http_{status}"),
                detail: String::from_utf8_lossy(body).trim().to_owned(),
                field: None,
            },
        }
    }

    /// A client-side "the server has no such thing" error, shaped like the server's.
    pub fn not_found(error: &str, detail: String, field: &str) -> ClientError {
        ClientError::Server { status: 404, error: error.into(), detail, field: Some(field.into()) }
    }
}

/// One request to a route of the server's API (`status`, `plugins/planner`, `goal`, `metrics`, ...).
pub trait Transport {
    fn request(
        &self,
        method: Method,
        route: &str,
        body: Option<&Value>,
    ) -> Result<Answer, ClientError>;

    /// The robots the client can reach: over HTTP the server's list
    /// (`/api/v1/robots`), over Zenoh every server's robot that holds a
    /// liveliness token (`<ns>/alive/server`), whichever machine it is on.
    fn robots(&self) -> Result<Value, ClientError>;

    /// A stream of status bodies, about one per `interval` (or as they are published).
    fn status_stream(&self, interval: Duration) -> Result<Box<dyn StatusStream + '_>, ClientError>;

    fn get(&self, route: &str) -> Result<Answer, ClientError> {
        self.request(Method::Get, route, None)
    }

    fn get_json(&self, route: &str) -> Result<Value, ClientError> {
        self.get(route).map(Answer::into_json)
    }

    fn put_json(&self, route: &str, body: &Value) -> Result<Value, ClientError> {
        self.request(Method::Put, route, Some(body)).map(Answer::into_json)
    }
}

/// The next status body, blocking until it arrives or the transport's timeout passes.
pub trait StatusStream {
    fn next_status(&mut self) -> Result<Value, ClientError>;
}
