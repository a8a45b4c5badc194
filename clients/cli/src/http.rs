//! The HTTP transport: `<url>/api/v1/<route>` (and `<url>/metrics`), JSON
//! bodies, `Authorization: Bearer TOKEN` with a token. Proxy variables from the
//! environment are ignored: the client talks to the URL it is given.

use std::time::{Duration, Instant};

use serde_json::Value;
use ureq::Agent;

use crate::transport::{Answer, ClientError, Method, StatusStream, Transport};

#[derive(Debug, Clone)]
pub struct HttpTransport {
    base: String,
    /// Where the robot's routes are: `<base>/api/v1` or `<base>/api/v1/robots/<name>`.
    api: String,
    token: Option<String>,
    agent: Agent,
}

impl HttpTransport {
    /// `robot`: that robot's routes (`/api/v1/robots/<robot>/...`); `None`:
    /// the server's default robot (`/api/v1/...`).
    pub fn new(
        url: &str,
        robot: Option<&str>,
        token: Option<String>,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        let base = url.trim_end_matches('/').to_owned();
        if !(base.starts_with("http://") || base.starts_with("https://")) {
            return Err(ClientError::Usage(format!(
                "--url {url}: give an http:// URL such as http://127.0.0.1:8080"
            )));
        }
        let agent: Agent = Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(timeout))
            .proxy(None)
            .max_redirects(0)
            .build()
            .into();
        let api = match robot {
            Some(r) => format!("{base}/api/v1/robots/{r}"),
            None => format!("{base}/api/v1"),
        };
        Ok(HttpTransport { base, api, token, agent })
    }

    fn url(&self, route: &str) -> String {
        match route {
            "metrics" => format!("{}/metrics", self.base),
            r => format!("{}/{r}", self.api),
        }
    }
}

fn transport_error(url: &str, e: ureq::Error) -> ClientError {
    match e {
        ureq::Error::BadUri(u) => ClientError::Usage(format!("--url: bad URL {u}")),
        ureq::Error::Timeout(t) => ClientError::Transport(format!("{url}: timed out ({t})")),
        ureq::Error::Io(io) => ClientError::Transport(format!("{url}: {io}")),
        other => ClientError::Transport(format!("{url}: {other}")),
    }
}

impl Transport for HttpTransport {
    fn request(
        &self,
        method: Method,
        route: &str,
        body: Option<&Value>,
    ) -> Result<Answer, ClientError> {
        let url = self.url(route);
        let auth = self.token.as_ref().map(|t| format!("Bearer {t}"));
        let result = match method {
            Method::Get | Method::Delete => {
                let mut req = if method == Method::Get {
                    self.agent.get(&url)
                } else {
                    self.agent.delete(&url)
                };
                if let Some(a) = &auth {
                    req = req.header("Authorization", a);
                }
                req.call()
            }
            Method::Put | Method::Post => {
                let mut req = if method == Method::Put {
                    self.agent.put(&url)
                } else {
                    self.agent.post(&url)
                };
                if let Some(a) = &auth {
                    req = req.header("Authorization", a);
                }
                let bytes = serde_json::to_vec(body.unwrap_or(&Value::Null))
                    .map_err(|e| ClientError::Usage(e.to_string()))?;
                req.content_type("application/json").send(&bytes[..])
            }
        };
        let mut resp = result.map_err(|e| transport_error(&url, e))?;
        let status = resp.status().as_u16();
        let text_body = resp
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.starts_with("text/"));
        let bytes = resp.body_mut().read_to_vec().map_err(|e| transport_error(&url, e))?;
        if !(200..300).contains(&status) {
            return Err(ClientError::from_error_body(status, &bytes));
        }
        if text_body {
            return Ok(Answer::Text(String::from_utf8_lossy(&bytes).into_owned()));
        }
        if bytes.iter().all(u8::is_ascii_whitespace) {
            return Ok(Answer::Json(Value::Null));
        }
        serde_json::from_slice(&bytes).map(Answer::Json).map_err(|e| {
            ClientError::Protocol(format!("{method:?} {url}: the answer is not JSON: {e}"))
        })
    }

    fn robots(&self) -> Result<Value, ClientError> {
        let all = HttpTransport { api: format!("{}/api/v1", self.base), ..self.clone() };
        all.get_json("robots")
    }

    fn status_stream(&self, interval: Duration) -> Result<Box<dyn StatusStream + '_>, ClientError> {
        Ok(Box::new(Poll { transport: self, interval, next: Instant::now() }))
    }
}

/// Polls `/api/v1/status` once per interval.
struct Poll<'a> {
    transport: &'a HttpTransport,
    interval: Duration,
    next: Instant,
}

impl StatusStream for Poll<'_> {
    fn next_status(&mut self) -> Result<Value, ClientError> {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        }
        self.next = Instant::now() + self.interval;
        self.transport.get_json("status")
    }
}
