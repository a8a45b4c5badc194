//! The control server: the real-time loop, the non-real-time application
//! state behind the APIs, and the HTTP and Zenoh APIs. The `pointfoot` binary's
//! subcommands live in `main.rs` and `cli/`.

pub mod api;
pub mod app;
pub mod config;
pub mod dashboard;
pub mod generate;
pub mod hardware;
pub mod http;
pub mod openapi;
pub mod persist;
pub mod planning;
pub mod record;
pub mod remote_planner;
pub mod rt;
pub mod walk;
pub mod zenoh_api;
pub mod zenoh_link;
