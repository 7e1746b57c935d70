//! `tactile-grasp evaluate`: a bias model on a free-motion log, as `evaluation.json`.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use tg_app::evaluate::{
    evaluate_log, urdf_only_model, write_evaluation, EvaluateConfig, Inertia, DEFAULT_DAMPING,
};

use super::holdout_args::HoldoutArgs;
use super::shared::{self, ArmArgs};

/// Which samples of the log are scored (`--subset`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, ValueEnum)]
pub(crate) enum Subset {
    /// Every sample.
    #[default]
    All,
    /// The held-out samples of `train` (--validation, --holdout, --block-seconds as given to it).
    Validation,
    /// The samples `train` fitted on.
    Training,
}

#[derive(Debug, Args)]
pub(crate) struct EvaluateArgs {
    /// The bias model (safetensors from `tactile-grasp train`), or `urdf`: the robot alone
    /// (the URDF's rigid-body torque, no fitted term; needs --urdf and --tip).
    #[arg(long)]
    pub(crate) model: PathBuf,
    /// The free-motion log: a CSV (`t,q1..qN,qd1..qdN,tau1..tauN`), a Franka folder of Gaz et
    /// al. 2019, a FloBaRoID `.npz`, a recording or a ROS 2 bag of JointState.
    #[arg(long)]
    pub(crate) data: PathBuf,
    #[command(flatten)]
    pub(crate) log: shared::LogArgs,
    /// Output folder: evaluation.json.
    #[arg(long)]
    pub(crate) out: PathBuf,
    #[command(flatten)]
    pub(crate) arm: ArmArgs,
    /// lambda of the hand wrench (J J^T + lambda^2 I)^-1 J r of the torque residual r.
    #[arg(long, default_value_t = DEFAULT_DAMPING)]
    pub(crate) damping: f64,
    /// Cutoff of the first-order low-pass of the low-passed hand wrench, Hz (0: none); default
    /// the estimator's own (`estimator.low_pass_hz` of the default parameters, 20 Hz).
    #[arg(long)]
    pub(crate) low_pass_hz: Option<f64>,
    /// Which samples are scored.
    #[arg(long, value_enum, default_value = "all")]
    pub(crate) subset: Subset,
    #[command(flatten)]
    pub(crate) holdout: HoldoutArgs,
    /// The robot's motion torque added to the model's output: `mass` M(q) qdd (what training
    /// takes out), `rigid-body` M(q) qdd + C(q, qd) qd, `none` (a model trained with
    /// `remove_inertia = false`); `auto`: rigid-body for `--model urdf`, else mass.
    #[arg(long, value_enum, default_value = "auto")]
    pub(crate) inertia: InertiaArg,
}

/// `--inertia`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, ValueEnum)]
pub(crate) enum InertiaArg {
    /// rigid-body for `--model urdf`, mass for a trained model.
    #[default]
    Auto,
    /// M(q) qdd.
    Mass,
    /// M(q) qdd + C(q, qd) qd.
    RigidBody,
    /// Nothing.
    None,
}

pub(crate) fn run(args: EvaluateArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let urdf_only = args.model.as_os_str() == "urdf";
    // The model, and the robot: the one the model stores (checked against --urdf when both are
    // there), else --urdf, else the bundled Mico (as `estimate`).
    let (model, robot) = if urdf_only {
        if !args.arm.is_given() {
            anyhow::bail!(
                "--model urdf scores the robot alone: give it with --urdf PATH --tip LINK"
            );
        }
        let robot = args.arm.robot()?;
        (urdf_only_model(&robot)?, robot)
    } else {
        shared::model_and_robot(&args.model, &args.arm)
            .with_context(|| format!("loading the model {}", args.model.display()))?
    };
    tg_app::output::claim_out_dir(&args.out, "evaluate")?;
    let file = args.out.join(tg_app::evaluate::EVALUATION_FILE);
    tg_app::output::check_out_file(
        &file,
        "the evaluation",
        &[
            (args.data.as_path(), "the log given with --data"),
            (args.model.as_path(), "the model given with --model"),
        ],
    )?;
    let dataset = shared::load_dataset(&args.data, &args.log, &robot, cancel)?;
    let holdout = args.holdout.holdout();
    let (data, part) = match args.subset {
        Subset::All => (dataset, "all".to_string()),
        Subset::Validation => (
            holdout.split(&dataset)?.1,
            format!("validation: {}", holdout.describe()),
        ),
        Subset::Training => (
            holdout.split(&dataset)?.0,
            format!("training: the complement of {}", holdout.describe()),
        ),
    };
    let cfg = EvaluateConfig {
        damping: args.damping,
        inertia: match args.inertia {
            InertiaArg::Auto if urdf_only => Inertia::RigidBody,
            InertiaArg::Auto | InertiaArg::Mass => Inertia::Mass,
            InertiaArg::RigidBody => Inertia::RigidBody,
            InertiaArg::None => Inertia::None,
        },
        data_label: format!("{} ({part})", args.data.display()),
        low_pass_hz: args
            .low_pass_hz
            .unwrap_or_else(tg_app::evaluate::default_low_pass_hz),
    };
    let kind = if urdf_only {
        "urdf".to_string()
    } else {
        model.kind().name().to_string()
    };
    let evaluation = evaluate_log(&model, &kind, &data, &robot, &cfg)
        .with_context(|| format!("evaluating on {}", args.data.display()))?;
    let path = write_evaluation(&args.out, &evaluation)?;
    print!("{}", evaluation.summary());
    if !quiet {
        eprintln!("written to {}", path.display());
    }
    Ok(())
}
