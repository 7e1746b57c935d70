//! The controller's dynamic state as bytes ([`TactileController::snapshot`],
//! [`TactileController::restore`]): what a pickled controller carries instead of the samples
//! since its reset, so that its size is constant however long the controller ran.
//!
//! One routine per part of the controller ([`StateIo`] visits each field once) both writes and
//! reads the state, so the two directions cannot disagree. The format: the 8-byte magic
//! [`MAGIC`], the version as a little-endian u32, the number of joints as a little-endian u32,
//! then the fields as little-endian float64 words (counts, flags and tags too: all are exact
//! below 2^53). The configuration (robot, bias model, parameters, rate) is not in it: the
//! restoring controller is built from the same configuration first.
//!
//! [`TactileController::snapshot`]: crate::TactileController::snapshot
//! [`TactileController::restore`]: crate::TactileController::restore

use tg_kinematics::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use tg_kinematics::nalgebra::{Matrix6xX, Vector6};
use tg_kinematics::Conditioning;

use crate::error::{ControllerError, FailureReason, FaultReason};
use crate::estimator::WrenchReading;
use crate::mapping::MappingReport;
use crate::GraspStatus;

/// The first bytes of every snapshot.
pub const MAGIC: &[u8; 8] = b"tgctrlst";

/// The version this build writes and the only one it reads: bump it whenever a field is added,
/// removed or reordered, so that an old snapshot is refused instead of misread.
pub const VERSION: u32 = 1;

/// Bytes before the first word: magic, version, number of joints.
const HEADER: usize = 16;

/// The argument names a [`FaultReason`] may carry (`&'static str`), by index in a snapshot. A
/// name outside the list (none is today) is restored as "input".
const FAULT_ARGUMENTS: [&str; 15] = [
    "input",
    "t",
    "q",
    "qd",
    "tau_s",
    "finger_closure",
    "command.joint_velocity",
    "tau_bias",
    "tau_std",
    "residual_std",
    "tau",
    "tau_sigma",
    "workspace",
    "out",
    "wrench",
];

/// Writes every visited field into a word list, or reads every visited field from one.
#[derive(Debug)]
pub(crate) struct StateIo<'a> {
    mode: Mode<'a>,
    /// The first problem found while reading (a word out of its domain, too few words).
    problem: Option<String>,
}

#[derive(Debug)]
enum Mode<'a> {
    Write(Vec<f64>),
    Read { words: &'a [f64], at: usize },
}

impl<'a> StateIo<'a> {
    fn writer() -> Self {
        StateIo {
            mode: Mode::Write(Vec::new()),
            problem: None,
        }
    }

    fn reader(words: &'a [f64]) -> Self {
        StateIo {
            mode: Mode::Read { words, at: 0 },
            problem: None,
        }
    }

    /// Whether fields are being read (restored) rather than written.
    pub(crate) fn reading(&self) -> bool {
        matches!(self.mode, Mode::Read { .. })
    }

    /// One word: written from `x`, or read into it.
    pub(crate) fn word(&mut self, x: &mut f64) {
        match &mut self.mode {
            Mode::Write(out) => out.push(*x),
            Mode::Read { words, at } => match words.get(*at) {
                Some(w) => {
                    *x = *w;
                    *at += 1;
                }
                None => {
                    *at += 1;
                    self.fail(|| "it ends early".to_owned());
                }
            },
        }
    }

    fn fail(&mut self, why: impl FnOnce() -> String) {
        if self.problem.is_none() {
            self.problem = Some(why());
        }
    }

    /// Consecutive words.
    pub(crate) fn words(&mut self, xs: &mut [f64]) {
        for x in xs {
            self.word(x);
        }
    }

    pub(crate) fn vec3(&mut self, v: &mut Vector3<f64>) {
        self.words(v.as_mut_slice());
    }

    pub(crate) fn vec6(&mut self, v: &mut Vector6<f64>) {
        self.words(v.as_mut_slice());
    }

    pub(crate) fn matrix(&mut self, m: &mut Matrix6xX<f64>) {
        self.words(m.as_mut_slice());
    }

    /// A whole number in `0..=max`, as a word; `what` names it in the error.
    fn integer(&mut self, n: &mut u64, max: u64, what: &str) {
        let mut w = *n as f64;
        self.word(&mut w);
        if self.reading() {
            if w.fract() == 0.0 && (0.0..=max as f64).contains(&w) {
                *n = w as u64;
            } else {
                self.fail(|| format!("{what} is {w}, not a whole number in 0..={max}"));
            }
        }
    }

    pub(crate) fn count(&mut self, n: &mut u64) {
        self.integer(n, 1 << 53, "a count");
    }

    pub(crate) fn count_usize(&mut self, n: &mut usize) {
        let mut v = *n as u64;
        self.count(&mut v);
        *n = usize::try_from(v).unwrap_or(usize::MAX);
    }

    pub(crate) fn flag(&mut self, b: &mut bool) {
        let mut v = u64::from(*b);
        self.integer(&mut v, 1, "a flag");
        *b = v == 1;
    }

    /// An option: a flag, then the value's fields, a default value's when absent, so that a
    /// snapshot's size does not depend on the state.
    pub(crate) fn option<T: Default>(
        &mut self,
        o: &mut Option<T>,
        visit: impl FnOnce(&mut Self, &mut T),
    ) {
        let mut present = o.is_some();
        self.flag(&mut present);
        let mut value = o.take().unwrap_or_default();
        visit(self, &mut value);
        *o = present.then_some(value);
    }

    pub(crate) fn opt_f64(&mut self, o: &mut Option<f64>) {
        self.option(o, |io, x| io.word(x));
    }

    pub(crate) fn conditioning(&mut self, c: &mut Conditioning) {
        self.word(&mut c.manipulability);
        self.word(&mut c.damping);
        self.word(&mut c.condition_estimate);
        self.flag(&mut c.near_singular);
    }

    pub(crate) fn reading_of(&mut self, r: &mut WrenchReading) {
        self.vec6(&mut r.hand);
        self.vec6(&mut r.hand_filtered);
        self.vec6(&mut r.hand_raw);
        self.vec6(&mut r.base);
        self.vec6(&mut r.sigma_hand);
        self.vec6(&mut r.sigma_excess_hand);
        self.conditioning(&mut r.conditioning);
        self.flag(&mut r.zeroed);
    }

    pub(crate) fn mapping(&mut self, m: &mut MappingReport) {
        self.vec6(&mut m.twist_hand);
        self.word(&mut m.scale);
        self.word(&mut m.speed_scale);
        self.word(&mut m.singular_scale);
        self.word(&mut m.velocity_scale);
        self.word(&mut m.position_scale);
        self.conditioning(&mut m.conditioning);
    }

    pub(crate) fn isometry(&mut self, p: &mut Isometry3<f64>) {
        let mut t = p.translation.vector;
        let mut q = p.rotation.into_inner().coords;
        self.vec3(&mut t);
        self.words(q.as_mut_slice());
        if self.reading() {
            // The stored quaternion is already unit: taken as is, not renormalised, so the
            // pose is bit-identical.
            *p = Isometry3::from_parts(
                Translation3::from(t),
                UnitQuaternion::new_unchecked(Quaternion::from(q)),
            );
        }
    }

    /// The grasp status as a tag and up to four values.
    pub(crate) fn status(&mut self, s: &mut GraspStatus) {
        let mut w = status_words(s);
        self.words(&mut w);
        if self.reading() {
            match status_from_words(w) {
                Some(status) => *s = status,
                None => self.fail(|| format!("the grasp status tag {} is unknown", w[0])),
            }
        }
    }
}

fn status_words(s: &GraspStatus) -> [f64; 5] {
    let fault = |r: &FaultReason| -> [f64; 5] {
        let arg = |a: &str| FAULT_ARGUMENTS.iter().position(|n| *n == a).unwrap_or(0) as f64;
        match *r {
            FaultReason::WrongLength {
                argument,
                expected,
                actual,
            } => [20.0, arg(argument), expected as f64, actual as f64, 0.0],
            FaultReason::NonFinite { argument, index } => {
                [21.0, arg(argument), index as f64, 0.0, 0.0]
            }
            FaultReason::TimeNotAdvancing { t, previous } => [22.0, t, previous, 0.0, 0.0],
            FaultReason::InputTimeout { gap, timeout } => [23.0, gap, timeout, 0.0, 0.0],
            FaultReason::NumericalFailure => [24.0, 0.0, 0.0, 0.0, 0.0],
            FaultReason::OutOfRange {
                argument,
                value,
                min,
                max,
            } => [25.0, arg(argument), value, min, max],
        }
    };
    match *s {
        GraspStatus::Approaching => [0.0; 5],
        GraspStatus::InContact => [1.0, 0.0, 0.0, 0.0, 0.0],
        GraspStatus::Closing => [2.0, 0.0, 0.0, 0.0, 0.0],
        GraspStatus::Grasped => [3.0, 0.0, 0.0, 0.0, 0.0],
        GraspStatus::Lifting => [4.0, 0.0, 0.0, 0.0, 0.0],
        GraspStatus::Lifted => [5.0, 0.0, 0.0, 0.0, 0.0],
        GraspStatus::Retreating { force, torque } => [6.0, force, torque, 0.0, 0.0],
        GraspStatus::Failed { reason } => match reason {
            FailureReason::Missed => [10.0, 0.0, 0.0, 0.0, 0.0],
            FailureReason::Dropped => [11.0, 0.0, 0.0, 0.0, 0.0],
            FailureReason::ForceLimit { force, torque } => [12.0, force, torque, 0.0, 0.0],
            FailureReason::NoContact => [13.0, 0.0, 0.0, 0.0, 0.0],
            FailureReason::GraspTimeout => [14.0, 0.0, 0.0, 0.0, 0.0],
            FailureReason::SensedAtStart { force, travel } => [15.0, force, travel, 0.0, 0.0],
        },
        GraspStatus::Fault { reason } => fault(&reason),
    }
}

fn status_from_words(w: [f64; 5]) -> Option<GraspStatus> {
    let arg = |x: f64| {
        (x.fract() == 0.0 && x >= 0.0)
            .then(|| FAULT_ARGUMENTS.get(x as usize).copied())
            .flatten()
    };
    let index = |x: f64| (x.fract() == 0.0 && (0.0..=1e15).contains(&x)).then_some(x as usize);
    let failed = |reason| Some(GraspStatus::Failed { reason });
    let fault = |reason| Some(GraspStatus::Fault { reason });
    match w[0] as i64 {
        _ if w[0].fract() != 0.0 => None,
        0 => Some(GraspStatus::Approaching),
        1 => Some(GraspStatus::InContact),
        2 => Some(GraspStatus::Closing),
        3 => Some(GraspStatus::Grasped),
        4 => Some(GraspStatus::Lifting),
        5 => Some(GraspStatus::Lifted),
        6 => Some(GraspStatus::Retreating {
            force: w[1],
            torque: w[2],
        }),
        10 => failed(FailureReason::Missed),
        11 => failed(FailureReason::Dropped),
        12 => failed(FailureReason::ForceLimit {
            force: w[1],
            torque: w[2],
        }),
        13 => failed(FailureReason::NoContact),
        14 => failed(FailureReason::GraspTimeout),
        15 => failed(FailureReason::SensedAtStart {
            force: w[1],
            travel: w[2],
        }),
        20 => fault(FaultReason::WrongLength {
            argument: arg(w[1])?,
            expected: index(w[2])?,
            actual: index(w[3])?,
        }),
        21 => fault(FaultReason::NonFinite {
            argument: arg(w[1])?,
            index: index(w[2])?,
        }),
        22 => fault(FaultReason::TimeNotAdvancing {
            t: w[1],
            previous: w[2],
        }),
        23 => fault(FaultReason::InputTimeout {
            gap: w[1],
            timeout: w[2],
        }),
        24 => fault(FaultReason::NumericalFailure),
        25 => fault(FaultReason::OutOfRange {
            argument: arg(w[1])?,
            value: w[2],
            min: w[3],
            max: w[4],
        }),
        _ => None,
    }
}

/// The snapshot's bytes of the state `visit` writes (a controller of `dof` joints).
pub(crate) fn write(dof: usize, visit: impl FnOnce(&mut StateIo<'_>)) -> Vec<u8> {
    let mut io = StateIo::writer();
    visit(&mut io);
    let Mode::Write(words) = io.mode else {
        unreachable!("a writer writes")
    };
    let mut bytes = Vec::with_capacity(HEADER + 8 * words.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(dof as u32).to_le_bytes());
    bytes.extend(words.iter().flat_map(|w| w.to_le_bytes()));
    bytes
}

/// Checks the header of `bytes` against a controller of `dof` joints and returns the words.
fn words_of(bytes: &[u8], dof: usize) -> Result<Vec<f64>, String> {
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err(format!(
            "{} bytes that are not a controller snapshot (no '{}' header; a pickle of an older \
             tactile_grasp, which carried the samples since the reset, cannot be read)",
            bytes.len(),
            String::from_utf8_lossy(MAGIC)
        ));
    }
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
    let version = u32_at(8);
    if version != VERSION {
        return Err(format!(
            "snapshot version {version}, this build reads version {VERSION} only"
        ));
    }
    let snap_dof = u32_at(12) as usize;
    if snap_dof != dof {
        return Err(format!(
            "the snapshot is of a {snap_dof}-joint controller, this one has {dof} joints"
        ));
    }
    let body = &bytes[HEADER..];
    if !body.len().is_multiple_of(8) {
        return Err(format!(
            "{} bytes after the header, not a whole number of 8-byte words",
            body.len()
        ));
    }
    Ok(body
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

/// Reads `bytes` into the state `visit` visits; on error the state may be partly overwritten
/// (the caller restores into a fresh controller it discards on error).
pub(crate) fn read(
    bytes: &[u8],
    dof: usize,
    visit: impl FnOnce(&mut StateIo<'_>),
) -> Result<(), ControllerError> {
    let refuse = |reason: String| ControllerError::Snapshot { reason };
    let words = words_of(bytes, dof).map_err(refuse)?;
    let mut io = StateIo::reader(&words);
    visit(&mut io);
    if let Some(problem) = io.problem.take() {
        return Err(refuse(problem));
    }
    let Mode::Read { at, .. } = io.mode else {
        unreachable!("a reader reads")
    };
    if at != words.len() {
        return Err(refuse(format!(
            "{} words, a {dof}-joint controller's state has {at}",
            words.len()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_status_round_trips() {
        let statuses = [
            GraspStatus::Approaching,
            GraspStatus::InContact,
            GraspStatus::Closing,
            GraspStatus::Grasped,
            GraspStatus::Lifting,
            GraspStatus::Lifted,
            GraspStatus::Retreating {
                force: 12.5,
                torque: 0.25,
            },
            GraspStatus::Failed {
                reason: FailureReason::Missed,
            },
            GraspStatus::Failed {
                reason: FailureReason::Dropped,
            },
            GraspStatus::Failed {
                reason: FailureReason::ForceLimit {
                    force: 1.0,
                    torque: 2.0,
                },
            },
            GraspStatus::Failed {
                reason: FailureReason::NoContact,
            },
            GraspStatus::Failed {
                reason: FailureReason::GraspTimeout,
            },
            GraspStatus::Failed {
                reason: FailureReason::SensedAtStart {
                    force: 3.0,
                    travel: 1e-4,
                },
            },
            GraspStatus::Fault {
                reason: FaultReason::WrongLength {
                    argument: "qd",
                    expected: 6,
                    actual: 5,
                },
            },
            GraspStatus::Fault {
                reason: FaultReason::NonFinite {
                    argument: "tau_s",
                    index: 3,
                },
            },
            GraspStatus::Fault {
                reason: FaultReason::TimeNotAdvancing {
                    t: 1.0,
                    previous: 1.0,
                },
            },
            GraspStatus::Fault {
                reason: FaultReason::InputTimeout {
                    gap: 0.5,
                    timeout: 0.1,
                },
            },
            GraspStatus::Fault {
                reason: FaultReason::NumericalFailure,
            },
            GraspStatus::Fault {
                reason: FaultReason::OutOfRange {
                    argument: "finger_closure",
                    value: 2.0,
                    min: -0.1,
                    max: 1.5,
                },
            },
        ];
        for s in statuses {
            assert_eq!(status_from_words(status_words(&s)), Some(s), "{s:?}");
        }
        assert_eq!(status_from_words([7.0, 0.0, 0.0, 0.0, 0.0]), None);
        assert_eq!(status_from_words([0.5, 0.0, 0.0, 0.0, 0.0]), None);
        assert_eq!(status_from_words([21.0, 99.0, 0.0, 0.0, 0.0]), None);
    }

    #[test]
    fn a_foreign_or_future_snapshot_is_refused_by_its_header() {
        let good = write(6, |io| io.word(&mut 1.5));
        assert!(read(&good, 6, |io| io.word(&mut 0.0)).is_ok());
        let mut future = good.clone();
        future[8] = 2;
        let e = read(&future, 6, |io| io.word(&mut 0.0)).unwrap_err();
        assert!(e.to_string().contains("version 2"), "{e}");
        let e = read(&good, 7, |io| io.word(&mut 0.0)).unwrap_err();
        assert!(e.to_string().contains("6-joint"), "{e}");
        let e = read(&good[..20], 6, |io| io.word(&mut 0.0)).unwrap_err();
        assert!(e.to_string().contains("whole number"), "{e}");
        let e = read(&[0u8; 64], 6, |io| io.word(&mut 0.0)).unwrap_err();
        assert!(e.to_string().contains("not a controller snapshot"), "{e}");
        let e = read(&good, 6, |io| io.words(&mut [0.0; 2])).unwrap_err();
        assert!(e.to_string().contains("ends early"), "{e}");
        let e = read(&good, 6, |io| io.flag(&mut false)).unwrap_err();
        assert!(e.to_string().contains("a flag is 1.5"), "{e}");
    }
}
