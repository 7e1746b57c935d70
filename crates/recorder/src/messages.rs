//! The payloads the control thread hands to the recorder.
//!
//! They are plain `Copy` structs with fixed capacities ([`MAX_JOINTS`], [`MAX_FRAMES`],
//! [`InlineStr`]), so building one and sending it costs no allocation. Names (joints, frames,
//! the hand frame) are given once to the [`RecorderBuilder`](crate::RecorderBuilder) and added by
//! the logger thread.

use crate::error::RecorderError;

/// Largest number of arm joints a recording can hold (the Mico has 6).
pub const MAX_JOINTS: usize = 8;
/// Largest number of frames in one [`FramePoses`] sample (links, hand, fingers, the object).
pub const MAX_FRAMES: usize = 16;

/// Converts simulation time in seconds to the recording's nanosecond timestamps.
///
/// Rounds to the nearest nanosecond so that `k * 0.001` maps exactly to `k * 1_000_000`.
/// Negative and NaN times map to 0, times beyond `u64::MAX` ns (584 years) saturate.
///
/// ```
/// assert_eq!(tg_recorder::secs_to_ns(1.234), 1_234_000_000);
/// assert_eq!(tg_recorder::secs_to_ns(-1.0), 0);
/// ```
pub fn secs_to_ns(t_s: f64) -> u64 {
    // `as` saturates and maps NaN to 0, which is the documented behaviour.
    (t_s * 1e9).round() as u64
}

/// Up to [`MAX_JOINTS`] values, one per arm joint, stored inline.
///
/// ```
/// use tg_recorder::JointVector;
/// let q = JointVector::from_slice("position", &[0.1, 0.2, 0.3]).unwrap();
/// assert_eq!(q.as_slice(), &[0.1, 0.2, 0.3]);
/// assert!(JointVector::from_slice("position", &[0.0; 9]).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointVector {
    len: u8,
    values: [f64; MAX_JOINTS],
}

impl JointVector {
    /// An empty vector.
    pub const EMPTY: Self = Self {
        len: 0,
        values: [0.0; MAX_JOINTS],
    };

    /// Copies `values`.
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] naming `field` when there are more than [`MAX_JOINTS`].
    pub fn from_slice(field: &'static str, values: &[f64]) -> Result<Self, RecorderError> {
        if values.len() > MAX_JOINTS {
            return Err(RecorderError::WrongLength {
                topic: "(payload)",
                field,
                expected: MAX_JOINTS,
                actual: values.len(),
            });
        }
        let mut v = Self::EMPTY;
        v.len = values.len() as u8;
        v.values[..values.len()].copy_from_slice(values);
        Ok(v)
    }

    /// `len` copies of NaN: the value for quantities a real arm does not have (the simulation's
    /// ground truth). They are written as `null`.
    pub fn unknown(len: usize) -> Self {
        let mut v = Self::EMPTY;
        v.len = len.min(MAX_JOINTS) as u8;
        v.values = [f64::NAN; MAX_JOINTS];
        v
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len as usize]
    }

    /// The number of values.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A string of at most `N` bytes stored inline, for status, fault and event texts on the tick
/// path. Longer input is cut at the last character boundary that fits.
///
/// ```
/// use tg_recorder::messages::InlineStr;
/// let s: InlineStr<8> = InlineStr::new("grasped and lifted");
/// assert_eq!(s.as_str(), "grasped ");
/// ```
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct InlineStr<const N: usize> {
    len: u16,
    bytes: [u8; N],
}

impl<const N: usize> InlineStr<N> {
    /// The empty string.
    pub const EMPTY: Self = Self {
        len: 0,
        bytes: [0; N],
    };

    /// Copies `s`, truncated to `N` bytes at a character boundary.
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(N).min(u16::MAX as usize);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut out = Self::EMPTY;
        out.bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        out.len = end as u16;
        out
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only `new` writes the bytes, and it copies whole characters of a `&str`.
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
}

impl<const N: usize> Default for InlineStr<N> {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl<const N: usize> std::fmt::Debug for InlineStr<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<const N: usize> From<&str> for InlineStr<N> {
    fn from(s: &str) -> Self {
        Self::new(s)
    }
}

/// A short label (status, fault reason): up to 64 bytes.
pub type Label = InlineStr<64>;
/// An event detail: up to 160 bytes.
pub type Detail = InlineStr<160>;

/// Joint positions, velocities and measured torques of one tick (`/joint_states`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointStatesSample {
    /// Simulation time (ns).
    pub t_ns: u64,
    /// Joint angles q (rad).
    pub position: JointVector,
    /// Joint velocities qd (rad/s).
    pub velocity: JointVector,
    /// Measured joint torques tau_s (N m), written as the JointState `effort`.
    pub effort: JointVector,
}

impl JointStatesSample {
    /// Builds a sample from slices of equal length.
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] when a slice is longer than [`MAX_JOINTS`] or the lengths
    /// differ.
    pub fn new(t_ns: u64, q: &[f64], qd: &[f64], tau_s: &[f64]) -> Result<Self, RecorderError> {
        check_same_len(
            crate::topics::JOINT_STATES,
            q.len(),
            &[("velocity", qd.len()), ("effort", tau_s.len())],
        )?;
        Ok(Self {
            t_ns,
            position: JointVector::from_slice("position", q)?,
            velocity: JointVector::from_slice("velocity", qd)?,
            effort: JointVector::from_slice("effort", tau_s)?,
        })
    }
}

/// The joint torques of one tick (`/joint_torques`), all in N m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTorquesSample {
    /// Simulation time (ns).
    pub t_ns: u64,
    /// Measured torque tau_s, as the sensors report it.
    pub measured: JointVector,
    /// Motion bias tau_bias predicted by the calibration model.
    pub bias: JointVector,
    /// Interaction torque tau_int = tau_s - tau_bias.
    pub interaction: JointVector,
    /// True transmitted torque (no sensor bias or noise); [`JointVector::unknown`] on a real arm.
    pub true_transmitted: JointVector,
    /// True joint torque J^T F_hand of the contact wrench; [`JointVector::unknown`] on a real arm.
    pub true_external: JointVector,
}

/// A hand-frame wrench `[f; tau]` (N, N m), the reaction on the hand, about the hand origin
/// (`/wrench/estimated` and `/wrench/true`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchSample {
    /// Simulation time (ns).
    pub t_ns: u64,
    /// `[f_x, f_y, f_z, tau_x, tau_y, tau_z]` in the hand frame.
    pub wrench_hand: [f64; 6],
    /// Per-axis standard deviation of an estimate, same layout; `None` for ground truth.
    pub sigma_hand: Option<[f64; 6]>,
}

/// A wrench `[f; tau]` (N, N m) in the base frame, as a live arm's driver estimates it
/// (`/wrench/driver`): the driver's own convention and model, recorded beside the estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseWrenchSample {
    /// Time (ns), on the recording's time base.
    pub t_ns: u64,
    /// `[f_x, f_y, f_z, tau_x, tau_y, tau_z]` in the base frame.
    pub wrench_base: [f64; 6],
}

/// One tick of a live loop (`/loop/timing`), s; `None` where the tick has no such figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopTimingSample {
    /// Time of the tick (ns), on the recording's time base.
    pub t_ns: u64,
    /// Since the previous tick.
    pub period: Option<f64>,
    /// |period - nominal period|.
    pub jitter: Option<f64>,
    /// From the stamp of the sample the tick acted on to its command leaving.
    pub latency: Option<f64>,
    /// From the newest sample's stamp to the tick.
    pub sample_age: Option<f64>,
    /// What the tick did: `act`, `hold` or `zero`.
    pub action: Label,
    /// The loop's phase after the tick: `waiting`, `checking`, `running`, `fault`, `stopped`.
    pub phase: Label,
}

/// The controller's state and commands of one tick (`/controller`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerStateSample {
    /// Simulation time (ns).
    pub t_ns: u64,
    /// The velocity-dynamics state `[v; omega]` (eqs. 11-12) in the hand frame (m/s, rad/s).
    pub velocity_state_hand: [f64; 6],
    /// The commanded hand twist `[v; omega]` in the hand frame (m/s, rad/s).
    pub twist_command_hand: [f64; 6],
    /// The joint velocity command (rad/s).
    pub joint_velocity_command: JointVector,
    /// The finger closure target in [0, 1].
    pub finger_command: f64,
    /// The grasp status, e.g. `"Approaching"`.
    pub status: Label,
    /// The failure or fault reason; empty when there is none.
    pub fault: Label,
    /// Manipulability sqrt(det(J J^T)).
    pub manipulability: f64,
}

/// What a [`GraspEvent`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum GraspEventKind {
    /// First contact detected.
    Contact,
    /// The fingers start closing.
    Closing,
    /// The object is held.
    Grasped,
    /// Lifting started.
    Lifting,
    /// The object is lifted and held.
    Lifted,
    /// The object was let go.
    Released,
    /// The grasp failed (the detail says why).
    Failed,
    /// A safety fault stopped the controller.
    Fault,
    /// Anything else worth a marker.
    Info,
}

impl GraspEventKind {
    /// The lowercase name written to the recording (`"contact"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Contact => "contact",
            Self::Closing => "closing",
            Self::Grasped => "grasped",
            Self::Lifting => "lifting",
            Self::Lifted => "lifted",
            Self::Released => "released",
            Self::Failed => "failed",
            Self::Fault => "fault",
            Self::Info => "info",
        }
    }
}

/// A discrete grasp event (`/events`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspEvent {
    /// Simulation time (ns).
    pub t_ns: u64,
    /// What happened.
    pub kind: GraspEventKind,
    /// Free text, e.g. a failure reason.
    pub detail: Detail,
}

/// A rigid transform: translation (m) and unit quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Translation (m).
    pub translation: [f64; 3],
    /// Rotation as a unit quaternion `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        translation: [0.0; 3],
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };

    /// A pure translation.
    pub fn from_translation(translation: [f64; 3]) -> Self {
        Self {
            translation,
            rotation_xyzw: Self::IDENTITY.rotation_xyzw,
        }
    }
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// The poses of the configured frames at one tick (`/tf`), each relative to its configured
/// parent, in the order of [`RecorderBuilder::frame`](crate::RecorderBuilder::frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePoses {
    /// Simulation time (ns).
    pub t_ns: u64,
    len: u8,
    poses: [Pose; MAX_FRAMES],
}

impl FramePoses {
    /// An empty set of poses at `t_ns`.
    pub fn new(t_ns: u64) -> Self {
        Self {
            t_ns,
            len: 0,
            poses: [Pose::IDENTITY; MAX_FRAMES],
        }
    }

    /// Builds the set from a slice.
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] when there are more than [`MAX_FRAMES`] poses.
    pub fn from_slice(t_ns: u64, poses: &[Pose]) -> Result<Self, RecorderError> {
        let mut out = Self::new(t_ns);
        for p in poses {
            out.push(*p)?;
        }
        Ok(out)
    }

    /// Appends the pose of the next configured frame.
    ///
    /// # Errors
    /// [`RecorderError::WrongLength`] when the set already holds [`MAX_FRAMES`] poses.
    pub fn push(&mut self, pose: Pose) -> Result<(), RecorderError> {
        if self.len() == MAX_FRAMES {
            return Err(RecorderError::WrongLength {
                topic: crate::topics::TF,
                field: "transforms",
                expected: MAX_FRAMES,
                actual: MAX_FRAMES + 1,
            });
        }
        self.poses[self.len()] = pose;
        self.len += 1;
        Ok(())
    }

    /// The poses.
    pub fn as_slice(&self) -> &[Pose] {
        &self.poses[..self.len as usize]
    }

    /// The number of poses.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether there are no poses.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A primitive shape of a [`SceneEntity`], placed by `pose` in the entity's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A box with edge lengths `size` (m).
    Cube {
        /// Pose of the centre.
        pose: Pose,
        /// Edge lengths along x, y, z (m).
        size: [f64; 3],
        /// RGBA in [0, 1].
        color: [f64; 4],
    },
    /// An ellipsoid with diameters `size` (m).
    Sphere {
        /// Pose of the centre.
        pose: Pose,
        /// Diameters along x, y, z (m).
        size: [f64; 3],
        /// RGBA in [0, 1].
        color: [f64; 4],
    },
    /// A cylinder along the local z axis: `size` = (x diameter, y diameter, height).
    Cylinder {
        /// Pose of the centre.
        pose: Pose,
        /// Bounding box (m).
        size: [f64; 3],
        /// RGBA in [0, 1].
        color: [f64; 4],
    },
}

impl Shape {
    /// A box of the given edge lengths centred at `pose`.
    pub fn cube(pose: Pose, size: [f64; 3], color: [f64; 4]) -> Self {
        Self::Cube { pose, size, color }
    }
    /// A sphere of the given radius centred at `pose`.
    pub fn sphere(pose: Pose, radius: f64, color: [f64; 4]) -> Self {
        Self::Sphere {
            pose,
            size: [2.0 * radius; 3],
            color,
        }
    }
    /// A cylinder of the given radius and height along the local z axis, centred at `pose`.
    pub fn cylinder(pose: Pose, radius: f64, height: f64, color: [f64; 4]) -> Self {
        Self::Cylinder {
            pose,
            size: [2.0 * radius, 2.0 * radius, height],
            color,
        }
    }
}

/// A scene object (`/scene`): the table, the object to grasp. Written by the logger thread at
/// the start and re-published periodically so that seeking in Foxglove shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneEntity {
    /// Unique id on the topic, e.g. `"table"`.
    pub id: String,
    /// The frame the shapes are given in, e.g. the base frame, or the object's frame
    /// from [`FramePoses`] so that the entity follows it.
    pub frame_id: String,
    /// Whether the entity follows `frame_id` as it moves (true for the object).
    pub frame_locked: bool,
    /// The shapes.
    pub shapes: Vec<Shape>,
}

/// Checks that every `(field, len)` has length `expected`.
pub(crate) fn check_same_len(
    topic: &'static str,
    expected: usize,
    fields: &[(&'static str, usize)],
) -> Result<(), RecorderError> {
    for &(field, actual) in fields {
        if actual != expected {
            return Err(RecorderError::WrongLength {
                topic,
                field,
                expected,
                actual,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_str_cuts_at_char_boundary() {
        let s: InlineStr<4> = InlineStr::new("aé€");
        // 'a' (1) + 'é' (2) = 3 bytes; '€' (3 bytes) does not fit.
        assert_eq!(s.as_str(), "aé");
        assert_eq!(InlineStr::<4>::new("").as_str(), "");
    }

    #[test]
    fn secs_to_ns_is_exact_on_ticks() {
        for k in [0u64, 1, 999, 123_456, 86_400_000] {
            assert_eq!(secs_to_ns(k as f64 * 0.001), k * 1_000_000);
        }
        assert_eq!(secs_to_ns(f64::NAN), 0);
    }

    #[test]
    fn joint_sample_rejects_mismatched_lengths() {
        let e = JointStatesSample::new(0, &[0.0; 6], &[0.0; 5], &[0.0; 6]).unwrap_err();
        assert!(matches!(
            e,
            RecorderError::WrongLength {
                field: "velocity",
                expected: 6,
                actual: 5,
                ..
            }
        ));
        assert!(JointStatesSample::new(0, &[0.0; 9], &[0.0; 9], &[0.0; 9]).is_err());
    }

    #[test]
    fn frame_poses_capacity() {
        let mut p = FramePoses::new(0);
        for _ in 0..MAX_FRAMES {
            p.push(Pose::IDENTITY).unwrap();
        }
        assert!(p.push(Pose::IDENTITY).is_err());
        assert_eq!(p.len(), MAX_FRAMES);
    }
}
