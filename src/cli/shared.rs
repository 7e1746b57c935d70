//! What several subcommands share: argument types, file locations, the training progress bars
//! and the loading of free-motion data.

use std::path::{Path, PathBuf};

use std::sync::Mutex;

use super::progress;
use anyhow::Context;
use clap::ValueEnum;
use tg_app::calibrate::TrainProgress;
use tg_calibration::{BiasKind, FreeMotionDataset, RobotSource};
use tg_controller::ControllerParams;
use tg_kinematics::{Description, Robot};
use tg_sim::ObjectSet;

/// The bundled object set that `bench`, the demo's covering excitation and `collect
/// --excitation covering` use by default.
pub(crate) const DEFAULT_OBJECT_SET: &str = "bench";

/// An object set argument: a bundled set's name or a set file; [`DEFAULT_OBJECT_SET`] when
/// absent. The bundled files are compiled in, so an installed binary finds them from any
/// directory, with or without the checkout it was built from.
pub(crate) fn object_set(arg: Option<&Path>) -> anyhow::Result<ObjectSet> {
    Ok(ObjectSet::from_name_or_file(
        arg.unwrap_or(Path::new(DEFAULT_OBJECT_SET)),
    )?)
}

/// Calibration modes on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Kind {
    /// No calibration: raw sensor torques.
    None,
    /// URDF gravity + offset + Coulomb (both directions) + viscous friction + once-per-turn sensor error (+ gear ripple with `gear_ripple = true`), least squares.
    ModelBased,
    /// The paper's model: one MLP per joint on (q_i, direction_i).
    PaperMlp,
    /// One MLP on all joints' (sin q, cos q, direction).
    FullStateMlp,
    /// Residual learning: the physics baseline plus an ensemble of MLPs trained on what it
    /// leaves, with a per-input predictive sigma.
    ResidualMlp,
    /// Identified rigid-body dynamics (inertial parameters fitted towards the URDF's, Gaz et al.
    /// 2019) plus friction, on (q, qd, qdd); qdd estimated from qd when the log has none.
    Identified,
    /// The identified baseline plus an MLP ensemble on (q, qd, qdd) that falls back on the
    /// baseline away from its training data, its sigma growing there.
    MotionResidual,
    /// The simulated sensor's exact deterministic bias: the physical floor (simulation only).
    Oracle,
}

impl Kind {
    /// The calibration crate's kind; `None` for the oracle, which is not a trained model.
    pub(crate) fn bias_kind(self) -> Option<BiasKind> {
        match self {
            Kind::None => Some(BiasKind::None),
            Kind::ModelBased => Some(BiasKind::ModelBased),
            Kind::PaperMlp => Some(BiasKind::PaperMlp),
            Kind::FullStateMlp => Some(BiasKind::FullStateMlp),
            Kind::ResidualMlp => Some(BiasKind::ResidualMlp),
            Kind::Identified => Some(BiasKind::Identified),
            Kind::MotionResidual => Some(BiasKind::MotionResidual),
            Kind::Oracle => None,
        }
    }

    /// The benchmark's calibration of this mode.
    pub(crate) fn choice(self) -> tg_app::bench::CalibrationChoice {
        match self.bias_kind() {
            Some(kind) => tg_app::bench::CalibrationChoice::Trained(kind),
            None => tg_app::bench::CalibrationChoice::Oracle,
        }
    }
}

/// Control rates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Rate {
    /// 1 kHz, the paper's rate.
    #[value(name = "1000")]
    Khz1,
    /// 100 Hz, the real Mico API's rate.
    #[value(name = "100")]
    Hz100,
}

impl Rate {
    pub(crate) fn hz(self) -> u32 {
        match self {
            Rate::Khz1 => 1000,
            Rate::Hz100 => 100,
        }
    }
}

/// A bundled parameter set name or a TOML file.
pub(crate) fn load_params(name_or_file: &str) -> anyhow::Result<ControllerParams> {
    tg_app::estimate::load_params(name_or_file)
        .with_context(|| format!("loading controller parameters {name_or_file}"))
}

/// Which timestamps of a ROS log to use (`--time`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, ValueEnum)]
pub(crate) enum Time {
    /// The messages' header stamps (the log time when every stamp is zero, which is said).
    #[default]
    Header,
    /// The bag's log (receive) time.
    Log,
}

impl Time {
    pub(crate) fn source(self) -> tg_ros::TimeSource {
        match self {
            Time::Header => tg_ros::TimeSource::Header,
            Time::Log => tg_ros::TimeSource::Log,
        }
    }
}

/// Where joint data comes from in a log: `--topic` and `--time`.
#[derive(Clone, Debug, Default, clap::Args)]
pub(crate) struct LogArgs {
    /// The JointState topic of a ROS 2 bag (e.g. /m1n6s200_driver/out/joint_state); default:
    /// the bag's only sensor_msgs/msg/JointState topic.
    #[arg(long)]
    pub(crate) topic: Option<String>,
    /// Timestamps of a ROS log: the messages' header stamps or the bag's log time.
    #[arg(long, value_enum, default_value = "header")]
    pub(crate) time: Time,
}

/// The arm: `--urdf PATH --tip LINK [--base LINK]`, the bundled Kinova Mico without them.
/// Shared by every subcommand that works on an arm's joints (`collect`, `train`, `estimate`,
/// `evaluate`).
#[derive(Clone, Debug, Default, clap::Args)]
pub(crate) struct ArmArgs {
    /// The arm's URDF (any serial arm; default: the bundled Kinova Mico m1n6s200). Only the
    /// inertial and joint elements are read; meshes need not exist.
    #[arg(long, value_name = "PATH")]
    pub(crate) urdf: Option<PathBuf>,
    /// The hand link, where the wrench is expressed (needed with --urdf, e.g. panda_hand_tcp).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub(crate) tip: Option<String>,
    /// The chain's base link, the frame of gravity and of the base wrench (default: the URDF's
    /// root link).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub(crate) base: Option<String>,
}

impl ArmArgs {
    /// Whether an arm other than the default was named.
    pub(crate) fn is_given(&self) -> bool {
        self.urdf.is_some()
    }

    /// The robot: the chain of `--urdf` from `--base` (default its root link) to `--tip`, or
    /// the bundled Mico.
    pub(crate) fn robot(&self) -> anyhow::Result<Robot> {
        Ok(self.arm()?.0)
    }

    /// The robot and where it came from (what a model file stores). The URDF's warnings (a
    /// joint's second `<origin>` ignored, a doubtful inertia) are printed on stderr, each
    /// naming the file.
    pub(crate) fn arm(&self) -> anyhow::Result<(Robot, RobotSource)> {
        let Some(path) = &self.urdf else {
            return Ok((Robot::mico(), RobotSource::BundledMico));
        };
        let urdf = tg_kinematics::read_urdf_file(path, &tg_kinematics::UrdfLimits::default())?;
        let description = Description::from_urdf_str(&urdf)
            .with_context(|| format!("reading the URDF {}", path.display()))?;
        for w in description.warnings() {
            eprintln!("warning: {}: {w}", path.display());
        }
        let base = match &self.base {
            Some(b) => b.clone(),
            None => description
                .root_link()
                .with_context(|| format!("the base link of {} (--base)", path.display()))?
                .to_string(),
        };
        let Some(tip) = &self.tip else {
            let leaves: Vec<&str> = (0..description.links.len())
                .filter(|&l| description.child_joints(l).next().is_none())
                .map(|l| description.links[l].name.as_str())
                .collect();
            anyhow::bail!(
                "--urdf {} needs --tip LINK, the hand link the wrench is expressed at (the \
                 URDF's end links: {})",
                path.display(),
                leaves.join(", ")
            );
        };
        let robot = description
            .chain(&base, tip)
            .with_context(|| format!("the chain {base} -> {tip} of {}", path.display()))?;
        let source = RobotSource::Urdf {
            urdf,
            base_link: base,
            tip_link: tip.clone(),
        };
        Ok((robot, source))
    }
}

/// A model file and the arm it runs on: the robot the model stores (checked against `--urdf`
/// when both are there: a model fitted to another arm is refused, naming both), else the arm
/// of `arm` (the bundled Mico by default). For `estimate` and `evaluate`.
pub(crate) fn model_and_robot(
    path: &Path,
    arm: &ArmArgs,
) -> anyhow::Result<(tg_calibration::AnyBiasModel, Robot)> {
    use tg_calibration::{AnyBiasModel, CalibrationError};
    let hint = |e: CalibrationError| -> anyhow::Error {
        match e {
            CalibrationError::RobotRequired { .. } => anyhow::Error::new(e).context(
                "the model does not store its robot: name the arm with --urdf PATH --tip LINK",
            ),
            e => e.into(),
        }
    };
    if arm.is_given() {
        let robot = arm.robot()?;
        let model = AnyBiasModel::load_with_robot(path, &robot).map_err(hint)?;
        let robot = model.robot().map_or(robot, |(r, _)| r.clone());
        return Ok((model, robot));
    }
    let model = AnyBiasModel::load(path).map_err(hint)?;
    let robot = match model.robot() {
        Some((r, _)) => r.clone(),
        None => {
            // A file that names no robot (kind none, an older network's file): the default
            // arm, checked against the file's joints.
            let robot = Robot::mico();
            AnyBiasModel::load_with_robot(path, &robot)
                .map_err(hint)
                .context(
                    "the model stores no robot and does not fit the bundled Mico: name its arm \
                     with --urdf PATH --tip LINK",
                )?;
            robot
        }
    };
    Ok((model, robot))
}

/// One progress bar per bias kind while [`tg_app::calibrate::calibrate_parallel`] trains, fed
/// from the training threads.
pub(crate) struct TrainBars {
    bars: indicatif::MultiProgress,
    quiet: bool,
    by_kind: Mutex<Vec<(BiasKind, indicatif::ProgressBar)>>,
}

impl TrainBars {
    /// No bars yet: each appears when its kind starts.
    pub(crate) fn new(quiet: bool) -> Self {
        TrainBars {
            bars: indicatif::MultiProgress::new(),
            quiet,
            by_kind: Mutex::new(Vec::new()),
        }
    }

    /// Shows one training event.
    pub(crate) fn update(&self, event: TrainProgress<'_>) {
        // A poisoned lock only means another bar's update panicked: the bars are cosmetic.
        let Ok(mut by_kind) = self.by_kind.lock() else {
            return;
        };
        let find = |by_kind: &[(BiasKind, indicatif::ProgressBar)], kind| {
            by_kind
                .iter()
                .find(|(k, _)| *k == kind)
                .map(|(_, b)| b.clone())
        };
        match event {
            TrainProgress::Start { kind, epochs } => {
                let message = format!("training {}", kind.name());
                let bar = self
                    .bars
                    .add(progress::bar(epochs as u64, &message, self.quiet));
                by_kind.push((kind, bar));
            }
            TrainProgress::Epoch { kind, report } => {
                if let Some(bar) = find(&by_kind, kind) {
                    // The report knows the whole count (a residual run with its pilot
                    // ensemble trains twice the epochs it started with; a fit in one pass, 1).
                    bar.set_length(report.epochs as u64);
                    bar.set_position(report.epoch as u64);
                    bar.set_message(format!(
                        "training {} (val MSE {:.2e})",
                        kind.name(),
                        report.val_mse
                    ));
                }
            }
            TrainProgress::Done { kind } => {
                if let Some(bar) = find(&by_kind, kind) {
                    bar.finish_and_clear();
                }
            }
        }
    }
}

/// Loads free-motion data from a CSV (`t,q1..qN,qd1..qdN,tau1..tauN[,qdd1..qddN]`), a real
/// arm's log of another tool (a Franka folder of Gaz et al. 2019 or a FloBaRoID `.npz`:
/// `tg_logs`), a recording of this project, or a ROS 2 bag (an MCAP file or a rosbag2
/// directory) of JointState messages (the joints of `robot`, by name), which is told by its
/// content, never by its extension alone: a ROS 1 `.bag` or a sqlite3 bag is an error with its
/// conversion command.
pub(crate) fn load_dataset(
    path: &Path,
    log: &LogArgs,
    robot: &Robot,
    cancel: &tg_app::Cancel,
) -> anyhow::Result<FreeMotionDataset> {
    // The real arms' logs of other tools: a Franka folder of Gaz et al., a FloBaRoID .npz.
    if matches!(
        tg_logs::detect(path),
        Ok(tg_logs::LogFormat::FrankaGaz2019 | tg_logs::LogFormat::KukaFlobaroid)
    ) {
        let data = tg_logs::load_any(path)?;
        eprintln!(
            "{}: {} samples of {} joints over {:.1} s{}",
            path.display(),
            data.len(),
            data.dof(),
            data.t().last().copied().unwrap_or(0.0) - data.t().first().copied().unwrap_or(0.0),
            if data.qdd().is_some() {
                ", with joint accelerations"
            } else {
                ""
            }
        );
        return Ok(data);
    }
    match tg_ros::detect(path)? {
        tg_ros::LogFormat::Other => {
            if log.topic.is_some() {
                anyhow::bail!(
                    "--topic {} needs an MCAP file or a rosbag2 directory; {} is neither (a CSV?)",
                    log.topic.as_deref().unwrap_or_default(),
                    path.display()
                );
            }
            // A last line cut by a killed writer is dropped, and said so here.
            let (data, warnings) = FreeMotionDataset::load_csv_with_warnings(path)?;
            for w in &warnings {
                eprintln!("warning: {w}");
            }
            Ok(data)
        }
        _ => {
            let joint_log = read_log(path, log, robot, cancel)?;
            let c = joint_log.samples;
            let dof = c.dof();
            Ok(FreeMotionDataset::from_columns(dof, c.t, c.q, c.qd, c.tau)?
                .with_joint_names(c.joint_names)?)
        }
    }
}

/// The joint samples of `robot` from a log, with what was chosen said on stderr.
pub(crate) fn read_log(
    path: &Path,
    log: &LogArgs,
    robot: &Robot,
    cancel: &tg_app::Cancel,
) -> anyhow::Result<tg_ros::JointLog> {
    let joint_log = tg_app::estimate::read_robot_joint_log(
        path,
        log.topic.as_deref(),
        log.time.source(),
        robot,
        cancel,
    )?;
    eprintln!(
        "{}: topic {} ({}), {} samples, {} time{}{}",
        path.display(),
        joint_log.topic,
        joint_log.schema_name,
        joint_log.samples.len(),
        joint_log.time_used.name(),
        tg_ros::joint_log::median_rate_hz(&joint_log.samples.t)
            .map_or(String::new(), |r| format!(" at {r:.1} Hz")),
        if joint_log.samples.skipped > 0 {
            format!(
                ", {} samples with a non-finite value left out",
                joint_log.samples.skipped
            )
        } else {
            String::new()
        }
    );
    if let Some(note) = &joint_log.time_note {
        eprintln!("note: {note}");
    }
    print_log_warnings(&joint_log.warnings);
    Ok(joint_log)
}

/// What a log read used less of than it was given (a truncated file, unlisted split files),
/// on stderr.
pub(crate) fn print_log_warnings(warnings: &[tg_ros::LogWarning]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// Per-joint statistics of a data set, on stderr.
pub(crate) fn print_summary(s: &tg_calibration::DatasetSummary) {
    eprintln!("{} samples over {:.1} s", s.samples, s.duration);
    eprintln!("joint   q range [rad]      |qd| max [rad/s]  tau mean ± std [N m]  standstill");
    for j in 0..s.dof {
        let (q, qd, tau) = (&s.q[j], &s.qd[j], &s.tau[j]);
        eprintln!(
            "{:>5}   {:>6.2} .. {:<6.2}    {:>6.3}            {:>7.3} ± {:<6.3}       {:>4.0} %",
            j + 1,
            q.min,
            q.max,
            qd.max.abs().max(qd.min.abs()),
            tau.mean,
            tau.std,
            100.0 * s.standstill_fraction[j]
        );
    }
}
