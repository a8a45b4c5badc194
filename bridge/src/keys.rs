//! The key-expression table, shared by the bridge, the server and clients.
//! `bridge/README.md` holds the same table with QoS; keep them together.
//!
//! Everything lives under the robot namespace `<ns>` (the robot name by
//! default). Data and control traffic use separate prefixes so a wildcard
//! data subscriber (`<ns>/data/**`) never sees control traffic:
//!
//! | key | from → to | payload |
//! | --- | --- | --- |
//! | `<ns>/data/hw/state` | bridge → server | [`crate::wire::HardwareState`] |
//! | `<ns>/data/hw/command` | server → bridge | [`crate::wire::CommandMsg`] |
//! | `<ns>/data/sim/ground_truth` | bridge → evaluation | [`crate::wire::GroundTruth`] |
//! | `<ns>/data/hw/stats` | bridge → anyone, 1 Hz | [`crate::wire::BridgeStats`] |
//! | `<ns>/ctl/hw/estop` | anyone → bridge | [`crate::wire::EstopMsg`] |
//! | `<ns>/ctl/sim/harness` | anyone → bridge | [`crate::wire::HarnessMsg`] |
//! | `<ns>/ctl/sim/disturbance` | anyone → bridge | [`crate::wire::DisturbanceMsg`] |
//! | `<ns>/alive/bridge` | liveliness token of the bridge | — |
//! | `<ns>/alive/server` | liveliness token of the server | — |
//! | `<ns>/ctl/server/<route>` | anyone → server: query, put, delete | the HTTP API's body for `/api/v1/<route>` |
//! | `<ns>/data/server/status` | server → anyone, `zenoh.status_rate` Hz | the `/api/v1/status` body |
//!
//! `<route>` is `status`, `plugins`, `plugins/<slot>`, `goal`, `params`,
//! `plan`, `mode`, `estop` or `metrics`; `docs/zenoh-api.md` describes the
//! verbs, replies and errors.

/// The keys of one robot namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    pub state: String,
    pub command: String,
    pub ground_truth: String,
    pub bridge_stats: String,
    pub estop: String,
    pub harness: String,
    pub disturbance: String,
    pub bridge_alive: String,
    pub server_alive: String,
    /// Prefix of the server's API resources (`<ns>/ctl/server`).
    pub server_ctl: String,
    pub server_status: String,
}

impl Keys {
    pub fn new(namespace: &str) -> Keys {
        let k = |s: &str| format!("{namespace}/{s}");
        Keys {
            state: k("data/hw/state"),
            command: k("data/hw/command"),
            ground_truth: k("data/sim/ground_truth"),
            bridge_stats: k("data/hw/stats"),
            estop: k("ctl/hw/estop"),
            harness: k("ctl/sim/harness"),
            disturbance: k("ctl/sim/disturbance"),
            bridge_alive: k("alive/bridge"),
            server_alive: k("alive/server"),
            server_ctl: k("ctl/server"),
            server_status: k("data/server/status"),
        }
    }
}

/// A namespace must be one or more non-empty chunks without Zenoh wildcards or separators' abuse.
pub fn valid_namespace(ns: &str) -> bool {
    !ns.is_empty() && ns.split('/').all(|c| !c.is_empty() && !c.contains(['*', '$', '?', '#']))
}
