//! What several subcommands share: argument types, file locations, the training loop with a
//! progress bar, and the figures of a run.

use std::path::{Path, PathBuf};

use super::progress;
use anyhow::Context;
use clap::ValueEnum;
use tg_app::plots::{self, Panel, Series};
use tg_app::{calibrate::calibrate, calibrate::CalibrationRun, grasp::GraspRun, trace::GraspTrace};
use tg_calibration::{BiasKind, FreeMotionDataset, TrainConfig};
use tg_controller::ControllerParams;
use tg_kinematics::Robot;

/// The bundled data directory (`data/` of this repository), so that the defaults work from any
/// working directory.
pub const DATA_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data");

/// A bundled file under `data/`.
pub fn data_file(relative: &str) -> PathBuf {
    Path::new(DATA_DIR).join(relative)
}

/// Calibration modes on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Kind {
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
    /// The simulated sensor's exact deterministic bias: the physical floor (simulation only).
    Oracle,
}

impl Kind {
    /// The calibration crate's kind; `None` for the oracle, which is not a trained model.
    pub fn bias_kind(self) -> Option<BiasKind> {
        match self {
            Kind::None => Some(BiasKind::None),
            Kind::ModelBased => Some(BiasKind::ModelBased),
            Kind::PaperMlp => Some(BiasKind::PaperMlp),
            Kind::FullStateMlp => Some(BiasKind::FullStateMlp),
            Kind::ResidualMlp => Some(BiasKind::ResidualMlp),
            Kind::Oracle => None,
        }
    }
}

/// Control rates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Rate {
    /// 1 kHz, the paper's rate.
    #[value(name = "1000")]
    Khz1,
    /// 100 Hz, the real Mico API's rate.
    #[value(name = "100")]
    Hz100,
}

impl Rate {
    pub fn hz(self) -> u32 {
        match self {
            Rate::Khz1 => 1000,
            Rate::Hz100 => 100,
        }
    }
}

/// A bundled parameter set name or a TOML file.
pub fn load_params(name_or_file: &str) -> anyhow::Result<ControllerParams> {
    tg_app::estimate::load_params(name_or_file)
        .with_context(|| format!("loading controller parameters {name_or_file}"))
}

/// Which timestamps of a ROS log to use (`--time`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, ValueEnum)]
pub enum Time {
    /// The messages' header stamps (the log time when every stamp is zero, which is said).
    #[default]
    Header,
    /// The bag's log (receive) time.
    Log,
}

impl Time {
    pub fn source(self) -> tg_ros::TimeSource {
        match self {
            Time::Header => tg_ros::TimeSource::Header,
            Time::Log => tg_ros::TimeSource::Log,
        }
    }
}

/// Where joint data comes from in a log: `--topic` and `--time`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct LogArgs {
    /// The JointState topic of a ROS 2 bag (e.g. /m1n6s200_driver/out/joint_state); default:
    /// the bag's only sensor_msgs/msg/JointState topic.
    #[arg(long)]
    pub topic: Option<String>,
    /// Timestamps of a ROS log: the messages' header stamps or the bag's log time.
    #[arg(long, value_enum, default_value = "header")]
    pub time: Time,
}

/// Creates the output directory.
pub fn ensure_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))
}

/// The file that marks a folder as one command's outputs, so that another command never mixes
/// its files into it.
pub const RUN_MARKER: &str = ".tactile-grasp-run";

/// Creates (or reuses) `dir` as the output folder of `command`.
///
/// A folder is reused only if it is empty or if the same command wrote it (its [`RUN_MARKER`]
/// names `command`): re-running a command refreshes its own outputs, but a `grasp` never lands
/// among a `demo`'s files, nor in a folder that tactile-grasp did not make.
pub fn claim_out_dir(dir: &Path, command: &str) -> anyhow::Result<()> {
    let marker = dir.join(RUN_MARKER);
    if dir.exists() {
        anyhow::ensure!(
            dir.is_dir(),
            "the output path {} exists and is not a directory",
            dir.display()
        );
        match std::fs::read_to_string(&marker) {
            Ok(text) => {
                let owner = text.trim();
                anyhow::ensure!(
                    owner == command,
                    "{} holds the outputs of a `{owner}` run: `{command}` would mix its files into \
                     them; give another --out",
                    dir.display()
                );
            }
            Err(_) => {
                let mut entries = std::fs::read_dir(dir).with_context(|| {
                    format!("cannot list the output directory {}", dir.display())
                })?;
                anyhow::ensure!(
                    entries.next().is_none(),
                    "the output directory {} is not empty and was not written by tactile-grasp; \
                     give an empty or new --out",
                    dir.display()
                );
            }
        }
    }
    ensure_dir(dir)?;
    std::fs::write(&marker, format!("{command}\n"))
        .with_context(|| format!("cannot write {}", marker.display()))
}

/// Trains `kinds` with one progress bar per kind, the kinds in parallel (one thread each:
/// every trainer is single-threaded, and the machine this targets has two cores).
pub fn train_with_progress(
    kinds: &[BiasKind],
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    quiet: bool,
) -> anyhow::Result<Vec<CalibrationRun>> {
    let robot = Robot::mico();
    let bars = indicatif::MultiProgress::new();
    let results: Vec<anyhow::Result<Vec<CalibrationRun>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = kinds
            .iter()
            .map(|&kind| {
                let bar = bars.add(progress::bar(
                    cfg.epochs as u64,
                    &format!("training {}", kind.name()),
                    quiet,
                ));
                let robot = &robot;
                scope.spawn(move || {
                    let run = calibrate(&[kind], train_set, val_set, cfg, robot, &mut |e| {
                        bar.set_position(e.epoch as u64);
                        bar.set_message(format!(
                            "training {} (val MSE {:.2e})",
                            kind.name(),
                            e.val_mse
                        ));
                    });
                    bar.finish_and_clear();
                    Ok(run?)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a training thread panicked")))
            })
            .collect()
    });
    let mut runs = Vec::new();
    for r in results {
        runs.append(&mut r?);
    }
    Ok(runs)
}

/// The paper's Figs. 9-10: estimated (and true, dashed) hand forces and torques with the
/// set-point -1/alpha_vz and the expected tau_z marked.
pub fn grasp_profiles(
    path: &Path,
    run: &GraspRun,
    params: &ControllerParams,
    title: &str,
) -> anyhow::Result<()> {
    let tr: &GraspTrace = &run.trace;
    let series = |k: usize, label: &str, truth: bool| Series {
        label: label.to_string(),
        points: tr
            .t
            .iter()
            .zip(if truth {
                &tr.wrench_true
            } else {
                &tr.wrench_estimated
            })
            .map(|(t, w)| (*t, w[k]))
            .collect(),
        dashed: truth,
    };
    let mut markers = Vec::new();
    if let Some(t) = run.outcome.detected_contact_time_s {
        markers.push((t, "contact".to_string()));
    }
    if let Some([start, _]) = run.outcome.settled_window_s {
        markers.push((start, "settled".to_string()));
    }
    if let Some(t) = run.outcome.closing_time_s {
        markers.push((t, "closing".to_string()));
    }
    let fz = -1.0 / params.laws.alpha_vz;
    let tau_z = params.laws.beta_wz * fz;
    let force = Panel {
        title: "hand-frame force (estimated; true dashed)".into(),
        y_label: "force [N]".into(),
        series: vec![
            series(0, "f_x", false),
            series(1, "f_y", false),
            series(2, "f_z", false),
            series(0, "f_x true", true),
            series(1, "f_y true", true),
            series(2, "f_z true", true),
        ],
        references: vec![(fz, format!("-1/alpha_vz = {fz:.2} N"))],
        markers: markers.clone(),
    };
    let torque = Panel {
        title: "hand-frame torque (estimated; true dashed)".into(),
        y_label: "torque [N m]".into(),
        series: vec![
            series(3, "tau_x", false),
            series(4, "tau_y", false),
            series(5, "tau_z", false),
            series(3, "tau_x true", true),
            series(4, "tau_y true", true),
            series(5, "tau_z true", true),
        ],
        references: vec![(
            -tau_z,
            format!("tau_z = -beta_wz f_z = {:+.4} N m (reaction)", -tau_z),
        )],
        markers,
    };
    plots::profiles(path, &[force, torque], title)?;
    Ok(())
}

/// Validation blocks of contiguous samples (0.5 s at 1 kHz): neighbouring samples are nearly
/// equal, so a per-sample split would leak the training data into the validation score.
pub const SPLIT_BLOCK: usize = 500;

/// Loads free-motion data from a CSV (`t,q1..q6,qd1..qd6,tau1..tau6`), a recording of this
/// project, or a ROS 2 bag (an MCAP file or a rosbag2 directory) of JointState messages, which
/// is told by its content, never by its extension alone: a ROS 1 `.bag` or a sqlite3 bag is an
/// error with its conversion command.
pub fn load_dataset(
    path: &Path,
    log: &LogArgs,
    cancel: &tg_app::Cancel,
) -> anyhow::Result<FreeMotionDataset> {
    match tg_ros::detect(path)? {
        tg_ros::LogFormat::Other => {
            if log.topic.is_some() {
                anyhow::bail!(
                    "--topic {} needs an MCAP file or a rosbag2 directory; {} is neither (a CSV?)",
                    log.topic.as_deref().unwrap_or_default(),
                    path.display()
                );
            }
            Ok(FreeMotionDataset::load_csv(path)?)
        }
        _ => {
            let joint_log = read_log(path, log, cancel)?;
            let c = joint_log.samples;
            let dof = c.dof();
            Ok(FreeMotionDataset::from_columns(dof, c.t, c.q, c.qd, c.tau)?
                .with_joint_names(c.joint_names)?)
        }
    }
}

/// The Mico's joint samples from a log, with what was chosen said on stderr.
pub fn read_log(
    path: &Path,
    log: &LogArgs,
    cancel: &tg_app::Cancel,
) -> anyhow::Result<tg_ros::JointLog> {
    let joint_log = tg_app::estimate::read_joint_log_cancellable(
        path,
        log.topic.as_deref(),
        log.time.source(),
        cancel,
    )?;
    eprintln!(
        "{}: topic {} ({}), {} samples, {} time{}",
        path.display(),
        joint_log.topic,
        joint_log.schema_name,
        joint_log.samples.len(),
        joint_log.time_used.name(),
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
    Ok(joint_log)
}

/// Per-joint statistics of a data set, on stderr.
pub fn print_summary(s: &tg_calibration::DatasetSummary) {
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
