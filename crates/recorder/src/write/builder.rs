//! Configuring a recording: joints, frames, scene, run information and options, checked before
//! the file is created.

use std::collections::{BTreeMap, HashSet};
use std::fs::File;
use std::path::Path;

use crate::error::RecorderError;
use crate::messages::{SceneEntity, MAX_FRAMES, MAX_JOINTS};

use super::logger::Logger;
use super::options::RecorderOptions;
use super::Recorder;

impl Recorder {
    /// Starts configuring a recording of an arm with these joints (in chain order; at most
    /// [`MAX_JOINTS`]).
    pub fn builder<I, S>(joint_names: I) -> RecorderBuilder
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        RecorderBuilder {
            joint_names: joint_names.into_iter().map(Into::into).collect(),
            hand_frame: "m1n6s200_end_effector".into(),
            base_frame: "m1n6s200_link_base".into(),
            frames: Vec::new(),
            scene: Vec::new(),
            run_info: BTreeMap::new(),
            options: RecorderOptions::default(),
        }
    }
}

/// Configures and creates a [`Recorder`]; see [`Recorder::builder`].
#[derive(Debug, Clone)]
#[must_use = "a builder does nothing until create() is called"]
pub struct RecorderBuilder {
    joint_names: Vec<String>,
    hand_frame: String,
    base_frame: String,
    frames: Vec<(String, String)>,
    scene: Vec<SceneEntity>,
    run_info: BTreeMap<String, String>,
    options: RecorderOptions,
}

impl RecorderBuilder {
    /// The hand frame that wrenches and twists are expressed in (default
    /// `m1n6s200_end_effector`, the Mico's tool frame).
    pub fn hand_frame(mut self, name: impl Into<String>) -> Self {
        self.hand_frame = name.into();
        self
    }

    /// The base frame that `/wrench/driver` is expressed in (default `m1n6s200_link_base`,
    /// the Mico's base).
    pub fn base_frame(mut self, name: impl Into<String>) -> Self {
        self.base_frame = name.into();
        self
    }

    /// Adds a frame to `/tf`: [`FramePoses`](crate::FramePoses) then carries the pose of
    /// `child` relative to `parent`, in the order the frames were added.
    pub fn frame(mut self, parent: impl Into<String>, child: impl Into<String>) -> Self {
        self.frames.push((parent.into(), child.into()));
        self
    }

    /// Adds a scene entity (the table, the object) to `/scene`.
    pub fn scene_entity(mut self, entity: SceneEntity) -> Self {
        self.scene.push(entity);
        self
    }

    /// Adds a key to the `run_info` metadata record. Recommended keys: `program_version`,
    /// `seed`, `calibration_model`, and `param.<name>` for each parameter. `time_base` says
    /// what the timestamps count (default `simulation time, ns`; `wall clock (UNIX), ns` for
    /// the timestamps of a real arm's log), which [`Recording::clock`](crate::Recording::clock)
    /// reads.
    pub fn run_info(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.run_info.insert(key.into(), value.into());
        self
    }

    /// Replaces the options.
    pub fn options(mut self, options: RecorderOptions) -> Self {
        self.options = options;
        self
    }

    /// Creates the file, writes the schemas, channels and `run_info`, and starts the logger
    /// thread.
    ///
    /// # Errors
    /// [`RecorderError::Config`] for an empty or too long joint list, too many frames, duplicate
    /// names or a zero channel capacity; [`RecorderError::Io`] when the file cannot be created;
    /// [`RecorderError::Write`] when the header cannot be written.
    pub fn create(self, path: impl AsRef<Path>) -> Result<Recorder, RecorderError> {
        let path = path.as_ref().to_path_buf();
        self.validate()?;
        let file = File::create(&path).map_err(|source| RecorderError::Io {
            action: "create",
            path: path.clone(),
            source,
        })?;
        let mut run_info = self.run_info;
        run_info
            .entry("recorder_version".into())
            .or_insert_with(|| env!("CARGO_PKG_VERSION").into());
        // A caller replaying a real arm's log sets "wall clock (UNIX), ns" with run_info().
        run_info
            .entry("time_base".into())
            .or_insert_with(|| "simulation time, ns".into());
        run_info.insert("joint_names".into(), self.joint_names.join(","));
        let logger = Logger::new(
            path.clone(),
            file,
            self.joint_names.clone(),
            self.hand_frame,
            self.base_frame,
            self.frames.clone(),
            self.scene,
            run_info,
            &self.options,
        )?;
        let (n_joints, n_frames) = (self.joint_names.len(), self.frames.len());
        Recorder::start(path, logger, n_joints, n_frames, &self.options)
    }

    fn validate(&self) -> Result<(), RecorderError> {
        let config = |message: String| Err(RecorderError::Config { message });
        if self.joint_names.is_empty() || self.joint_names.len() > MAX_JOINTS {
            return config(format!(
                "{} joint names given, need 1 to {MAX_JOINTS}",
                self.joint_names.len()
            ));
        }
        if self.frames.len() > MAX_FRAMES {
            return config(format!(
                "{} frames given, at most {MAX_FRAMES} fit in one /tf message",
                self.frames.len()
            ));
        }
        if self.options.channel_capacity == 0 {
            return config("channel_capacity must be at least 1".into());
        }
        let mut seen = HashSet::new();
        if let Some(dup) = self.joint_names.iter().find(|n| !seen.insert(n.as_str())) {
            return config(format!("joint name '{dup}' given twice"));
        }
        let mut seen = HashSet::new();
        if let Some((_, dup)) = self.frames.iter().find(|(_, c)| !seen.insert(c.as_str())) {
            return config(format!("frame '{dup}' given twice as a child"));
        }
        let mut seen = HashSet::new();
        if let Some(dup) = self.scene.iter().find(|e| !seen.insert(e.id.as_str())) {
            return config(format!("scene entity id '{}' given twice", dup.id));
        }
        Ok(())
    }
}
