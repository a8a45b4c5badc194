//! JSON schemas of the recorded channels (MCAP `jsonschema` encoding).
//! The two Foxglove ones follow Foxglove's published `FrameTransforms` and
//! `SceneUpdate` schemas (the fields written here), so its 3-D panel reads them.

pub const HARDWARE_STATE: &str = r#"{
  "title": "pointfoot.HardwareState",
  "description": "The hardware sample the control tick used (actuator order)",
  "type": "object",
  "properties": {
    "tick": {"type": "integer"},
    "time": {"type": "number", "description": "robot time, s"},
    "joint_position": {"type": "array", "items": {"type": "number"}, "description": "rad"},
    "joint_velocity": {"type": "array", "items": {"type": "number"}, "description": "rad/s"},
    "imu_orientation": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4, "description": "base to world, x y z w"},
    "imu_angular_velocity": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "base frame, rad/s"},
    "foot_switch": {"type": "array", "items": {"type": "boolean"}, "minItems": 2, "maxItems": 2, "description": "right, left"}
  }
}"#;

pub const ESTIMATE: &str = r#"{
  "title": "pointfoot.Estimate",
  "description": "The estimator's state and the walking state machine's reference after the tick",
  "type": "object",
  "properties": {
    "tick": {"type": "integer"},
    "time": {"type": "number"},
    "com": {"type": "array", "items": {"type": "number"}, "description": "world, m"},
    "com_velocity": {"type": "array", "items": {"type": "number"}, "description": "m/s"},
    "base_position": {"type": "array", "items": {"type": "number"}},
    "base_orientation": {"type": "array", "items": {"type": "number"}, "description": "x y z w"},
    "feet": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}, "description": "right, left, world"},
    "contact": {"type": "array", "items": {"type": "boolean"}},
    "foot_load": {"type": "array", "items": {"type": "number"}, "description": "normal force from the joint torques, N"},
    "phase": {"type": "string"},
    "stance": {"type": "string", "enum": ["right", "left"]},
    "steps": {"type": "integer"},
    "com_height_target": {"type": "number", "description": "m"},
    "landing_target": {"type": ["array", "null"], "items": {"type": "number"}},
    "goal": {"type": "array", "items": {"type": "number"}, "description": "where the goal is now (walks; a server logs its goals on /events)"}
  }
}"#;

pub const COMMAND: &str = r#"{
  "title": "pointfoot.Command",
  "description": "The joint command sent after the tick",
  "type": "object",
  "properties": {
    "tick": {"type": "integer"},
    "time": {"type": "number"},
    "controller": {"type": "string"},
    "torque": {"type": "array", "items": {"type": "number"}, "description": "N m, actuator order"},
    "schedule": {"type": "array", "items": {"type": "string", "enum": ["stance", "swing"]}, "description": "gain schedule of the right and left leg"},
    "compute_us": {"type": "number", "description": "the tick's compute time"}
  }
}"#;

pub const TRUTH: &str = r#"{
  "title": "pointfoot.Truth",
  "description": "The simulator's ground truth (simulated runs only)",
  "type": "object",
  "properties": {
    "tick": {"type": "integer"},
    "time": {"type": "number"},
    "com": {"type": "array", "items": {"type": "number"}},
    "com_velocity": {"type": "array", "items": {"type": "number"}},
    "base_position": {"type": "array", "items": {"type": "number"}},
    "base_orientation": {"type": "array", "items": {"type": "number"}},
    "feet": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
    "slip": {"type": "array", "items": {"type": "number"}, "description": "distance slipped so far per foot, m"},
    "spring_torque": {"type": "array", "items": {"type": "number"}, "description": "SEA spring torques, N m"}
  }
}"#;

pub const PHASE: &str = r#"{
  "title": "pointfoot.Phase",
  "description": "The state machine entered a phase",
  "type": "object",
  "properties": {
    "event": {"const": "phase"},
    "time": {"type": "number"},
    "phase": {"type": "string"},
    "stance": {"type": "string"}
  }
}"#;

pub const PLAN: &str = r#"{
  "title": "pointfoot.Plan",
  "description": "A plan became the landing target",
  "type": "object",
  "properties": {
    "event": {"const": "plan"},
    "time": {"type": "number"},
    "id": {"type": "integer"},
    "origin": {"type": "string", "enum": ["planner", "host_fallback", "lift_deadline"]},
    "footstep": {"type": "array", "items": {"type": "number"}},
    "switch_state": {"type": "array", "items": {"type": "number"}, "description": "predicted x, xdot, y, ydot at the switch"},
    "root_residual": {"type": "array", "items": {"type": "number"}},
    "time_scale": {"type": "number"}
  }
}"#;

pub const FOOTSTEP: &str = r#"{
  "title": "pointfoot.Footstep",
  "description": "A foot touched down",
  "type": "object",
  "properties": {
    "event": {"const": "touchdown"},
    "time": {"type": "number"},
    "step": {"type": "integer"},
    "side": {"type": "string"},
    "position": {"type": "array", "items": {"type": "number"}, "description": "where it landed (estimate)"},
    "target": {"type": "array", "items": {"type": "number"}, "description": "where it was to land"},
    "contact": {"type": "boolean"},
    "switch_time": {"type": "number"}
  }
}"#;

pub const EVENT: &str = r#"{
  "title": "pointfoot.Event",
  "description": "Falls, harness requests, controller swaps, API calls and faults",
  "type": "object",
  "properties": {
    "event": {"type": "string", "description": "fall, harness, controller, loop (the control loop's mode), or an API call: mode, goal, gait, swap, push, estop"},
    "mode": {"description": "loop: starting, active or safe; an API mode call: its request"},
    "time": {"type": "number"},
    "reason": {"type": "string", "description": "fall: why"},
    "com": {"type": "array", "items": {"type": "number"}, "description": "fall: the CoM then"},
    "tilt": {"type": "number", "description": "fall: torso tilt, rad"},
    "request": {"type": "string", "description": "harness: what the state machine asked of it"},
    "detail": {"description": "controller and API calls: what changed"}
  }
}"#;

pub const FRAME_TRANSFORMS: &str = r#"{
  "title": "foxglove.FrameTransforms",
  "description": "An array of FrameTransform messages",
  "type": "object",
  "properties": {
    "transforms": {
      "type": "array",
      "items": {
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
          "timestamp": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}},
          "parent_frame_id": {"type": "string"},
          "child_frame_id": {"type": "string"},
          "translation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
          "rotation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}
        }
      }
    }
  }
}"#;

pub const SCENE_UPDATE: &str = r#"{
  "title": "foxglove.SceneUpdate",
  "description": "An update to the entities displayed in a 3D scene",
  "type": "object",
  "properties": {
    "deletions": {"type": "array", "items": {"type": "object"}},
    "entities": {
      "type": "array",
      "items": {
        "title": "foxglove.SceneEntity",
        "type": "object",
        "properties": {
          "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
          "frame_id": {"type": "string"},
          "id": {"type": "string"},
          "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
          "frame_locked": {"type": "boolean"},
          "spheres": {
            "type": "array",
            "items": {
              "title": "foxglove.SpherePrimitive",
              "type": "object",
              "properties": {
                "pose": {"type": "object", "properties": {
                  "position": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
                  "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}
                }},
                "size": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
                "color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}}
              }
            }
          }
        }
      }
    }
  }
}"#;
