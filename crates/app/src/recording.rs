//! One grasp episode into an MCAP recording: joint states and torques, the estimated and the
//! true hand wrench, the controller's state, link frames, the scene, and grasp events; a live
//! session's recording ([`LiveRecording`]) with the same recorder, without truth or scene, plus
//! the filtered estimate, the driver's own wrench and the loop's timing.

use std::path::Path;

use nalgebra::{Isometry3, UnitQuaternion};
use tg_controller::{Command, ControllerParams, ControllerState};
use tg_kinematics::Shape as KinShape;
use tg_kinematics::{KinematicsError, Robot, Workspace};
use tg_plant::{Flow, Observer, SensorSample, Tick as LoopTick};
use tg_recorder::{
    secs_to_ns, BaseWrenchSample, ControllerStateSample, FramePoses, GraspEvent, GraspEventKind,
    JointStatesSample, JointTorquesSample, JointVector, LoopTimingSample, Pose, Recorder,
    RecorderError, RecordingStats, SceneEntity, Shape, Tick, WrenchSample,
};
use tg_sim::{EpisodeReport, GroundTruth, ObjectSpec, SimConfig, SimTruth};

/// Name of the simulated object's frame on `/tf`.
pub const OBJECT_FRAME: &str = "object";

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// Creating, writing or finishing the file.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    /// The link frames of a tick (forward kinematics of the measured joint angles).
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

/// The run a recording holds: its scene, and the settings written into its metadata.
#[derive(Debug, Clone, Copy)]
pub struct RecordedRun<'a> {
    /// The object scene (drawn as the simulation collides with it).
    pub object: &'a ObjectSpec,
    /// Seed of the start pose and the sensor noise.
    pub seed: u64,
    /// Simulation settings.
    pub sim: &'a SimConfig,
    /// Controller parameters.
    pub params: &'a ControllerParams,
}

/// Feeds an episode into a [`Recorder`]; allocation-free per tick.
#[derive(Debug)]
pub struct RunRecorder {
    recorder: Recorder,
    robot: Robot,
    ws: Workspace,
    /// Whether `/tf` carries the simulated object's frame.
    with_object: bool,
    last_status: &'static str,
}

/// What the timestamps of a live recording count: the loop's time, the joint states' stamps
/// less the first one (`t0_stamp` in the `results` metadata).
pub const LIVE_TIME_BASE: &str = "live: joint-state stamp less the first stamp (t0_stamp), ns";

fn pose(iso: &Isometry3<f64>) -> Pose {
    let q: &UnitQuaternion<f64> = &iso.rotation;
    Pose {
        translation: iso.translation.vector.into(),
        rotation_xyzw: [q.i, q.j, q.k, q.w],
    }
}

impl RunRecorder {
    /// Creates the recording with the scene of `run`, its settings and `run_info` as metadata.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(
        path: &Path,
        run: &RecordedRun<'_>,
        run_info: &[(String, String)],
    ) -> Result<Self, RecordingError> {
        let robot = Robot::mico();
        let base = robot.base_link().to_string();
        let mut builder = Self::arm_builder(&robot)
            .frame(base.as_str(), OBJECT_FRAME)
            .scene_entity(SceneEntity {
                id: "table".into(),
                frame_id: base.clone(),
                frame_locked: false,
                shapes: vec![Shape::cube(
                    Pose::from_translation([0.3, 0.0, tg_sim::scene::TABLE_TOP - 0.01]),
                    [1.2, 1.2, 0.02],
                    [0.55, 0.45, 0.35, 1.0],
                )],
            });
        let object = run.object;
        let color = [0.8, 0.1, 0.1, 1.0];
        // The same primitives the simulation collides with.
        let shapes = tg_sim::object_parts(&object.shape)
            .iter()
            .filter_map(|(at, part)| {
                let p = pose(at);
                match *part {
                    KinShape::Box { size } => Some(Shape::cube(p, size.into(), color)),
                    KinShape::Cylinder { radius, length } => {
                        Some(Shape::cylinder(p, radius, length, color))
                    }
                    KinShape::Sphere { radius } => Some(Shape::sphere(p, radius, color)),
                    _ => None,
                }
            })
            .collect();
        builder = builder.scene_entity(SceneEntity {
            id: object.name.clone(),
            frame_id: OBJECT_FRAME.into(),
            frame_locked: true,
            shapes,
        });
        builder = builder
            .run_info("seed", run.seed.to_string())
            .run_info("object", object.name.clone())
            .run_info("object_file", object.source.clone())
            .run_info("control_rate_hz", run.sim.control_rate_hz.to_string())
            .run_info("controller_params", run.params.to_toml_string())
            .run_info("sim_config", format!("{:?}", run.sim));
        Self::start(builder, path, robot, true, run_info)
    }

    /// Creates the recording of a live arm (`robot`, driven by a controller with `params` at
    /// `rate_hz`): the same topics without truth (`/wrench/true` stays empty, the true torques
    /// unknown) and without a scene (a real arm's surroundings are unknown); the hand's pose
    /// on `/tf` from the measured joint angles.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create_live(
        path: &Path,
        robot: &Robot,
        params: &ControllerParams,
        rate_hz: f64,
        run_info: &[(String, String)],
    ) -> Result<Self, RecordingError> {
        let builder = Self::arm_builder(robot)
            .run_info("control_rate_hz", rate_hz.to_string())
            .run_info("controller_params", params.to_toml_string())
            .run_info("time_base", LIVE_TIME_BASE);
        Self::start(builder, path, robot.clone(), false, run_info)
    }

    /// A builder for `robot`'s joints, its link frames and its hand on `/tf`, and the
    /// program's identity.
    fn arm_builder(robot: &Robot) -> tg_recorder::RecorderBuilder {
        let names: Vec<String> = robot.joints().iter().map(|j| j.name.clone()).collect();
        let base = robot.base_link().to_string();
        let mut builder = Recorder::builder(names.iter().map(String::as_str))
            .hand_frame(robot.tip_link())
            .base_frame(robot.base_link());
        for j in robot.joints() {
            builder = builder.frame(base.as_str(), j.child_link.as_str());
        }
        builder
            .frame(base.as_str(), robot.tip_link())
            .run_info("program", "tactile-grasp")
            .run_info("program_version", crate::VERSION)
    }

    fn start(
        mut builder: tg_recorder::RecorderBuilder,
        path: &Path,
        robot: Robot,
        with_object: bool,
        run_info: &[(String, String)],
    ) -> Result<Self, RecordingError> {
        for (k, v) in run_info {
            builder = builder.run_info(k.clone(), v.clone());
        }
        let ws = robot.workspace();
        Ok(RunRecorder {
            recorder: builder.create(path)?,
            robot,
            ws,
            with_object,
            last_status: "approaching",
        })
    }

    /// Records one control tick: the sample the controller acted on, the truth at it (none on
    /// a live arm), the controller's state after it and its command.
    ///
    /// # Errors
    /// The recorder's logger stopped.
    pub fn record(
        &mut self,
        sample: &SensorSample<'_>,
        truth: Option<&GroundTruth>,
        state: &ControllerState,
        command: &Command,
    ) -> Result<(), RecordingError> {
        let unknown = JointVector::unknown(sample.q.len());
        let t_ns = secs_to_ns(sample.t);
        let joint_states = JointStatesSample::new(t_ns, sample.q, sample.qd, sample.tau_s)?;
        let torques = JointTorquesSample {
            t_ns,
            measured: JointVector::from_slice("measured", sample.tau_s)?,
            bias: JointVector::from_slice("bias", &state.tau_bias)?,
            interaction: JointVector::from_slice("interaction", &state.tau_int)?,
            true_transmitted: match truth {
                Some(truth) => JointVector::from_slice("true_transmitted", &truth.tau_true)?,
                None => unknown,
            },
            true_external: match truth {
                Some(truth) => JointVector::from_slice("true_external", &truth.tau_ext)?,
                None => unknown,
            },
        };
        let wrench_estimated = WrenchSample {
            t_ns,
            wrench_hand: state.wrench.hand.into(),
            sigma_hand: Some(state.wrench.sigma_hand.into()),
        };
        let wrench_true = truth.map(|truth| WrenchSample {
            t_ns,
            wrench_hand: truth.contact_wrench_hand.into(),
            sigma_hand: None,
        });
        let fault = match state.status {
            tg_controller::GraspStatus::Fault { .. }
            | tg_controller::GraspStatus::Failed { .. } => state.status.to_string(),
            _ => String::new(),
        };
        let controller = ControllerStateSample {
            t_ns,
            velocity_state_hand: state.velocity_hand.into(),
            twist_command_hand: state.twist_hand.into(),
            joint_velocity_command: JointVector::from_slice(
                "joint_velocity_command",
                &command.joint_velocity,
            )?,
            finger_command: command.finger,
            status: state.status.name().into(),
            fault: fault.as_str().into(),
            manipulability: state.wrench.conditioning.manipulability,
        };
        // Link frames from the measured joint angles; the hand and the object from the truth
        // where there is one.
        let mut frames = FramePoses::new(t_ns);
        let joint_frames = self.robot.joint_frames(sample.q, &mut self.ws)?;
        for frame in joint_frames.iter() {
            frames.push(pose(&frame))?;
        }
        let hand = joint_frames.hand();
        frames.push(pose(truth.map_or(&hand, |t| &t.hand_pose)))?;
        if self.with_object {
            let object = truth.and_then(|t| t.object_pose.as_ref());
            frames.push(object.map_or(Pose::IDENTITY, pose))?;
        }
        if !self.with_object {
            // Live recordings carry what the grade reads of the estimate (`grade_live`).
            self.recorder.record_wrench_filtered(&WrenchSample {
                t_ns,
                wrench_hand: state.wrench.hand_filtered.into(),
                sigma_hand: None,
            })?;
        }
        self.recorder.record_tick(&Tick {
            joint_states: &joint_states,
            joint_torques: Some(&torques),
            wrench_estimated: Some(&wrench_estimated),
            wrench_true: wrench_true.as_ref(),
            controller: Some(&controller),
            frames: Some(&frames),
        })?;
        let status = state.status.name();
        if status != self.last_status {
            for kind in transition_events(self.last_status, status) {
                self.recorder.record_event(&GraspEvent {
                    t_ns,
                    kind,
                    detail: state.status.to_string().as_str().into(),
                })?;
            }
            self.last_status = status;
        }
        Ok(())
    }

    /// Records the simulation's verdict as a final event and metadata record.
    ///
    /// # Errors
    /// The recorder's logger stopped.
    pub fn event_final(
        &mut self,
        report: &EpisodeReport,
        final_status: &str,
    ) -> Result<(), RecordingError> {
        let m = &report.metrics;
        let t_ns = secs_to_ns(m.duration);
        let detail = format!(
            "success={} contact={:?} grasp={:?} controller={final_status}",
            m.success, m.time_to_first_contact, m.time_to_grasp
        );
        self.recorder.record_event(&GraspEvent {
            t_ns,
            kind: GraspEventKind::Info,
            detail: detail.as_str().into(),
        })?;
        let mut meta = std::collections::BTreeMap::new();
        meta.insert("success".to_string(), m.success.to_string());
        // "none" rather than Rust's `None` / `Some(1.2)`: inspect shows these to people.
        let secs = |t: Option<f64>| t.map_or_else(|| "none".to_string(), |t| t.to_string());
        meta.insert(
            "time_to_first_contact_s".to_string(),
            secs(m.time_to_first_contact),
        );
        meta.insert("time_to_grasp_s".to_string(), secs(m.time_to_grasp));
        meta.insert("max_lift_m".to_string(), m.max_lift.to_string());
        meta.insert(
            "final_controller_status".to_string(),
            final_status.to_string(),
        );
        self.recorder.add_metadata("results", meta)?;
        Ok(())
    }

    /// Finishes the file.
    ///
    /// # Errors
    /// Writing the summary failed.
    pub fn finish(self) -> Result<RecordingStats, RecordingError> {
        Ok(self.recorder.finish()?)
    }
}

/// A [`RunRecorder`] as an observer of the control loop: every tick with its truth recorded.
/// A failed write ends the recording, not the run; the error is kept for [`Recording::finish`].
#[derive(Debug)]
pub struct Recording {
    /// The recorder until a tick fails, then that tick's error.
    recorder: Result<RunRecorder, RecordingError>,
}

impl Recording {
    /// Records into `recorder`.
    pub fn new(recorder: RunRecorder) -> Self {
        Recording {
            recorder: Ok(recorder),
        }
    }

    /// The recorder, for the final event and [`RunRecorder::finish`].
    ///
    /// # Errors
    /// The first error of a tick's recording.
    pub fn finish(self) -> Result<RunRecorder, RecordingError> {
        self.recorder
    }
}

impl Observer<ControllerState, SimTruth> for Recording {
    fn observe(&mut self, tick: &LoopTick<'_, ControllerState, SimTruth>) -> Flow {
        if let (Ok(rec), Some(truth)) = (self.recorder.as_mut(), tick.truth) {
            if let Err(e) = rec.record(
                &tick.sample,
                Some(&truth.at_sample),
                tick.state,
                tick.command,
            ) {
                // Keep the episode running; the error is reported at the end.
                self.recorder = Err(e);
            }
        }
        Flow::Continue
    }
}

/// The events a status change means (first contact may come together with closing).
pub(crate) fn transition_events(from: &str, to: &str) -> impl Iterator<Item = GraspEventKind> {
    let contact = (from == "approaching" && to != "approaching" && to != "fault")
        .then_some(GraspEventKind::Contact);
    let kind = match to {
        "closing" => Some(GraspEventKind::Closing),
        "grasped" => Some(GraspEventKind::Grasped),
        "lifting" => Some(GraspEventKind::Lifting),
        "lifted" => Some(GraspEventKind::Lifted),
        "failed" => Some(GraspEventKind::Failed),
        "fault" => Some(GraspEventKind::Fault),
        "retreating" => Some(GraspEventKind::Info),
        _ => None,
    };
    contact.into_iter().chain(kind)
}

/// The recording of a live session ([`crate::live::LiveSession`]): [`RunRecorder`] without
/// truth, plus the driver's own wrench (`/wrench/driver`), each tick's timing
/// (`/loop/timing`), and the faults and stops as events. A failed write ends the recording,
/// not the session; the error is reported by [`LiveRecording::finish`].
#[derive(Debug)]
pub struct LiveRecording {
    recorder: Result<RunRecorder, RecordingError>,
}

impl LiveRecording {
    /// Creates the recording of `controller` on an arm read as `config` says.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create<B: tg_calibration::BiasModel>(
        path: &Path,
        controller: &tg_controller::TactileController<B>,
        config: &tg_live::LiveConfig,
        run_info: &[(String, String)],
    ) -> Result<Self, RecordingError> {
        let mut info = vec![
            ("live.joint_names".to_string(), config.joint_names.join(",")),
            (
                "live.finger_joints".to_string(),
                config.finger_joints.join(","),
            ),
            (
                "live.watchdog_periods".to_string(),
                config.watchdog_periods.to_string(),
            ),
            (
                "live.effort_check_time".to_string(),
                config.effort_check_time.to_string(),
            ),
        ];
        info.extend_from_slice(run_info);
        Ok(LiveRecording {
            recorder: Ok(RunRecorder::create_live(
                path,
                controller.robot(),
                controller.params(),
                controller.rate_hz(),
                &info,
            )?),
        })
    }

    /// Runs `write` on the recorder unless an earlier write failed; keeps its error.
    fn with(&mut self, write: impl FnOnce(&mut RunRecorder) -> Result<(), RecordingError>) {
        if let Ok(rec) = self.recorder.as_mut() {
            if let Err(e) = write(rec) {
                self.recorder = Err(e);
            }
        }
    }

    /// Records an acting tick.
    pub fn tick(&mut self, sample: &SensorSample<'_>, state: &ControllerState, command: &Command) {
        self.with(|rec| rec.record(sample, None, state, command));
    }

    /// Records an event at the loop's time `t`, s.
    pub fn event(&mut self, t: f64, kind: GraspEventKind, detail: &str) {
        self.with(|rec| {
            Ok(rec.recorder.record_event(&GraspEvent {
                t_ns: secs_to_ns(t),
                kind,
                detail: detail.into(),
            })?)
        });
    }

    /// Records the driver's tool wrench (base frame) at the loop's time `t`, s.
    pub fn driver_wrench(&mut self, t: f64, wrench_base: [f64; 6]) {
        self.with(|rec| {
            Ok(rec.recorder.record_wrench_driver(&BaseWrenchSample {
                t_ns: secs_to_ns(t),
                wrench_base,
            })?)
        });
    }

    /// Records a tick's timing at the loop's time `t`, s, with the loop's `phase` after it.
    pub fn timing(&mut self, t: f64, timing: &tg_live::TickTiming, phase: tg_live::Phase) {
        self.with(|rec| {
            Ok(rec.recorder.record_loop_timing(&LoopTimingSample {
                t_ns: secs_to_ns(t),
                period: timing.period,
                jitter: timing.jitter,
                latency: timing.latency,
                sample_age: timing.sample_age,
                action: timing.plan.as_str().into(),
                phase: phase.as_str().into(),
            })?)
        });
    }

    /// Writes the summary's figures as the `results` metadata and finishes the file.
    ///
    /// # Errors
    /// The first failed write, or finishing the file.
    pub fn finish(
        self,
        summary: &crate::live::LiveSummary,
    ) -> Result<tg_recorder::RecordingStats, RecordingError> {
        let mut rec = self.recorder?;
        let mut meta = std::collections::BTreeMap::new();
        let text = |v: Option<f64>| v.map_or_else(|| "none".to_string(), |v| v.to_string());
        meta.insert(
            "final_controller_status".to_string(),
            summary.grasp.final_status.clone(),
        );
        meta.insert("t0_stamp".to_string(), text(summary.clock.t0_stamp));
        meta.insert(
            "fault".to_string(),
            summary.fault.clone().unwrap_or_else(|| "none".into()),
        );
        meta.insert(
            "stopped".to_string(),
            summary.stopped.clone().unwrap_or_else(|| "none".into()),
        );
        meta.insert("ticks".to_string(), summary.loop_.ticks.to_string());
        rec.recorder.add_metadata("results", meta)?;
        rec.finish()
    }
}
