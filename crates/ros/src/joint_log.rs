//! Joint samples from a log by the robot's joint names ([`JointLog`]): a ROS 2 bag's
//! `sensor_msgs/msg/JointState` topic, or the project's own `/joint_states` recording. This is
//! the one reader of joint logs that accepts either, so it lives here, above the recorder.
//!
//! [`JointLog`] picks the JointState topic (given, or the only one), matches the message's joint
//! names to the robot's (URDF) names in any order, ignores the other joints (the fingers), and
//! gives the samples in the robot's joint order with a chosen clock ([`TimeSource`]).

use std::path::Path;

use tg_recorder::{topics, Columns, FreeMotionColumns, ReadOptions, Recording, TopicData};

use crate::bag::{read_log_cancellable, read_log_with_warnings, LogWarning};
use crate::error::RosError;
use crate::msg::{ENCODING_CDR, SCHEMA_JOINT_STATE};

/// Which clock a [`JointLog`]'s times come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeSource {
    /// The message's `header.stamp` (when the driver read the sensors). The default; when every
    /// stamp is zero (a driver that does not stamp) the log time is used and
    /// [`JointLog::time_note`] says so. Stamps that are only partly zero, negative, not
    /// normalised (`nanosec` >= 1e9) or in another unit than the log time are refused
    /// ([`RosError::Stamps`]).
    #[default]
    Header,
    /// The MCAP log time (when the recorder received the message).
    Log,
}

impl TimeSource {
    /// `"header"` or `"log"`.
    pub fn name(self) -> &'static str {
        match self {
            TimeSource::Header => "header",
            TimeSource::Log => "log",
        }
    }

    /// Parses `"header"` or `"log"`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "header" => Some(TimeSource::Header),
            "log" => Some(TimeSource::Log),
            _ => None,
        }
    }
}

/// What [`JointLog::read`] takes from a log.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct JointLogOptions {
    /// The topic; `None`: the only JointState topic of the log.
    pub topic: Option<String>,
    /// The clock of the samples.
    pub time: TimeSource,
    /// The robot's joint names (URDF), in chain order: the samples come in this order, other
    /// joints of the messages (the fingers) are ignored. Empty: the message's own names and
    /// order.
    pub joints: Vec<String>,
}

/// Joint samples from a log: a ROS 2 bag's JointState topic or the project's own
/// `/joint_states`, in the robot's joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLog {
    /// The log read (a file or a rosbag2 directory).
    pub path: std::path::PathBuf,
    /// The samples; `t` in seconds since [`start_ns`](Self::start_ns).
    pub samples: FreeMotionColumns,
    /// The absolute time of the first sample, ns (the log's epoch: UNIX time for ROS bags).
    pub start_ns: u64,
    /// The topic read.
    pub topic: String,
    /// Its schema name.
    pub schema_name: String,
    /// The clock the times come from (after any fallback).
    pub time_used: TimeSource,
    /// Why the clock differs from the one asked for, if it does.
    pub time_note: Option<String>,
    /// What the read used less of than it was given (a truncated file, unlisted split files):
    /// the command line and Python say these.
    pub warnings: Vec<LogWarning>,
}

/// The sampling rates a joint log may have, Hz. Arm drivers publish joint states at 10 Hz to
/// 1 kHz (kinova-ros 100 Hz, franka_ros 1 kHz, UR 125-500 Hz), and the estimator's tare and
/// contact hold (tens of ms to seconds) need several samples each; 10 kHz is ten times the
/// fastest arm interface. A stamp in the wrong unit lands a factor 1000 away (1 Hz or 1 MHz
/// for a 1 kHz log), outside either bound.
pub const PLAUSIBLE_RATE_HZ: std::ops::RangeInclusive<f64> = 10.0..=10_000.0;

/// How far the header stamps' span may differ from the log time's over the same messages
/// (a factor either way): replays at another rate and simulated time stay within it, a unit
/// error (a factor 1000 or more) does not.
pub const MAX_CLOCK_RATIO: f64 = 10.0;

/// The rate of the median interval of `t` (s), Hz: what the estimator runs at. `None` for fewer
/// than two samples or no positive interval.
pub fn median_rate_hz(t: &[f64]) -> Option<f64> {
    let mut dt: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if dt.is_empty() {
        return None;
    }
    let mid = dt.len() / 2;
    let (_, m, _) = dt.select_nth_unstable_by(mid, f64::total_cmp);
    Some(1.0 / *m)
}

/// Checks sample times `t` (s, `clock` names them): strictly increasing, at a rate within
/// [`PLAUSIBLE_RATE_HZ`]; `index(k)` is sample `k`'s message index, `fix` the option that
/// gives another clock. Returns the rate (`None` for fewer than two samples).
fn check_sample_times(
    t: &[f64],
    index: &dyn Fn(usize) -> usize,
    clock: &str,
    fix: &str,
) -> Result<Option<f64>, String> {
    if t.len() < 2 {
        return Ok(None);
    }
    // NaN never reaches here (non-finite samples are left out), so `<=` is "not increasing".
    let not_increasing = |w: &[f64]| w[1] <= w[0];
    let bad = t.windows(2).filter(|w| not_increasing(w)).count();
    if let Some(k) = t.windows(2).position(not_increasing) {
        let (a, b) = (index(k), index(k + 1));
        return Err(format!(
            "its {clock} times are not strictly increasing: message {b} is at {:.9} s, message \
             {a} before it at {:.9} s ({bad} of the {} intervals are not positive: shuffled, \
             repeated or reset stamps); {fix}",
            t[k + 1],
            t[k],
            t.len() - 1
        ));
    }
    let rate = median_rate_hz(t).unwrap_or(0.0);
    if !PLAUSIBLE_RATE_HZ.contains(&rate) {
        return Err(format!(
            "its {clock} times give a sampling rate of {rate:.6} Hz (the median of {} \
             intervals), outside the plausible {:.0}..{:.0} Hz of an arm's joint states: the \
             stamps are in another unit (ns, us, ms, s) than they claim; {fix}",
            t.len() - 1,
            PLAUSIBLE_RATE_HZ.start(),
            PLAUSIBLE_RATE_HZ.end()
        ));
    }
    Ok(Some(rate))
}

/// The option that gives the other clock, for an error about `used`.
fn other_clock(used: TimeSource) -> &'static str {
    match used {
        TimeSource::Header => {
            "use the bag's receive time with --time log (Python: time=\"log\"), or fix the \
             driver's stamps"
        }
        TimeSource::Log => {
            "use the messages' stamps with --time header (Python: time=\"header\"), or \
             re-record the bag"
        }
    }
}

/// Joint-state schemas a [`JointLog`] reads.
fn is_joint_state_schema(schema: &str) -> bool {
    schema == SCHEMA_JOINT_STATE || schema == topics::SCHEMA_JOINT_STATES
}

fn topic_list(rec: &Recording, filter: impl Fn(&TopicData) -> bool) -> String {
    let v: Vec<String> = rec
        .topics
        .values()
        .filter(|d| filter(d))
        .map(|d| format!("{} ({})", d.info.topic, schema_or_none(&d.info.schema_name)))
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

fn schema_or_none(s: &str) -> &str {
    if s.is_empty() {
        "no schema"
    } else {
        s
    }
}

impl JointLog {
    /// Reads the joint samples of a log: a ROS 2 bag (MCAP file or rosbag2 directory) or a
    /// recording of this project. Only the chosen topic is decoded.
    ///
    /// # Errors
    /// As [`read_log`](crate::read_log) and [`from_recording`](Self::from_recording).
    pub fn read(path: impl AsRef<Path>, options: &JointLogOptions) -> Result<Self, RosError> {
        Self::read_cancellable(path, options, &|| false)
    }

    /// [`read`](Self::read) that ends with
    /// [`RecorderError::Cancelled`](tg_recorder::RecorderError::Cancelled) once `stop` returns
    /// `true` (Ctrl-C, a cancellation token), asked while the log is read.
    ///
    /// # Errors
    /// As [`read`](Self::read), and the cancellation.
    pub fn read_cancellable(
        path: impl AsRef<Path>,
        options: &JointLogOptions,
        stop: &dyn Fn() -> bool,
    ) -> Result<Self, RosError> {
        let path = path.as_ref();
        // A first pass without decoding finds the topic, so that only it is decoded.
        let topic = match &options.topic {
            Some(t) => t.clone(),
            None => {
                let index = read_log_cancellable(
                    path,
                    &ReadOptions {
                        decode: false,
                        topics: None,
                    },
                    stop,
                )?;
                Self::choose_topic(&index, None)?.to_string()
            }
        };
        let mut wanted = vec![topic.clone()];
        if topic == topics::JOINT_STATES {
            wanted.push(topics::JOINT_TORQUES.to_string());
        }
        let (rec, warnings) = read_log_with_warnings(
            path,
            &ReadOptions {
                decode: true,
                topics: Some(wanted),
            },
            stop,
        )?;
        let mut log = Self::from_recording(
            &rec,
            &JointLogOptions {
                topic: Some(topic),
                ..options.clone()
            },
        )?;
        log.warnings = warnings;
        Ok(log)
    }

    /// The rate of the median sample interval, Hz, after checking that the sample times
    /// strictly increase at a rate within [`PLAUSIBLE_RATE_HZ`] (what [`read`](Self::read)
    /// checks too, for a log built by other means).
    ///
    /// # Errors
    /// [`RosError::Stamps`] naming the topic, the samples and the option that fixes it; for
    /// fewer than two samples, that there is no rate.
    pub fn checked_rate_hz(&self) -> Result<f64, RosError> {
        let stamps = |message| RosError::Stamps {
            path: self.path.clone(),
            topic: self.topic.clone(),
            message,
        };
        check_sample_times(
            &self.samples.t,
            &|k| k,
            self.time_used.name(),
            other_clock(self.time_used),
        )
        .map_err(stamps)?
        .ok_or_else(|| {
            stamps(format!(
                "it has {} sample(s) with finite values; a rate needs at least two",
                self.samples.len()
            ))
        })
    }

    /// The topic to read: `requested`, which must be a joint-state topic, or else the only
    /// ROS 2 JointState topic, or else the project's `/joint_states`.
    fn choose_topic<'r>(rec: &'r Recording, requested: Option<&str>) -> Result<&'r str, RosError> {
        if let Some(t) = requested {
            let d = rec.require(t)?;
            if !is_joint_state_schema(&d.info.schema_name) {
                return Err(RosError::NotJointState {
                    path: rec.path.clone(),
                    topic: t.to_string(),
                    schema: schema_or_none(&d.info.schema_name).to_string(),
                });
            }
            return Ok(&d.info.topic);
        }
        let ros: Vec<&TopicData> = rec
            .topics
            .values()
            .filter(|d| d.info.schema_name == SCHEMA_JOINT_STATE)
            .collect();
        if let [only] = ros[..] {
            return Ok(&only.info.topic);
        }
        if ros.is_empty() {
            return match rec.topic(topics::JOINT_STATES) {
                Some(d) if d.info.schema_name == topics::SCHEMA_JOINT_STATES => Ok(&d.info.topic),
                _ => Err(RosError::NoJointStateTopic {
                    path: rec.path.clone(),
                    topics: topic_list(rec, |_| true),
                }),
            };
        }
        Err(RosError::SeveralJointStateTopics {
            path: rec.path.clone(),
            topics: topic_list(rec, |d| d.info.schema_name == SCHEMA_JOINT_STATE),
        })
    }

    /// The joint samples of a recording read with the chosen topic decoded.
    ///
    /// # Errors
    /// [`RosError::NotJointState`] for a topic of another schema;
    /// [`RosError::NoJointStateTopic`] / [`RosError::SeveralJointStateTopics`] without a topic
    /// when there is none or more than one, listing the candidates with their schemas;
    /// [`RosError::MissingJoint`] for a robot joint a message lacks; [`RosError::Undecodable`]
    /// for a topic of another encoding; the recorder's `BadTopic` naming the field for
    /// undecoded messages, an array whose length differs from `name`'s, or no effort.
    pub fn from_recording(rec: &Recording, options: &JointLogOptions) -> Result<Self, RosError> {
        let topic = Self::choose_topic(rec, options.topic.as_deref())?.to_string();
        let d = rec.require(&topic)?;
        if d.info.schema_name == topics::SCHEMA_JOINT_STATES {
            return Self::from_own_recording(rec, d, options);
        }
        if !d.info.decoded {
            return Err(if d.info.message_encoding != ENCODING_CDR {
                RosError::Undecodable {
                    path: rec.path.clone(),
                    topic: topic.clone(),
                    schema: d.info.schema_name.clone(),
                    encoding: d.info.message_encoding.clone(),
                }
            } else {
                bad_topic(
                    rec,
                    &topic,
                    "messages were not decoded (read with decoding on for this topic)".into(),
                )
            });
        }
        let c = &d.columns;
        let msgs = JointStateColumns::of(c);
        let (time_used, time_note) = msgs
            .clock(options.time, &topic)
            .map_err(|message| stamps_error(rec, &topic, message))?;
        // The joints to take, by name: the robot's, or the first message's own.
        let wanted: Vec<String> = if options.joints.is_empty() {
            (0..msgs.names.len())
                .map(|i| msgs.names[i].first().cloned().unwrap_or_default())
                .collect()
        } else {
            options.joints.clone()
        };
        let dof = wanted.len();
        let mut out = FreeMotionColumns {
            joint_names: wanted.clone(),
            t: Vec::with_capacity(c.len()),
            q: Vec::with_capacity(c.len() * dof),
            qd: Vec::with_capacity(c.len() * dof),
            tau: Vec::with_capacity(c.len() * dof),
            skipped: 0,
        };
        let mut start_ns = None;
        let mut slots = vec![0usize; dof];
        // The message index and log time of each sample kept.
        let mut rows = Vec::with_capacity(c.len());
        let mut log_times = Vec::with_capacity(c.len());
        for row in 0..c.len() {
            let log_ns = c.t_ns()[row];
            msgs.check_unique(rec, &topic, row)?;
            msgs.find_joints(row, &wanted, &mut slots)
                .map_err(|joint| msgs.missing_joint(rec, &topic, row, joint))?;
            msgs.check_fields(row, &wanted, &slots)
                .map_err(|m| bad_topic(rec, &topic, m))?;
            let t_ns = match time_used {
                // `clock` refused the stamps that have no value in ns.
                TimeSource::Header => msgs.stamp_ns(row).unwrap_or(0),
                TimeSource::Log => log_ns,
            };
            let value = |f: usize, j: usize| msgs.fields[f][slots[j]][row];
            if !(0..dof).all(|j| (0..3).all(|f| value(f, j).is_finite())) {
                out.skipped += 1;
                continue;
            }
            let t0 = *start_ns.get_or_insert(t_ns);
            // In integers first: UNIX ns as f64 would be 256 ns coarse.
            out.t.push((t_ns as i128 - t0 as i128) as f64 * 1e-9);
            rows.push(row);
            log_times.push(log_ns);
            for (f, buf) in [&mut out.q, &mut out.qd, &mut out.tau]
                .into_iter()
                .enumerate()
            {
                buf.extend((0..dof).map(|j| value(f, j)));
            }
        }
        if out.is_empty() && !c.is_empty() {
            return Err(bad_topic(
                rec,
                &topic,
                format!(
                    "none of its {} messages has finite position, velocity and effort for every \
                     joint of {}",
                    c.len(),
                    wanted.join(", ")
                ),
            ));
        }
        check_sample_times(
            &out.t,
            &|k| rows[k],
            time_used.name(),
            other_clock(time_used),
        )
        .map_err(|m| stamps_error(rec, &topic, m))?;
        if time_used == TimeSource::Header {
            check_against_log_time(&out.t, &log_times, &rows)
                .map_err(|m| stamps_error(rec, &topic, m))?;
        }
        Ok(JointLog {
            path: rec.path.clone(),
            samples: out,
            start_ns: start_ns.unwrap_or(0),
            topic,
            schema_name: d.info.schema_name.clone(),
            time_used,
            time_note,
            warnings: Vec::new(),
        })
    }

    /// The project's own `/joint_states` (+ `/joint_torques`): log time is the stamp.
    fn from_own_recording(
        rec: &Recording,
        d: &TopicData,
        options: &JointLogOptions,
    ) -> Result<Self, RosError> {
        let mut c = FreeMotionColumns::from_recording(rec)?;
        if let Some(joint) = first_duplicate(c.joint_names.iter().map(String::as_str)) {
            return Err(RosError::DuplicateJoint {
                path: rec.path.clone(),
                topic: d.info.topic.clone(),
                index: 0,
                log_time_ns: c.t.first().map_or(0, |t| tg_recorder::secs_to_ns(*t)),
                joint: joint.to_string(),
            });
        }
        if !options.joints.is_empty() && options.joints != c.joint_names {
            c = pick_joints(rec, d, c, &options.joints)?;
        }
        let start_ns = c.t.first().map_or(0, |t| tg_recorder::secs_to_ns(*t));
        let t0 = c.t.first().copied().unwrap_or(0.0);
        for t in &mut c.t {
            *t -= t0;
        }
        check_sample_times(
            &c.t,
            &|k| k,
            "log",
            "a tactile-grasp recording's log times are its sample times: this one is damaged or \
             not written by tactile-grasp",
        )
        .map_err(|m| stamps_error(rec, &d.info.topic, m))?;
        Ok(JointLog {
            path: rec.path.clone(),
            samples: c,
            start_ns,
            topic: d.info.topic.clone(),
            schema_name: d.info.schema_name.clone(),
            time_used: TimeSource::Log,
            time_note: (options.time == TimeSource::Header).then(|| {
                "a tactile-grasp recording has no header stamps: its log time is the sample time"
                    .into()
            }),
            warnings: Vec::new(),
        })
    }
}

/// The samples of `c` with only `joints`, in that order.
fn pick_joints(
    rec: &Recording,
    d: &TopicData,
    c: FreeMotionColumns,
    joints: &[String],
) -> Result<FreeMotionColumns, RosError> {
    let dof = c.dof();
    let mut slots = Vec::with_capacity(joints.len());
    for joint in joints {
        slots.push(
            c.joint_names
                .iter()
                .position(|n| n == joint)
                .ok_or_else(|| RosError::MissingJoint {
                    path: rec.path.clone(),
                    topic: d.info.topic.clone(),
                    joint: joint.clone(),
                    log_time_ns: c.t.first().map_or(0, |t| tg_recorder::secs_to_ns(*t)),
                    available: c.joint_names.join(", "),
                })?,
        );
    }
    let pick = |buf: &[f64]| -> Vec<f64> {
        buf.chunks(dof)
            .flat_map(|row| slots.iter().map(move |&s| row[s]))
            .collect()
    };
    Ok(FreeMotionColumns {
        joint_names: joints.to_vec(),
        q: pick(&c.q),
        qd: pick(&c.qd),
        tau: pick(&c.tau),
        t: c.t,
        skipped: c.skipped,
    })
}

/// [`RosError::Stamps`] for `topic` of `rec`.
fn stamps_error(rec: &Recording, topic: &str, message: String) -> RosError {
    RosError::Stamps {
        path: rec.path.clone(),
        topic: topic.to_string(),
        message,
    }
}

/// The header stamps' span (`t`, s) against the log time's (ns, MCAP's unit by definition)
/// over the same messages: a factor of more than [`MAX_CLOCK_RATIO`] either way is a unit
/// error in the stamps. Skipped when the log time does not advance (a converter that wrote
/// none).
fn check_against_log_time(t: &[f64], log_ns: &[u64], rows: &[usize]) -> Result<(), String> {
    let (Some(&first), Some(&last)) = (log_ns.first(), log_ns.last()) else {
        return Ok(());
    };
    let log_span = last.saturating_sub(first) as f64 * 1e-9;
    let stamp_span = t.last().copied().unwrap_or(0.0) - t.first().copied().unwrap_or(0.0);
    if t.len() < 2 || log_span <= 0.0 {
        return Ok(());
    }
    let ratio = stamp_span / log_span;
    if (1.0 / MAX_CLOCK_RATIO..=MAX_CLOCK_RATIO).contains(&ratio) {
        return Ok(());
    }
    let unit = match ratio.log10().round() as i32 {
        -3 => " (1000 times too short: microseconds written as nanoseconds?)",
        -6 => " (a million times too short: milliseconds written as nanoseconds?)",
        3 => " (1000 times too long: milliseconds written as seconds?)",
        6 => " (a million times too long: microseconds written as seconds?)",
        _ => "",
    };
    Err(format!(
        "its header stamps span {stamp_span:.6} s over messages {}..{} while the log time \
         spans {log_span:.6} s, a factor of {ratio:.3e}{unit}: the stamps are not in \
         seconds and nanoseconds; use the bag's receive time with --time log (Python: \
         time=\"log\"), or fix the driver's stamps",
        rows[0],
        rows[rows.len() - 1]
    ))
}

/// The first name that occurs twice, if one does.
fn first_duplicate<'a>(names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let mut v: Vec<&str> = names.collect();
    v.sort_unstable();
    v.windows(2).find(|w| w[0] == w[1]).map(|w| w[0])
}

/// The recorder's `BadTopic`: a field of the topic is missing or inconsistent.
fn bad_topic(rec: &Recording, topic: &str, message: String) -> RosError {
    tg_recorder::RecorderError::BadTopic {
        path: rec.path.clone(),
        topic: topic.to_string(),
        message,
    }
    .into()
}

/// The fields of ROS 2 JointState messages as decoded columns: `name[k]`,
/// `position|velocity|effort[k]` and the header stamp.
struct JointStateColumns<'c> {
    columns: &'c Columns,
    names: Vec<&'c [String]>,
    /// position, velocity, effort.
    fields: [Vec<&'c [f64]>; 3],
    sec: Option<&'c [f64]>,
    nsec: Option<&'c [f64]>,
}

/// The array fields a JointState needs, in the order of [`JointStateColumns::fields`].
const FIELDS: [&str; 3] = ["position", "velocity", "effort"];

impl<'c> JointStateColumns<'c> {
    fn of(columns: &'c Columns) -> Self {
        JointStateColumns {
            columns,
            names: text_columns(columns, "name"),
            fields: FIELDS.map(|f| numeric_columns(columns, f)),
            sec: columns.get("header.stamp.sec"),
            nsec: columns.get("header.stamp.nanosec"),
        }
    }

    /// The header stamp of a message, ns; `None` when negative, not normalised or missing
    /// (what [`clock`](Self::clock) refuses before any is used).
    fn stamp_ns(&self, row: usize) -> Option<u64> {
        let (s, n) = (self.sec?[row], self.nsec?[row]);
        (s.is_finite() && n.is_finite() && s >= 0.0 && (0.0..1e9).contains(&n))
            .then(|| s as u64 * 1_000_000_000 + n as u64)
    }

    /// The clock to use for `asked`: the log time when every header stamp is zero. Header
    /// stamps that are negative, not normalised, or zero in only some messages are refused,
    /// naming the first such message and the option that fixes it.
    fn clock(
        &self,
        asked: TimeSource,
        topic: &str,
    ) -> Result<(TimeSource, Option<String>), String> {
        let c = self.columns;
        if asked == TimeSource::Log || c.is_empty() {
            return Ok((asked, None));
        }
        let fix = other_clock(TimeSource::Header);
        let (Some(sec), Some(nsec)) = (self.sec, self.nsec) else {
            return Err(format!("its messages have no header.stamp; {fix}"));
        };
        let (mut zero, mut first_zero, mut first_set) = (0usize, None, None);
        for row in 0..c.len() {
            let (s, n) = (sec[row], nsec[row]);
            if !(s.is_finite() && n.is_finite()) {
                return Err(format!("message {row} has no header.stamp; {fix}"));
            }
            if s < 0.0 {
                return Err(format!(
                    "message {row} has a negative header.stamp (sec = {s}, nanosec = {n}): a \
                     stamp before the epoch is not a sample time; {fix}"
                ));
            }
            if !(0.0..1e9).contains(&n) {
                return Err(format!(
                    "message {row} has header.stamp.nanosec = {n}, not below 1e9 (a time in \
                     another unit written into nanosec?); {fix}"
                ));
            }
            if s == 0.0 && n == 0.0 {
                zero += 1;
                first_zero.get_or_insert(row);
            } else {
                first_set.get_or_insert(row);
            }
        }
        match (first_zero, first_set) {
            (Some(_), None) => Ok((
                TimeSource::Log,
                Some(format!(
                    "every header.stamp of {topic} is zero: used the log time instead"
                )),
            )),
            (Some(z), Some(_)) => Err(format!(
                "{zero} of its {} header stamps are zero, the first in message {z}, the others \
                 not: the driver stamps only some messages; {fix}",
                c.len()
            )),
            _ => Ok((TimeSource::Header, None)),
        }
    }

    /// Refuses message `row` when it names a joint twice.
    fn check_unique(&self, rec: &Recording, topic: &str, row: usize) -> Result<(), RosError> {
        let names = (0..self.present(row)).map(|k| self.names[k][row].as_str());
        match first_duplicate(names) {
            None => Ok(()),
            Some(joint) => Err(RosError::DuplicateJoint {
                path: rec.path.clone(),
                topic: topic.to_string(),
                index: row,
                log_time_ns: self.columns.t_ns()[row],
                joint: joint.to_string(),
            }),
        }
    }

    /// Where each wanted joint is in message `row` (`slots[j]`), or the first joint it lacks.
    fn find_joints<'w>(
        &self,
        row: usize,
        wanted: &'w [String],
        slots: &mut [usize],
    ) -> Result<(), &'w str> {
        let n = self.present(row);
        for (j, joint) in wanted.iter().enumerate() {
            slots[j] = (0..n)
                .find(|&k| self.names[k][row] == *joint)
                .ok_or(joint.as_str())?;
        }
        Ok(())
    }

    /// The number of names message `row` has.
    fn present(&self, row: usize) -> usize {
        self.names
            .iter()
            .take_while(|col| !col[row].is_empty())
            .count()
    }

    fn missing_joint(&self, rec: &Recording, topic: &str, row: usize, joint: &str) -> RosError {
        RosError::MissingJoint {
            path: rec.path.clone(),
            topic: topic.to_string(),
            joint: joint.to_string(),
            log_time_ns: self.columns.t_ns()[row],
            available: (0..self.present(row))
                .map(|k| self.names[k][row].as_str())
                .collect::<Vec<_>>()
                .join(", "),
        }
    }

    /// That message `row` has every field for every wanted joint, else the message naming the
    /// first missing one.
    fn check_fields(&self, row: usize, wanted: &[String], slots: &[usize]) -> Result<(), String> {
        let log_ns = self.columns.t_ns()[row];
        for (f, cols) in FIELDS.iter().zip(&self.fields) {
            if let Some(j) = (0..wanted.len()).find(|&j| slots[j] >= cols.len()) {
                return Err(format!(
                    "message at log time {log_ns} ns has no {f}[{}] for joint {} ({f} is \
                     required{})",
                    slots[j],
                    wanted[j],
                    if *f == "effort" {
                        ": the measured joint torques"
                    } else {
                        ""
                    }
                ));
            }
        }
        Ok(())
    }
}

fn text_columns<'c>(c: &'c Columns, field: &str) -> Vec<&'c [String]> {
    let mut v = Vec::new();
    while let Some(col) = c.text(&format!("{field}[{}]", v.len())) {
        v.push(col);
    }
    v
}

fn numeric_columns<'c>(c: &'c Columns, field: &str) -> Vec<&'c [f64]> {
    let mut v = Vec::new();
    while let Some(col) = c.get(&format!("{field}[{}]", v.len())) {
        v.push(col);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_sources_by_name() {
        for t in [TimeSource::Header, TimeSource::Log] {
            assert_eq!(TimeSource::from_name(t.name()), Some(t));
        }
        assert_eq!(TimeSource::from_name("wall"), None);
    }
}
