//! Free-motion samples from a recording, for the calibration trainer.

use std::path::Path;

use crate::error::RecorderError;
use crate::topics;

use super::columns::Columns;
use super::recording::Recording;
use super::{read_recording_with, ReadOptions};

/// Free-motion samples from a recording, in the row-major layout the calibration trainer eats.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeMotionColumns {
    /// Joint names, in chain order.
    pub joint_names: Vec<String>,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Joint angles (rad), `t.len() x dof` row-major.
    pub q: Vec<f64>,
    /// Joint velocities (rad/s), row-major.
    pub qd: Vec<f64>,
    /// Measured joint torques tau_s (N m), row-major.
    pub tau: Vec<f64>,
    /// Samples left out because a value was missing or not finite.
    pub skipped: usize,
}

impl FreeMotionColumns {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Reads the free-motion samples of a recording, decoding only `/joint_states` and
    /// `/joint_torques`: on a long run that is about half the memory of
    /// [`read_recording`](super::read_recording) + [`from_recording`](Self::from_recording), which decodes every topic.
    ///
    /// # Errors
    /// As [`read_recording`](super::read_recording) and [`from_recording`](Self::from_recording).
    pub fn read(path: impl AsRef<Path>) -> Result<Self, RecorderError> {
        let options = ReadOptions {
            decode: true,
            topics: Some(vec![
                topics::JOINT_STATES.to_string(),
                topics::JOINT_TORQUES.to_string(),
            ]),
        };
        Self::from_recording(&read_recording_with(path, &options)?)
    }

    /// Takes q, qd from `/joint_states` and the measured torque from its `effort`, or from
    /// `/joint_torques` `measured` when the joint states carry no effort. Only samples whose
    /// values are all finite are kept (see [`skipped`](Self::skipped)).
    ///
    /// # Errors
    /// [`RecorderError::MissingTopic`] without `/joint_states`; [`RecorderError::BadTopic`]
    /// naming the field when positions or velocities are missing, no torque is available, or the
    /// two topics' times differ.
    ///
    /// ```
    /// use tg_recorder::*;
    /// let path = std::env::temp_dir().join(format!("tg_recorder_fm_{}.mcap", std::process::id()));
    /// let mut rec = Recorder::builder(["j1", "j2"]).create(&path)?;
    /// for k in 0..3u64 {
    ///     let q = [0.1 * k as f64, 0.2];
    ///     rec.record_joint_states(&JointStatesSample::new(k * 1_000_000, &q, &[0.5, -0.5], &[1.0, 2.0])?)?;
    /// }
    /// rec.finish()?;
    /// let only_joints = ReadOptions { decode: true, topics: Some(vec![topics::JOINT_STATES.into()]) };
    /// let data = FreeMotionColumns::from_recording(&read_recording_with(&path, &only_joints)?)?;
    /// assert_eq!((data.dof(), data.len()), (2, 3));
    /// assert_eq!(&data.q[2..4], &[0.1, 0.2]); // row 1, row-major
    /// assert_eq!(data.t[2], 0.002);
    /// # std::fs::remove_file(&path).ok();
    /// # Ok::<(), RecorderError>(())
    /// ```
    pub fn from_recording(rec: &Recording) -> Result<Self, RecorderError> {
        let js = rec.require(topics::JOINT_STATES)?;
        let bad = |topic: &str, message: String| RecorderError::BadTopic {
            path: rec.path.clone(),
            topic: topic.to_string(),
            message,
        };
        let c = &js.columns;
        if !js.info.decoded {
            return Err(bad(
                topics::JOINT_STATES,
                "messages were not decoded".into(),
            ));
        }
        let mut names = Vec::new();
        while let Some(col) = c.text(&format!("joints[{}].name", names.len())) {
            names.push(col.first().cloned().unwrap_or_default());
        }
        if names.is_empty() {
            return Err(bad(topics::JOINT_STATES, "no joints[].name field".into()));
        }
        // Borrowed, not copied: each column of a long run is megabytes.
        fn column(
            cols: &Columns,
            field: String,
            missing: impl FnOnce(String) -> RecorderError,
        ) -> Result<&[f64], RecorderError> {
            cols.get(&field)
                .ok_or_else(|| missing(format!("missing field {field}")))
        }
        let js_missing = |m| bad(topics::JOINT_STATES, m);
        let jt_missing = |m| bad(topics::JOINT_TORQUES, m);
        let mut q = Vec::new();
        let mut qd = Vec::new();
        let mut tau = Vec::new();
        let effort_present = (0..names.len()).all(|i| {
            c.get(&format!("joints[{i}].effort"))
                .is_some_and(|col| col.iter().any(|v| v.is_finite()))
        });
        let torques = if effort_present {
            None
        } else {
            let jt = rec.topic(topics::JOINT_TORQUES).ok_or_else(|| {
                bad(
                    topics::JOINT_STATES,
                    format!(
                        "no joints[].effort field and no {} topic",
                        topics::JOINT_TORQUES
                    ),
                )
            })?;
            if jt.columns.t_ns() != c.t_ns() {
                return Err(bad(
                    topics::JOINT_TORQUES,
                    format!(
                        "times differ from {} ({} vs {} messages)",
                        topics::JOINT_STATES,
                        jt.columns.len(),
                        c.len()
                    ),
                ));
            }
            Some(&jt.columns)
        };
        for i in 0..names.len() {
            q.push(column(c, format!("joints[{i}].position"), js_missing)?);
            qd.push(column(c, format!("joints[{i}].velocity"), js_missing)?);
            tau.push(match torques {
                None => column(c, format!("joints[{i}].effort"), js_missing)?,
                Some(jt) => column(jt, format!("measured[{i}]"), jt_missing)?,
            });
        }
        let dof = names.len();
        let mut out = Self {
            joint_names: names,
            t: Vec::with_capacity(c.len()),
            q: Vec::with_capacity(c.len() * dof),
            qd: Vec::with_capacity(c.len() * dof),
            tau: Vec::with_capacity(c.len() * dof),
            skipped: 0,
        };
        for (row, &t) in c.t_ns().iter().enumerate() {
            let finite = (0..dof).all(|j| {
                q[j][row].is_finite() && qd[j][row].is_finite() && tau[j][row].is_finite()
            });
            if !finite {
                out.skipped += 1;
                continue;
            }
            out.t.push(t as f64 * 1e-9);
            for j in 0..dof {
                out.q.push(q[j][row]);
                out.qd.push(qd[j][row]);
                out.tau.push(tau[j][row]);
            }
        }
        Ok(out)
    }
}
