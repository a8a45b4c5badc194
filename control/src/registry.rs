//! The whole-body controller slot of the plugin registry: adding a
//! controller is one file and one line here.

use pointfoot_plugins::PluginError;
use pointfoot_plugins::params::{parse_params, schema_for};
use pointfoot_plugins::registry::{PluginEntry, Registry};
use serde_json::Value;

use crate::controller::{ControlError, WholeBodyController};
use crate::{damping, joint_impedance, wbic, wbosc};

pub static CONTROLLERS: Registry<dyn WholeBodyController> = Registry::new("controller", &ENTRIES);

fn param_error(plugin: &'static str, e: ControlError) -> PluginError {
    match e {
        ControlError::Param { field, reason } => {
            PluginError::InvalidParam { plugin, field, reason }
        }
        other => PluginError::InvalidParam {
            plugin,
            field: "(parameters)".into(),
            reason: other.to_string(),
        },
    }
}

static ENTRIES: [PluginEntry<dyn WholeBodyController>; 4] = [
    PluginEntry {
        name: wbosc::controller::NAME,
        summary: wbosc::controller::SUMMARY,
        schema: || {
            schema_for::<wbosc::WboscParams>(wbosc::controller::NAME, wbosc::controller::SUMMARY)
        },
        build: |v: &Value| {
            let p = parse_params(wbosc::controller::NAME, v)?;
            Ok(Box::new(wbosc::WboscController::new(p)) as Box<dyn WholeBodyController>)
        },
    },
    PluginEntry {
        name: wbic::NAME,
        summary: wbic::SUMMARY,
        schema: wbic::schema,
        build: |v: &Value| {
            let (tasks, qp) = wbic::parse(v)?;
            Ok(Box::new(wbic::Wbic::new(tasks, qp)) as Box<dyn WholeBodyController>)
        },
    },
    PluginEntry {
        name: joint_impedance::NAME,
        summary: joint_impedance::SUMMARY,
        schema: || {
            schema_for::<joint_impedance::JointImpedanceParams>(
                joint_impedance::NAME,
                joint_impedance::SUMMARY,
            )
        },
        build: |v: &Value| {
            let p = parse_params(joint_impedance::NAME, v)?;
            let c = joint_impedance::JointImpedance::new(p)
                .map_err(|e| param_error(joint_impedance::NAME, e))?;
            Ok(Box::new(c) as Box<dyn WholeBodyController>)
        },
    },
    PluginEntry {
        name: damping::NAME,
        summary: damping::SUMMARY,
        schema: || schema_for::<damping::DampingParams>(damping::NAME, damping::SUMMARY),
        build: |v: &Value| {
            let p = parse_params(damping::NAME, v)?;
            Ok(Box::new(damping::Damping::new(p)) as Box<dyn WholeBodyController>)
        },
    },
];

#[cfg(test)]
mod tests {
    use super::*;
    use pointfoot_plugins::registry::PluginSpec;
    use serde_json::json;

    #[test]
    fn builds_by_name_and_rejects_bad_parameters() {
        let c = CONTROLLERS
            .build(&PluginSpec::with_params("joint_impedance", json!({"frequency": 2.5})))
            .unwrap();
        assert_eq!(c.name(), "joint_impedance");
        assert_eq!(c.params()["frequency"], 2.5);
        assert_eq!(c.params()["damping_ratio"], 1.0);
        let e = CONTROLLERS
            .build(&PluginSpec::with_params("joint_impedance", json!({"frequency": -1.0})))
            .unwrap_err();
        assert!(e.to_string().contains("parameter `frequency`"), "{e}");
        let e =
            CONTROLLERS.build(&PluginSpec::with_params("damping", json!({"kv": 1.0}))).unwrap_err();
        assert!(e.to_string().contains("unknown parameter `kv`"), "{e}");
        let e = CONTROLLERS.build(&PluginSpec::new("pid")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown controller kind `pid` (known: wbosc, wbic, joint_impedance, damping)"
        );
        let d = CONTROLLERS.describe();
        assert_eq!(d[2].params["properties"]["frequency"]["default"], 3.0);
    }
}
