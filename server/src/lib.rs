//! The control server: the real-time loop and (to come) its HTTP and Zenoh
//! APIs. The `pointfoot` binary's subcommands live in `main.rs` and `cli/`.

pub mod rt;
