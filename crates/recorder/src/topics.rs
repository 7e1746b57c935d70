//! Topic names, schema names and the JSON schemas shipped with the crate.
//!
//! `docs/RECORDING.md` documents every topic and field.

/// `foxglove.JointStates`: joint angles, velocities and measured torques.
pub const JOINT_STATES: &str = "/joint_states";
/// `tactile_grasp.JointTorques`: measured, bias, interaction and true torques.
pub const JOINT_TORQUES: &str = "/joint_torques";
/// `tactile_grasp.Wrench`: the estimated hand-frame wrench with per-axis sigma.
pub const WRENCH_ESTIMATED: &str = "/wrench/estimated";
/// `tactile_grasp.Wrench`: the true hand-frame contact wrench (simulation only).
pub const WRENCH_TRUE: &str = "/wrench/true";
/// `tactile_grasp.Wrench`: the estimated hand-frame wrench before the threshold filter
/// (low-passed only: what the regulation and the force limit watch), in live recordings.
pub const WRENCH_FILTERED: &str = "/wrench/filtered";
/// `tactile_grasp.Wrench`: a live arm driver's own estimate of the tool wrench, in the
/// driver's base frame (kinova-ros `out/tool_wrench`).
pub const WRENCH_DRIVER: &str = "/wrench/driver";
/// `tactile_grasp.LoopTiming`: a live loop's timing, one message per tick.
pub const LOOP_TIMING: &str = "/loop/timing";
/// `tactile_grasp.ControllerState`: the controller's state and commands.
pub const CONTROLLER: &str = "/controller";
/// `foxglove.FrameTransforms`: link and object poses.
pub const TF: &str = "/tf";
/// `foxglove.SceneUpdate`: the table and the object as primitives.
pub const SCENE: &str = "/scene";
/// `tactile_grasp.GraspEvent`: discrete grasp events.
pub const EVENTS: &str = "/events";

/// Name of the metadata record holding the run's parameters, seed, model identity and versions.
pub const RUN_INFO: &str = "run_info";
/// Name of the metadata record that [`Recorder::finish`](crate::Recorder::finish) writes last:
/// the drop policy and the drop and wait counts (`on_full`, `dropped`, `dropped.<topic>`,
/// `blocked`, `channel_capacity`).
pub const RECORDER_STATS: &str = "recorder_stats";

/// Registered name of Foxglove's joint-state schema.
pub const SCHEMA_JOINT_STATES: &str = "foxglove.JointStates";
/// Registered name of Foxglove's transform-list schema.
pub const SCHEMA_FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Registered name of Foxglove's 3D scene schema.
pub const SCHEMA_SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// The project's wrench schema.
pub const SCHEMA_WRENCH: &str = "tactile_grasp.Wrench";
/// The project's joint-torque schema.
pub const SCHEMA_JOINT_TORQUES: &str = "tactile_grasp.JointTorques";
/// The project's controller-state schema.
pub const SCHEMA_CONTROLLER_STATE: &str = "tactile_grasp.ControllerState";
/// The project's grasp-event schema.
pub const SCHEMA_GRASP_EVENT: &str = "tactile_grasp.GraspEvent";
/// The project's loop-timing schema.
pub const SCHEMA_LOOP_TIMING: &str = "tactile_grasp.LoopTiming";

/// A schema shipped in `crates/recorder/schemas/`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchemaFile {
    /// The registered name (the schema record's name).
    pub name: &'static str,
    /// The JSON Schema text.
    pub json: &'static str,
}

/// Every schema the recorder writes.
pub const SCHEMAS: [SchemaFile; 8] = [
    SchemaFile {
        name: SCHEMA_JOINT_STATES,
        json: include_str!("../schemas/JointStates.json"),
    },
    SchemaFile {
        name: SCHEMA_FRAME_TRANSFORMS,
        json: include_str!("../schemas/FrameTransforms.json"),
    },
    SchemaFile {
        name: SCHEMA_SCENE_UPDATE,
        json: include_str!("../schemas/SceneUpdate.json"),
    },
    SchemaFile {
        name: SCHEMA_WRENCH,
        json: include_str!("../schemas/Wrench.json"),
    },
    SchemaFile {
        name: SCHEMA_JOINT_TORQUES,
        json: include_str!("../schemas/JointTorques.json"),
    },
    SchemaFile {
        name: SCHEMA_CONTROLLER_STATE,
        json: include_str!("../schemas/ControllerState.json"),
    },
    SchemaFile {
        name: SCHEMA_GRASP_EVENT,
        json: include_str!("../schemas/GraspEvent.json"),
    },
    SchemaFile {
        name: SCHEMA_LOOP_TIMING,
        json: include_str!("../schemas/LoopTiming.json"),
    },
];

/// Every topic the recorder writes, with its schema name.
pub const TOPICS: [(&str, &str); 11] = [
    (JOINT_STATES, SCHEMA_JOINT_STATES),
    (JOINT_TORQUES, SCHEMA_JOINT_TORQUES),
    (WRENCH_ESTIMATED, SCHEMA_WRENCH),
    (WRENCH_TRUE, SCHEMA_WRENCH),
    (CONTROLLER, SCHEMA_CONTROLLER_STATE),
    (TF, SCHEMA_FRAME_TRANSFORMS),
    (SCENE, SCHEMA_SCENE_UPDATE),
    (EVENTS, SCHEMA_GRASP_EVENT),
    (WRENCH_FILTERED, SCHEMA_WRENCH),
    (WRENCH_DRIVER, SCHEMA_WRENCH),
    (LOOP_TIMING, SCHEMA_LOOP_TIMING),
];

/// The shipped schema of a registered name.
pub fn schema(name: &str) -> Option<&'static SchemaFile> {
    SCHEMAS.iter().find(|s| s.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_schemas_are_json_titled_by_their_name() {
        for s in SCHEMAS {
            let v: serde_json::Value = serde_json::from_str(s.json).unwrap();
            assert_eq!(v["title"], s.name, "schema file of {}", s.name);
        }
        for (topic, name) in TOPICS {
            assert!(
                schema(name).is_some(),
                "{topic} uses an unshipped schema {name}"
            );
        }
    }
}
