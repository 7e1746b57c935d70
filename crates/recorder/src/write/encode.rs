//! JSON encoding of the payloads, on the logger thread. Field names follow the shipped schemas.
//!
//! Non-finite numbers become `null` (serde_json's behaviour); in `foxglove.JointStates`, whose
//! numeric fields are optional, an unknown value is omitted instead.

use serde::ser::{SerializeMap, SerializeSeq};
use serde::{Serialize, Serializer};

use crate::messages::{
    ControllerStateSample, FramePoses, GraspEvent, JointStatesSample, JointTorquesSample,
    LoopTimingSample, Pose, SceneEntity, Shape, WrenchSample,
};

/// `{sec, nsec}` of a nanosecond timestamp.
#[derive(Serialize, Clone, Copy)]
pub(crate) struct Time {
    sec: u64,
    nsec: u32,
}

impl Time {
    pub(crate) fn from_ns(t_ns: u64) -> Self {
        Self {
            sec: t_ns / 1_000_000_000,
            nsec: (t_ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

impl Vector3 {
    fn new(v: &[f64]) -> Self {
        Self {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct PoseJson {
    position: Vector3,
    orientation: Quaternion,
}

impl From<&Pose> for PoseJson {
    fn from(p: &Pose) -> Self {
        let q = p.rotation_xyzw;
        Self {
            position: Vector3::new(&p.translation),
            orientation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        }
    }
}

#[derive(Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    fn new(c: &[f64; 4]) -> Self {
        Self {
            r: c[0],
            g: c[1],
            b: c[2],
            a: c[3],
        }
    }
}

#[derive(Serialize)]
struct Twist {
    linear: Vector3,
    angular: Vector3,
}

impl Twist {
    fn new(v: &[f64; 6]) -> Self {
        Self {
            linear: Vector3::new(&v[..3]),
            angular: Vector3::new(&v[3..]),
        }
    }
}

/// Serialises a sequence produced on demand, so no `Vec` of views is built per message.
struct Seq<F>(F);

impl<F, I, T> Serialize for Seq<F>
where
    F: Fn() -> I,
    I: ExactSizeIterator<Item = T>,
    T: Serialize,
{
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let it = (self.0)();
        let mut seq = s.serialize_seq(Some(it.len()))?;
        for item in it {
            seq.serialize_element(&item)?;
        }
        seq.end()
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

#[derive(Serialize)]
struct JointStateJson<'a> {
    name: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    position: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    velocity: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    effort: Option<f64>,
}

pub(crate) fn joint_states(
    out: &mut Vec<u8>,
    m: &JointStatesSample,
    names: &[String],
) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<J> {
        timestamp: Time,
        joints: J,
    }
    let (q, qd, tau) = (
        m.position.as_slice(),
        m.velocity.as_slice(),
        m.effort.as_slice(),
    );
    let joints = Seq(|| {
        names.iter().enumerate().map(|(i, name)| JointStateJson {
            name,
            position: q.get(i).copied().and_then(finite),
            velocity: qd.get(i).copied().and_then(finite),
            effort: tau.get(i).copied().and_then(finite),
        })
    });
    serde_json::to_writer(
        out,
        &Msg {
            timestamp: Time::from_ns(m.t_ns),
            joints,
        },
    )
}

pub(crate) fn joint_torques(out: &mut Vec<u8>, m: &JointTorquesSample) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<'a> {
        timestamp: Time,
        measured: &'a [f64],
        bias: &'a [f64],
        interaction: &'a [f64],
        true_transmitted: &'a [f64],
        true_external: &'a [f64],
    }
    serde_json::to_writer(
        out,
        &Msg {
            timestamp: Time::from_ns(m.t_ns),
            measured: m.measured.as_slice(),
            bias: m.bias.as_slice(),
            interaction: m.interaction.as_slice(),
            true_transmitted: m.true_transmitted.as_slice(),
            true_external: m.true_external.as_slice(),
        },
    )
}

pub(crate) fn wrench(
    out: &mut Vec<u8>,
    m: &WrenchSample,
    frame_id: &str,
) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<'a> {
        timestamp: Time,
        frame_id: &'a str,
        force: Vector3,
        torque: Vector3,
        #[serde(skip_serializing_if = "Option::is_none")]
        force_sigma: Option<Vector3>,
        #[serde(skip_serializing_if = "Option::is_none")]
        torque_sigma: Option<Vector3>,
    }
    let w = &m.wrench_hand;
    serde_json::to_writer(
        out,
        &Msg {
            timestamp: Time::from_ns(m.t_ns),
            frame_id,
            force: Vector3::new(&w[..3]),
            torque: Vector3::new(&w[3..]),
            force_sigma: m.sigma_hand.map(|s| Vector3::new(&s[..3])),
            torque_sigma: m.sigma_hand.map(|s| Vector3::new(&s[3..])),
        },
    )
}

pub(crate) fn controller(
    out: &mut Vec<u8>,
    m: &ControllerStateSample,
    frame_id: &str,
) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<'a> {
        timestamp: Time,
        frame_id: &'a str,
        velocity_state: Twist,
        twist_command: Twist,
        joint_velocity_command: &'a [f64],
        finger_command: f64,
        status: &'a str,
        fault: &'a str,
        manipulability: f64,
    }
    serde_json::to_writer(
        out,
        &Msg {
            timestamp: Time::from_ns(m.t_ns),
            frame_id,
            velocity_state: Twist::new(&m.velocity_state_hand),
            twist_command: Twist::new(&m.twist_command_hand),
            joint_velocity_command: m.joint_velocity_command.as_slice(),
            finger_command: m.finger_command,
            status: m.status.as_str(),
            fault: m.fault.as_str(),
            manipulability: m.manipulability,
        },
    )
}

pub(crate) fn event(out: &mut Vec<u8>, m: &GraspEvent) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<'a> {
        timestamp: Time,
        kind: &'a str,
        detail: &'a str,
    }
    serde_json::to_writer(
        out,
        &Msg {
            timestamp: Time::from_ns(m.t_ns),
            kind: m.kind.as_str(),
            detail: m.detail.as_str(),
        },
    )
}

pub(crate) fn loop_timing(out: &mut Vec<u8>, m: &LoopTimingSample) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<'a> {
        timestamp: Time,
        #[serde(skip_serializing_if = "Option::is_none")]
        period: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        jitter: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        latency: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        sample_age: Option<f64>,
        action: &'a str,
        phase: &'a str,
    }
    serde_json::to_writer(
        out,
        &Msg {
            timestamp: Time::from_ns(m.t_ns),
            period: m.period.and_then(finite),
            jitter: m.jitter.and_then(finite),
            latency: m.latency.and_then(finite),
            sample_age: m.sample_age.and_then(finite),
            action: m.action.as_str(),
            phase: m.phase.as_str(),
        },
    )
}

pub(crate) fn frame_transforms(
    out: &mut Vec<u8>,
    m: &FramePoses,
    frames: &[(String, String)],
) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Transform<'a> {
        timestamp: Time,
        parent_frame_id: &'a str,
        child_frame_id: &'a str,
        translation: Vector3,
        rotation: Quaternion,
    }
    #[derive(Serialize)]
    struct Msg<T> {
        transforms: T,
    }
    let t = Time::from_ns(m.t_ns);
    let transforms = Seq(|| {
        m.as_slice().iter().zip(frames).map(|(p, (parent, child))| {
            let pose = PoseJson::from(p);
            Transform {
                timestamp: t,
                parent_frame_id: parent,
                child_frame_id: child,
                translation: pose.position,
                rotation: pose.orientation,
            }
        })
    });
    serde_json::to_writer(out, &Msg { transforms })
}

/// The primitive arrays of a `SceneEntity` are all required by the schema, even when empty.
struct EntityJson<'a> {
    t: Time,
    e: &'a SceneEntity,
}

impl Serialize for EntityJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Primitive {
            pose: PoseJson,
            size: Vector3,
            color: Color,
        }
        #[derive(Serialize)]
        struct CylinderJson {
            pose: PoseJson,
            size: Vector3,
            bottom_scale: f64,
            top_scale: f64,
            color: Color,
        }
        let (mut cubes, mut spheres, mut cylinders) = (Vec::new(), Vec::new(), Vec::new());
        for shape in &self.e.shapes {
            match shape {
                Shape::Cube { pose, size, color } => cubes.push(Primitive {
                    pose: pose.into(),
                    size: Vector3::new(size),
                    color: Color::new(color),
                }),
                Shape::Sphere { pose, size, color } => spheres.push(Primitive {
                    pose: pose.into(),
                    size: Vector3::new(size),
                    color: Color::new(color),
                }),
                Shape::Cylinder { pose, size, color } => cylinders.push(CylinderJson {
                    pose: pose.into(),
                    size: Vector3::new(size),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Color::new(color),
                }),
            }
        }
        let empty: [u8; 0] = [];
        let mut m = s.serialize_map(Some(14))?;
        m.serialize_entry("timestamp", &self.t)?;
        m.serialize_entry("frame_id", &self.e.frame_id)?;
        m.serialize_entry("id", &self.e.id)?;
        m.serialize_entry("lifetime", &Time::from_ns(0))?;
        m.serialize_entry("frame_locked", &self.e.frame_locked)?;
        m.serialize_entry("metadata", &empty)?;
        m.serialize_entry("arrows", &empty)?;
        m.serialize_entry("cubes", &cubes)?;
        m.serialize_entry("spheres", &spheres)?;
        m.serialize_entry("cylinders", &cylinders)?;
        m.serialize_entry("lines", &empty)?;
        m.serialize_entry("triangles", &empty)?;
        m.serialize_entry("texts", &empty)?;
        m.serialize_entry("models", &empty)?;
        m.end()
    }
}

pub(crate) fn scene_update(
    out: &mut Vec<u8>,
    t_ns: u64,
    entities: &[SceneEntity],
) -> serde_json::Result<()> {
    #[derive(Serialize)]
    struct Msg<E> {
        deletions: [u8; 0],
        entities: E,
    }
    let t = Time::from_ns(t_ns);
    let entities = Seq(|| entities.iter().map(|e| EntityJson { t, e }));
    serde_json::to_writer(
        out,
        &Msg {
            deletions: [],
            entities,
        },
    )
}
