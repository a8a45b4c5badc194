//! Fixtures shared by the API tests: an [`App`] over a running control loop
//! with the mock robot, an e-stop that records its calls, a link that is
//! always alive; the control loop's `wait_for`. Each test binary uses a part.
#![allow(dead_code)]

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pointfoot_control::{JointImpedance, JointImpedanceParams};
use pointfoot_model::config::Robot;
use pointfoot_server::api::PluginSpecBody;
use pointfoot_server::app::{App, BridgeSink, LinkMonitor};
use pointfoot_server::rt::mock::HeldLegs;
use pointfoot_server::rt::{self, LoopConfig};
use serde_json::{Value, json};

pub fn hume() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

/// Polls the loop's status until `cond` holds (20 s at most).
pub fn wait_for(
    handle: &mut rt::LoopHandle,
    what: &str,
    mut cond: impl FnMut(&rt::LoopStatus) -> bool,
) -> rt::LoopStatus {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let s = handle.status();
        if cond(&s) {
            return s;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}; last status {s:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[derive(Default)]
pub struct RecordingSink {
    pub calls: Mutex<Vec<bool>>,
    pub disturbances: Mutex<Vec<pointfoot_bridge::wire::Disturbance>>,
}
impl BridgeSink for RecordingSink {
    fn estop(&self, engaged: bool) -> Result<(), String> {
        self.calls.lock().unwrap().push(engaged);
        Ok(())
    }
    fn disturb(&self, d: pointfoot_bridge::wire::Disturbance) -> Result<(), String> {
        self.disturbances.lock().unwrap().push(d);
        Ok(())
    }
}

pub struct AlwaysAlive;
impl LinkMonitor for AlwaysAlive {
    fn alive(&self) -> bool {
        true
    }
    fn describe(&self) -> Value {
        json!({"kind": "mock", "timing": "lockstep"})
    }
}

pub fn app(token: Option<&str>) -> (Arc<App>, Arc<RecordingSink>) {
    app_for(hume(), token)
}

/// An app serving `robot` (held legs, a posture controller in the slot).
pub fn app_for(robot: Robot, token: Option<&str>) -> (Arc<App>, Arc<RecordingSink>) {
    app_with(robot, token, None)
}

/// The same, with an observer's read token.
pub fn app_with(
    robot: Robot,
    token: Option<&str>,
    read_token: Option<&str>,
) -> (Arc<App>, Arc<RecordingSink>) {
    let (hw, _, _) = HeldLegs::new(robot.clone());
    let ctrl = JointImpedance::new(JointImpedanceParams::default()).unwrap();
    let handle =
        rt::spawn(robot.clone(), Box::new(hw), Box::new(ctrl), LoopConfig::default()).unwrap();
    let estop = Arc::new(RecordingSink::default());
    let app = App::new(
        robot,
        handle,
        PluginSpecBody { kind: "joint_impedance".into(), params: json!({}) },
        PluginSpecBody { kind: "flat".into(), params: json!({"z0": 0.85}) },
        PluginSpecBody { kind: "newton".into(), params: json!({}) },
        estop.clone(),
        Arc::new(AlwaysAlive),
        token.map(str::to_owned),
        None,
    )
    .unwrap();
    let mut app = app;
    app.set_read_token(read_token.map(str::to_owned));
    let app = Arc::new(app);
    app.start_service().unwrap();
    (app, estop)
}
