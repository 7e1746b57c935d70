//! A synthetic run whose every value is a known function of the tick, shared by the tests.
#![allow(dead_code)]

use tg_recorder::*;

pub const JOINTS: [&str; 6] = [
    "m1n6s200_joint_1",
    "m1n6s200_joint_2",
    "m1n6s200_joint_3",
    "m1n6s200_joint_4",
    "m1n6s200_joint_5",
    "m1n6s200_joint_6",
];
pub const BASE: &str = "m1n6s200_link_base";
pub const LINKS: [&str; 7] = [
    "m1n6s200_link_1",
    "m1n6s200_link_2",
    "m1n6s200_link_3",
    "m1n6s200_link_4",
    "m1n6s200_link_5",
    "m1n6s200_link_6",
    "m1n6s200_end_effector",
];
pub const DT_NS: u64 = 1_000_000;

/// The fixture's recorder: six joints, the link frames, a table and a can.
pub fn builder() -> RecorderBuilder {
    let mut b = Recorder::builder(JOINTS)
        .run_info("program_version", "test")
        .run_info("seed", "42")
        .run_info("calibration_model", "none")
        .run_info("param.v_dz", "0.0055");
    for link in LINKS {
        b = b.frame(BASE, link);
    }
    b.frame(BASE, "object")
        .scene_entity(SceneEntity {
            id: "table".into(),
            frame_id: BASE.into(),
            frame_locked: false,
            shapes: vec![Shape::cube(
                Pose::from_translation([0.5, 0.0, -0.02]),
                [0.8, 1.0, 0.04],
                [0.6, 0.5, 0.4, 1.0],
            )],
        })
        .scene_entity(SceneEntity {
            id: "can".into(),
            frame_id: "object".into(),
            frame_locked: true,
            shapes: vec![Shape::cylinder(
                Pose::IDENTITY,
                0.033,
                0.123,
                [0.8, 0.1, 0.1, 1.0],
            )],
        })
}

/// [`builder`] with the logger thread on or off (`false`: inline writing).
pub fn builder_threaded(threaded: bool) -> RecorderBuilder {
    builder().options(RecorderOptions {
        threaded,
        ..Default::default()
    })
}

/// Value of channel `c` of joint `j` at tick `k`: distinct, smooth, exactly reproducible.
pub fn value(k: u64, j: usize, c: usize) -> f64 {
    ((k as f64) * 1e-3 * (1.0 + c as f64) + j as f64 * 0.7).sin() * (1.0 + c as f64)
}

fn jv(k: u64, c: usize) -> JointVector {
    let v: Vec<f64> = (0..6).map(|j| value(k, j, c)).collect();
    JointVector::from_slice("test", &v).unwrap()
}

pub fn wrench(k: u64, c: usize) -> [f64; 6] {
    std::array::from_fn(|i| value(k, i, c))
}

pub struct TickData {
    pub js: JointStatesSample,
    pub jt: JointTorquesSample,
    pub west: WrenchSample,
    pub wtrue: WrenchSample,
    pub ctl: ControllerStateSample,
    pub tf: FramePoses,
}

impl TickData {
    /// The tick with every topic, as the control loop hands it over.
    pub fn as_tick(&self) -> Tick<'_> {
        Tick {
            joint_states: &self.js,
            joint_torques: Some(&self.jt),
            wrench_estimated: Some(&self.west),
            wrench_true: Some(&self.wtrue),
            controller: Some(&self.ctl),
            frames: Some(&self.tf),
        }
    }
}

pub fn tick(k: u64) -> TickData {
    let t_ns = k * DT_NS;
    let mut tf = FramePoses::new(t_ns);
    for i in 0..=LINKS.len() {
        let a = value(k, i, 9);
        let (s, c) = (0.5 * a).sin_cos();
        tf.push(Pose {
            translation: [value(k, i, 10), value(k, i, 11), 0.1 * i as f64],
            rotation_xyzw: [0.0, 0.0, s, c],
        })
        .unwrap();
    }
    TickData {
        js: JointStatesSample {
            t_ns,
            position: jv(k, 0),
            velocity: jv(k, 1),
            effort: jv(k, 2),
        },
        jt: JointTorquesSample {
            t_ns,
            measured: jv(k, 2),
            bias: jv(k, 3),
            interaction: jv(k, 4),
            true_transmitted: jv(k, 5),
            true_external: JointVector::unknown(6),
        },
        west: WrenchSample {
            t_ns,
            wrench_hand: wrench(k, 6),
            sigma_hand: Some([0.05, 0.05, 0.08, 0.004, 0.004, 0.002]),
        },
        wtrue: WrenchSample {
            t_ns,
            wrench_hand: wrench(k, 7),
            sigma_hand: None,
        },
        ctl: ControllerStateSample {
            t_ns,
            velocity_state_hand: wrench(k, 8),
            twist_command_hand: wrench(k, 12),
            joint_velocity_command: jv(k, 13),
            finger_command: (k % 1000) as f64 / 1000.0,
            status: if k < 500 {
                "Approaching".into()
            } else {
                "InContact".into()
            },
            fault: Label::EMPTY,
            manipulability: 0.01 + value(k, 0, 14).abs(),
        },
        tf,
    }
}

/// The live topics of tick `k` (every 10th tick: a 100 Hz loop beside the 1 kHz fixture):
/// the driver's base-frame wrench, and the loop's timing (a latency every 20th tick).
pub fn live(k: u64) -> (BaseWrenchSample, LoopTimingSample) {
    let t_ns = k * DT_NS;
    (
        BaseWrenchSample {
            t_ns,
            wrench_base: std::array::from_fn(|j| value(k, j, 20)),
        },
        LoopTimingSample {
            t_ns,
            period: (k > 0).then_some(0.01 + 1e-4 * value(k, 0, 21)),
            jitter: (k > 0).then_some(1e-4 * value(k, 0, 21).abs()),
            latency: k
                .is_multiple_of(20)
                .then_some(0.002 + 1e-4 * value(k, 1, 21).abs()),
            sample_age: Some(0.001),
            action: Label::new(if k.is_multiple_of(20) { "act" } else { "hold" }),
            phase: Label::new("running"),
        },
    )
}

/// Records tick `k` with every topic; events at ticks 500 (contact) and 900 (closing); the
/// live topics every 10th tick ([`live`]).
pub fn record(rec: &mut Recorder, k: u64) -> Result<(), RecorderError> {
    rec.record_tick(&tick(k).as_tick())?;
    if k.is_multiple_of(10) {
        let (wrench, timing) = live(k);
        rec.record_wrench_filtered(&WrenchSample {
            t_ns: wrench.t_ns,
            wrench_hand: wrench.wrench_base.map(|v| 0.5 * v),
            sigma_hand: None,
        })?;
        rec.record_wrench_driver(&wrench)?;
        rec.record_loop_timing(&timing)?;
    }
    let kind = match k {
        500 => Some(GraspEventKind::Contact),
        900 => Some(GraspEventKind::Closing),
        _ => None,
    };
    if let Some(kind) = kind {
        rec.record_event(&GraspEvent {
            t_ns: k * DT_NS,
            kind,
            detail: Detail::new("from the test fixture"),
        })?;
    }
    Ok(())
}

pub fn temp_path(name: &str) -> std::path::PathBuf {
    // Cargo's scratch directory for tests (under target/): each file is overwritten on the
    // next run instead of piling up in the system's temporary directory. (The examples that
    // share this module have no such directory.)
    let dir = option_env!("CARGO_TARGET_TMPDIR")
        .map_or_else(std::env::temp_dir, std::path::PathBuf::from)
        .join("tg_recorder_tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}.mcap"))
}

/// Writes a complete MCAP file (the mcap crate's default write options) whose JSON channel
/// `/x` carries these messages, message `i` at log time `i`.
pub fn write_json_mcap<W: std::io::Write + std::io::Seek>(out: W, messages: &[Vec<u8>]) {
    let mut w = mcap::WriteOptions::new().create(out).unwrap();
    let s = w.add_schema("x.X", "jsonschema", b"{}").unwrap();
    let c = w
        .add_channel(s, "/x", "json", &std::collections::BTreeMap::new())
        .unwrap();
    for (i, data) in messages.iter().enumerate() {
        let h = mcap::records::MessageHeader {
            channel_id: c,
            sequence: i as u32,
            log_time: i as u64,
            publish_time: i as u64,
        };
        w.write_to_known_channel(&h, data).unwrap();
    }
    w.finish().unwrap();
}
