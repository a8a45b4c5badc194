//! Property tests of every decoder the bridge and the server run on bytes
//! from the network or a file (the wire messages, the bridge, server and
//! robot configs, the URDF, walk scenarios): random bytes, and valid
//! documents with bytes changed, cut, inserted, or numbers swapped for
//! extremes. None may panic; what parses is then validated (a command or a
//! disturbance applied to a bridge, a robot bound to its model, a scenario
//! resolved), which may not panic either.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use pointfoot_bridge::Bridge;
use pointfoot_bridge::config::{BridgeConfig, HarnessMode};
use pointfoot_bridge::wire::{
    BridgeStats, CommandMsg, DisturbanceMsg, EstopMsg, GroundTruth, HardwareState, HarnessMsg,
    JointCommand,
};
use pointfoot_model::config::RobotConfig;
use pointfoot_model::urdf::model_from_urdf_str;
use pointfoot_server::config::ServeConfig;
use pointfoot_server::walk::scenario::Scenario;
use proptest::prelude::*;
use proptest::sample::Index;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bridge() -> &'static Mutex<Bridge> {
    static B: OnceLock<Mutex<Bridge>> = OnceLock::new();
    B.get_or_init(|| {
        let mut cfg = BridgeConfig {
            robot: repo().join("deploy/robots/hume/hume.toml"),
            ..BridgeConfig::default()
        };
        cfg.harness.mode = HarnessMode::Held;
        Mutex::new(Bridge::from_config(&cfg).unwrap())
    })
}

/// Valid messages of every kind, as the wire carries them.
fn messages() -> Vec<String> {
    let b = bridge().lock().unwrap_or_else(|e| e.into_inner());
    let state = serde_json::to_string(b.latest_state()).unwrap();
    let n = b.latest_state().joint_position.len();
    drop(b);
    let command = CommandMsg {
        version: 1,
        seq: 7,
        state_seq: 3,
        joints: vec![
            JointCommand {
                tau: 1.5,
                q: 0.2,
                qd: -0.1,
                kp: 40.0,
                kd: 2.0,
                ..Default::default()
            };
            n
        ],
    };
    vec![
        state,
        serde_json::to_string(&command).unwrap(),
        r#"{"version":1,"engaged":true}"#.into(),
        r#"{"version":1,"action":"lower"}"#.into(),
        r#"{"version":1,"mode":"rope"}"#.into(),
        r#"{"version":1,"disturbance":{"kind":"push","link":"torso","point":[0,0,0.1],"force":[30,0,0],"duration":0.1}}"#.into(),
        r#"{"version":1,"disturbance":{"kind":"link_faults","seed":2,"state":{"drop":0.1,"spike_probability":0.5,"spike_ms":3},"command":{"reorder":0.2,"reorder_ms":1}}}"#.into(),
        r#"{"version":1,"disturbance":{"kind":"friction_scale","scale":0.5}}"#.into(),
        r#"{"version":1,"disturbance":{"kind":"sensor_delay","periods":3}}"#.into(),
        serde_json::to_string(&BridgeStats::default()).unwrap(),
    ]
}

/// Every decoder on `bytes`; what parses is validated and applied.
fn decode_all(bytes: &[u8]) {
    let n = 6;
    if let Ok(s) = serde_json::from_slice::<HardwareState>(bytes) {
        let _ = s.validate(n);
    }
    if let Ok(c) = serde_json::from_slice::<CommandMsg>(bytes) {
        let _ = c.validate(n);
        let mut b = bridge().lock().unwrap_or_else(|e| e.into_inner());
        if b.submit(&c).is_ok() {
            b.advance();
        }
    }
    let _ = serde_json::from_slice::<EstopMsg>(bytes);
    if let Ok(h) = serde_json::from_slice::<HarnessMsg>(bytes) {
        let _ = h.command();
    }
    if let Ok(d) = serde_json::from_slice::<DisturbanceMsg>(bytes) {
        let mut b = bridge().lock().unwrap_or_else(|e| e.into_inner());
        let _ = b.disturb(&d.disturbance);
        b.advance();
    }
    let _ = serde_json::from_slice::<BridgeStats>(bytes);
    let _ = serde_json::from_slice::<GroundTruth>(bytes);
}

/// Extremes a number in a document is swapped for.
const EXTREMES: [&str; 12] = [
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-320",
    "18446744073709551615",
    "-9223372036854775808",
    "4294967296",
    "1e999",
    "-1",
    "null",
    "\"x\"",
];

/// `text` with one edit: a byte changed, a cut, a byte inserted, or a number swapped.
fn mutate(text: &str, kind: u8, at: Index, byte: u8, extreme: Index) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    let i = at.index(b.len().max(1)).min(b.len().saturating_sub(1));
    match kind % 4 {
        0 if !b.is_empty() => b[i] = byte,
        1 => b.truncate(i),
        2 => b.insert(i, byte),
        _ => {
            // The number starting at or after `i`, if any.
            let start = (i..b.len()).find(|&k| b[k].is_ascii_digit());
            if let Some(s) = start {
                let e = (s..b.len())
                    .find(|&k| !(b[k].is_ascii_digit() || b".eE+-".contains(&b[k])))
                    .unwrap_or(b.len());
                let x = EXTREMES[extreme.index(EXTREMES.len())].as_bytes();
                b.splice(s..e, x.iter().copied());
            }
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

    #[test]
    fn wire_decoders_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        decode_all(&bytes);
    }

    #[test]
    fn wire_decoders_never_panic_on_edited_messages(
        which in any::<Index>(), kind in any::<u8>(), at in any::<Index>(), byte in any::<u8>(),
        extreme in any::<Index>(), again in any::<Index>(),
    ) {
        let all = messages();
        let text = &all[which.index(all.len())];
        let once = mutate(text, kind, at, byte, extreme);
        decode_all(&once);
        // And a second edit on top of the first.
        let twice = mutate(&String::from_utf8_lossy(&once), kind.wrapping_add(1), again, byte, extreme);
        decode_all(&twice);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// The bridge's and the server's TOML configs: parsed (which validates), never a panic.
    #[test]
    fn configs_never_panic_on_edited_files(
        kind in any::<u8>(), at in any::<Index>(), byte in any::<u8>(), extreme in any::<Index>(),
    ) {
        let bridge = mutate(include_str!("../../deploy/bridge.toml"), kind, at, byte, extreme);
        if let Ok(s) = std::str::from_utf8(&bridge) {
            let _ = BridgeConfig::from_toml_str(s, "bridge.toml");
        }
        let server = mutate(include_str!("../../deploy/server.toml"), kind, at, byte, extreme);
        if let Ok(s) = std::str::from_utf8(&server) {
            let _ = ServeConfig::from_toml_str(s, "server.toml");
        }
    }

    /// The URDF and the robot TOML, each edited and bound to the other's
    /// valid version: the model's and the config's checks, never a panic.
    #[test]
    fn robot_descriptions_never_panic_on_edited_files(
        kind in any::<u8>(), at in any::<Index>(), byte in any::<u8>(), extreme in any::<Index>(),
    ) {
        let urdf = include_str!("../../deploy/robots/hume/hume.urdf");
        let toml = include_str!("../../deploy/robots/hume/hume.toml");
        let edited = mutate(urdf, kind, at, byte, extreme);
        if let Ok(text) = std::str::from_utf8(&edited)
            && let Ok(model) = model_from_urdf_str(text, "hume.urdf")
        {
            let config = RobotConfig::from_toml_str(toml, "hume.toml").unwrap();
            let _ = config.bind(model, "hume.toml");
        }
        let edited = mutate(toml, kind, at, byte, extreme);
        if let Ok(text) = std::str::from_utf8(&edited)
            && let Ok(config) = RobotConfig::from_toml_str(text, "hume.toml")
        {
            let model = model_from_urdf_str(urdf, "hume.urdf").unwrap();
            let _ = config.bind(model, "hume.toml");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// A walk scenario: parsed and resolved (robot, bridge and stack
    /// configs built), never a panic.
    #[test]
    fn scenarios_never_panic_on_edited_files(
        kind in any::<u8>(), at in any::<Index>(), byte in any::<u8>(), extreme in any::<Index>(),
        which in any::<Index>(),
    ) {
        let texts = [
            include_str!("../../docs/walking/flat.toml"),
            include_str!("../../docs/walking/pushes.toml"),
            include_str!("../../docs/walking/platform.toml"),
        ];
        let edited = mutate(texts[which.index(texts.len())], kind, at, byte, extreme);
        if let Ok(text) = std::str::from_utf8(&edited)
            && let Ok(s) = toml::from_str::<Scenario>(text)
        {
            let _ = s.resolve(&repo().join("docs/walking"));
        }
    }
}
