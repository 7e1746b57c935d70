//! Hostile and random inputs to every loader of the crate: training configurations, the
//! training call itself, CSV data sets and safetensors model files. Each ends in a typed
//! error naming the file and the field (or tensor), or in a valid result; never in a panic or
//! an allocation of a claimed size.
//!
//! - `hostile_corpus`: the fuzz campaign's cases (issue 15) and their neighbours;
//! - `training_that_diverges_is_an_error`: a run that blows up is `Diverged`, not a model;
//! - property tests (256 cases each by default, `PROPTEST_CASES` to change) over mutated
//!   configurations, CSV text, random bytes, mutated model files and mutated metadata;
//! - on Linux the corpus runs again in a child process under `setrlimit(RLIMIT_AS)` = 1 GiB,
//!   where an allocation of a claimed size aborts the child.

mod common;

use std::sync::OnceLock;

use common::parts;
use proptest::prelude::*;
use tg_calibration::{
    limits, AnyBiasModel, BiasKind, CalibrationError, FreeMotionDataset, Mlp, NoBias, Optimizer,
    TrainConfig, Trainer,
};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

fn sets() -> &'static (FreeMotionDataset, FreeMotionDataset) {
    static SETS: OnceLock<(FreeMotionDataset, FreeMotionDataset)> = OnceLock::new();
    SETS.get_or_init(|| {
        let all = free_motion(&Robot::mico(), &SyntheticBias::mico_like(), 400, 0.01, 3).unwrap();
        all.split(0.25, 50, 0).unwrap()
    })
}

fn run(kind: BiasKind, cfg: &TrainConfig) -> Result<AnyBiasModel, CalibrationError> {
    let (tr, va) = sets();
    let robot = Robot::mico();
    train_to_end(kind, tr, va, cfg, Some(&robot)).map(|(m, _)| m)
}

/// Small valid model files of the kinds with tensors.
fn model_bytes() -> &'static [(BiasKind, Vec<u8>)] {
    static FILES: OnceLock<Vec<(BiasKind, Vec<u8>)>> = OnceLock::new();
    FILES.get_or_init(|| {
        let cfg = TrainConfig {
            epochs: 1,
            paper_hidden: vec![4],
            full_state_hidden: vec![4],
            residual_hidden: vec![4],
            residual_members: 2,
            residual_epochs: 1,
            ..TrainConfig::default()
        };
        [
            BiasKind::None,
            BiasKind::PaperMlp,
            BiasKind::FullStateMlp,
            BiasKind::ModelBased,
            BiasKind::ResidualMlp,
        ]
        .into_iter()
        .map(|k| (k, run(k, &cfg).unwrap().to_bytes().unwrap()))
        .collect()
    })
}

fn bytes_of(kind: BiasKind) -> Vec<u8> {
    model_bytes()
        .iter()
        .find(|(k, _)| *k == kind)
        .unwrap()
        .1
        .clone()
}

fn with_meta(kind: BiasKind, key: &str, value: &str) -> Vec<u8> {
    let mut p = parts(&bytes_of(kind));
    p.meta.insert(key.into(), value.into());
    p.bytes()
}

fn config_err(text: &str) -> Result<TrainConfig, CalibrationError> {
    TrainConfig::from_toml_str(text, "hostile.toml")
}

/// A CSV of `rows` samples of one joint, with q set by `q`.
fn csv(rows: usize, q: impl Fn(usize) -> String) -> String {
    let mut s = String::from("t,q1,qd1,tau1\n");
    for k in 0..rows {
        s.push_str(&format!(
            "{},{},{},{}\n",
            k as f64 * 1e-3,
            q(k),
            0.1 * ((k as f64) * 0.01).cos(),
            0.2
        ));
    }
    s
}

/// One hostile case: its name and whether it ended as it must.
type Case = (&'static str, Box<dyn Fn() -> Result<(), String>>);

fn expect<T: std::fmt::Debug>(
    r: Result<T, CalibrationError>,
    ok: impl Fn(&CalibrationError) -> bool,
) -> Result<(), String> {
    match r {
        Err(e) if ok(&e) => Ok(()),
        other => Err(format!("{other:?}")),
    }
}

fn names(e: &CalibrationError, words: &[&str]) -> bool {
    let s = e.to_string();
    words.iter().all(|w| s.contains(w))
}

fn corpus() -> Vec<Case> {
    let big = usize::MAX / 2;
    vec![
        // Training configurations: sizes taken on trust.
        (
            "config batch_size = 1e9",
            Box::new(|| {
                expect(config_err("batch_size = 1000000000"), |e| {
                    matches!(
                        e,
                        CalibrationError::InvalidConfigFile {
                            field: "batch_size",
                            ..
                        }
                    ) && names(e, &["hostile.toml", "batch_size"])
                })
            }),
        ),
        (
            "config hidden = [2^40]",
            Box::new(|| {
                expect(config_err("paper_hidden = [1099511627776]"), |e| {
                    names(e, &["hostile.toml", "paper_hidden"])
                })
            }),
        ),
        (
            "config hidden near i64::MAX",
            Box::new(|| {
                expect(
                    config_err("full_state_hidden = [9223372036854775807, 2]"),
                    |e| names(e, &["hostile.toml", "full_state_hidden"]),
                )
            }),
        ),
        (
            "config 100 hidden layers",
            Box::new(|| {
                let h = vec!["4"; 100].join(", ");
                expect(config_err(&format!("residual_hidden = [{h}]")), |e| {
                    names(e, &["hostile.toml", "residual_hidden"])
                })
            }),
        ),
        (
            "config negative epochs",
            Box::new(|| {
                expect(config_err("epochs = -1"), |e| {
                    matches!(e, CalibrationError::ConfigSyntax { .. })
                        && names(e, &["hostile.toml", "epochs"])
                })
            }),
        ),
        (
            "config epochs = 1e12",
            Box::new(|| {
                expect(config_err("epochs = 1000000000000"), |e| {
                    names(e, &["hostile.toml", "epochs"])
                })
            }),
        ),
        (
            "config members = 1e9",
            Box::new(|| {
                expect(config_err("residual_members = 1000000000"), |e| {
                    names(e, &["hostile.toml", "residual_members"])
                })
            }),
        ),
        (
            "config adam lr = 1e6",
            Box::new(|| {
                expect(
                    config_err("optimizer = { kind = \"adam\", lr = 1e6 }"),
                    |e| names(e, &["hostile.toml", "optimizer.lr"]),
                )
            }),
        ),
        (
            "config sgd lr = nan",
            Box::new(|| {
                expect(
                    config_err("optimizer = { kind = \"sgd\", lr = nan }"),
                    |e| names(e, &["hostile.toml", "optimizer.lr"]),
                )
            }),
        ),
        // The same through the training call (what BiasModel.train reaches).
        (
            "train batch_size = 1e9",
            Box::new(|| {
                let cfg = TrainConfig {
                    batch_size: 1_000_000_000,
                    ..TrainConfig::default()
                };
                expect(run(BiasKind::PaperMlp, &cfg), |e| names(e, &["batch_size"]))
            }),
        ),
        (
            "train hidden = [2^40]",
            Box::new(|| {
                let cfg = TrainConfig {
                    paper_hidden: vec![1 << 40],
                    ..TrainConfig::default()
                };
                expect(run(BiasKind::PaperMlp, &cfg), |e| {
                    names(e, &["paper_hidden"])
                })
            }),
        ),
        (
            "train hidden near usize::MAX",
            Box::new(move || {
                let cfg = TrainConfig {
                    full_state_hidden: vec![big, big],
                    ..TrainConfig::default()
                };
                expect(run(BiasKind::FullStateMlp, &cfg), |e| {
                    names(e, &["full_state_hidden"])
                })
            }),
        ),
        (
            "train residual batch 2^40",
            Box::new(|| {
                let cfg = TrainConfig {
                    residual_batch_size: 1 << 40,
                    ..TrainConfig::default()
                };
                expect(run(BiasKind::ResidualMlp, &cfg), |e| {
                    names(e, &["residual_batch_size"])
                })
            }),
        ),
        (
            "train adam lr = 1e6",
            Box::new(|| {
                let cfg = TrainConfig {
                    optimizer: Optimizer::adam(1e6),
                    ..TrainConfig::default()
                };
                expect(run(BiasKind::PaperMlp, &cfg), |e| {
                    names(e, &["optimizer.lr"])
                })
            }),
        ),
        // A network of widths within the limit but too many parameters in all.
        (
            "mlp 4096 x 4096",
            Box::new(|| {
                expect(Mlp::zeros(&[4096, 4096, 4096]), |e| {
                    names(e, &["layers", "parameters"])
                })
            }),
        ),
        (
            "mlp width near usize::MAX",
            Box::new(move || expect(Mlp::new(&[2, big, 1], 0), |e| names(e, &["layers"]))),
        ),
        (
            "trainer batch x widths",
            Box::new(|| {
                let mlp = Mlp::new(&[64, 4096, 64], 0).unwrap();
                expect(Trainer::new(&mlp, Optimizer::default(), 60_000, 0), |e| {
                    names(e, &["batch_size"])
                })
            }),
        ),
        (
            "no-bias dof 2^40",
            Box::new(|| expect(NoBias::with_dof(1 << 40), |e| names(e, &["dof"]))),
        ),
        // Data sets.
        (
            "csv every q = 1e308",
            Box::new(|| {
                let text = csv(50, |_| "1e308".into());
                expect(
                    FreeMotionDataset::read_csv(text.as_bytes(), "big.csv"),
                    |e| {
                        matches!(e, CalibrationError::Csv { line: 2, column, .. } if column == "q1")
                            && names(e, &["big.csv"])
                    },
                )
            }),
        ),
        (
            "csv qd = 1e6",
            Box::new(|| {
                let text = "t,q1,qd1,tau1\n0,0.1,1e6,0.2\n";
                expect(
                    FreeMotionDataset::read_csv(text.as_bytes(), "fast.csv"),
                    |e| matches!(e, CalibrationError::Csv { column, .. } if column == "qd1"),
                )
            }),
        ),
        (
            "csv 65 joints",
            Box::new(|| {
                let header: Vec<String> = std::iter::once("t".to_string())
                    .chain(
                        (1..=65)
                            .flat_map(|j| [format!("q{j}"), format!("qd{j}"), format!("tau{j}")]),
                    )
                    .collect();
                let text = header.join(",") + "\n";
                expect(
                    FreeMotionDataset::read_csv(text.as_bytes(), "wide.csv"),
                    |e| matches!(e, CalibrationError::Csv { .. }) && names(e, &["wide.csv", "64"]),
                )
            }),
        ),
        (
            "csv header of 100 000 joints, longer than a line may be",
            Box::new(|| {
                let header: Vec<String> = std::iter::once("t".to_string())
                    .chain(
                        (1..=100_000)
                            .flat_map(|j| [format!("q{j}"), format!("qd{j}"), format!("tau{j}")]),
                    )
                    .collect();
                let text = header.join(",") + "\n";
                expect(
                    FreeMotionDataset::read_csv(text.as_bytes(), "wide.csv"),
                    |e| {
                        matches!(e, CalibrationError::Csv { .. })
                            && names(e, &["wide.csv", "longer than 65536 bytes"])
                    },
                )
            }),
        ),
        (
            "columns tau = -1e300",
            Box::new(|| {
                expect(
                    FreeMotionDataset::from_columns(
                        1,
                        vec![0.0],
                        vec![0.0],
                        vec![0.0],
                        vec![-1e300],
                    ),
                    |e| matches!(e, CalibrationError::OutOfRange { field: "tau", .. }),
                )
            }),
        ),
        (
            "split: the message states the check",
            Box::new(|| {
                // 999 rows and blocks of 1000: one block, refused, and the message says 1001.
                let data = FreeMotionDataset::read_csv(
                    csv(999, |k| format!("{}", k as f64 * 1e-3)).as_bytes(),
                    "short.csv",
                )
                .map_err(|e| e.to_string())?;
                match data.split(0.2, 1000, 0) {
                    Err(CalibrationError::NotEnoughData {
                        needed: 1001,
                        actual: 999,
                        ..
                    }) => {}
                    other => return Err(format!("{other:?}")),
                }
                // Exactly what the message says is enough.
                let data = FreeMotionDataset::read_csv(
                    csv(1001, |k| format!("{}", k as f64 * 1e-3)).as_bytes(),
                    "ok.csv",
                )
                .map_err(|e| e.to_string())?;
                data.split(0.2, 1000, 0)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }),
        ),
        // Model files whose metadata claims sizes the tensors do not back.
        (
            "model layers [2,1e9,1]",
            Box::new(|| {
                let b = with_meta(BiasKind::PaperMlp, "layers", "[2,1000000000,1]");
                expect(AnyBiasModel::from_bytes(&b), |e| {
                    names(e, &["<memory>", "layers"])
                })
            }),
        ),
        (
            "model layers [2,4000,1] (within limits, not in the tensors)",
            Box::new(|| {
                let b = with_meta(BiasKind::PaperMlp, "layers", "[2,4000,1]");
                expect(AnyBiasModel::from_bytes(&b), |e| {
                    matches!(e, CalibrationError::ShapeMismatch { .. })
                })
            }),
        ),
        (
            "model layers with 18 hidden layers",
            Box::new(|| {
                let b = with_meta(
                    BiasKind::FullStateMlp,
                    "layers",
                    &format!("[18,{}6]", "4,".repeat(18)),
                );
                expect(AnyBiasModel::from_bytes(&b), |e| names(e, &["layers"]))
            }),
        ),
        (
            "model layers near u64::MAX",
            Box::new(|| {
                let b = with_meta(BiasKind::PaperMlp, "layers", "[2,18446744073709551615,1]");
                expect(AnyBiasModel::from_bytes(&b), |e| names(e, &["layers"]))
            }),
        ),
        (
            "model dof 2^40",
            Box::new(|| {
                let b = with_meta(BiasKind::PaperMlp, "dof", "1099511627776");
                expect(AnyBiasModel::from_bytes(&b), |e| names(e, &["dof"]))
            }),
        ),
        (
            "model members 1e9",
            Box::new(|| {
                let b = with_meta(BiasKind::ResidualMlp, "members", "1000000000");
                expect(AnyBiasModel::from_bytes(&b), |e| names(e, &["members"]))
            }),
        ),
        (
            "model kind none with tensors",
            Box::new(|| {
                let mut p = parts(&bytes_of(BiasKind::PaperMlp));
                p.meta.insert("kind".into(), "none".into());
                expect(
                    AnyBiasModel::from_bytes(&p.bytes()),
                    |e| matches!(e, CalibrationError::UnexpectedTensor { kind, .. } if kind == "none"),
                )
            }),
        ),
    ]
}

fn run_corpus() -> Vec<String> {
    corpus()
        .into_iter()
        .filter_map(|(name, case)| case().err().map(|e| format!("{name}: {e}")))
        .collect()
}

#[test]
fn hostile_corpus() {
    let failures = run_corpus();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[cfg(target_os = "linux")]
#[test]
fn hostile_corpus_under_an_address_space_limit() {
    tg_test_support::in_child_under_address_limit(
        "hostile_corpus_under_an_address_space_limit",
        tg_test_support::HOSTILE_ADDRESS_SPACE_BYTES,
        || {
            let failures = run_corpus();
            assert!(failures.is_empty(), "{}", failures.join("\n"));
        },
    );
}

#[test]
fn training_that_diverges_is_an_error() {
    // SGD at the largest accepted rate with heavy momentum on the full-state network: the
    // weights blow up within a few epochs. Whatever the epoch, the run must end in Diverged,
    // never in a model.
    let cfg = TrainConfig {
        epochs: 20,
        optimizer: Optimizer::sgd(limits::MAX_LEARNING_RATE, 0.99),
        full_state_hidden: vec![256, 256],
        ..TrainConfig::default()
    };
    match run(BiasKind::FullStateMlp, &cfg) {
        Err(CalibrationError::Diverged {
            kind,
            epoch,
            message,
        }) => {
            assert_eq!(kind, "full-state-mlp");
            assert!((1..=20).contains(&epoch), "{epoch}");
            assert!(
                message.contains("MSE") || message.contains("loss"),
                "{message}"
            );
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    // The paper's settings on the same data train and stay within the bound.
    let cfg = TrainConfig {
        epochs: 3,
        ..TrainConfig::default()
    };
    run(BiasKind::FullStateMlp, &cfg).unwrap();
}

/// A config value: plausible numbers, boundaries, garbage.
fn config_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        (0i64..100).prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        prop::collection::vec(any::<u32>(), 0..4).prop_map(|v| format!("{v:?}")),
        prop::collection::vec(any::<i64>(), 0..3).prop_map(|v| format!("{v:?}")),
        (any::<f64>(), any::<f64>())
            .prop_map(|(a, b)| format!("{{ kind = \"sgd\", lr = {a:?}, momentum = {b:?} }}")),
        any::<f64>().prop_map(|a| format!("{{ kind = \"adam\", lr = {a:?} }}")),
        Just("\"x\"".to_string()),
        Just("nan".to_string()),
    ]
}

const CONFIG_KEYS: [&str; 14] = [
    "epochs",
    "batch_size",
    "optimizer",
    "seed",
    "paper_hidden",
    "full_state_hidden",
    "residual_hidden",
    "residual_members",
    "residual_epochs",
    "residual_batch_size",
    "residual_gain_holdout",
    "gear_ripple",
    "direction",
    "unknown_key",
];

/// `default` property-test cases, or `PROPTEST_CASES` when set; failures are not persisted
/// (no test writes into the repository).
fn config(default: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(cases)
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// Random training configurations: a typed error naming the file, or a config that
    /// validates and whose networks can be built.
    #[test]
    fn training_configurations(entries in prop::collection::vec((0usize..CONFIG_KEYS.len(), config_value()), 0..5)) {
        let text: String = entries
            .iter()
            .map(|(k, v)| format!("{} = {v}\n", CONFIG_KEYS[*k]))
            .collect();
        match TrainConfig::from_toml_str(&text, "fuzz.toml") {
            Ok(cfg) => {
                prop_assert!(cfg.validate().is_ok());
                for h in [&cfg.paper_hidden, &cfg.full_state_hidden, &cfg.residual_hidden] {
                    let mut sizes = vec![30];
                    sizes.extend(h);
                    sizes.push(6);
                    // Either the network fits the limits, or the error says why.
                    if let Ok(mlp) = Mlp::zeros(&sizes) {
                        let _ = Trainer::new(&mlp, cfg.optimizer, cfg.batch_size, 0);
                    }
                }
            }
            Err(e) => prop_assert!(e.to_string().contains("fuzz.toml"), "{}", e),
        }
    }

    /// Random CSV text built from plausible and hostile cells.
    #[test]
    fn csv_text(rows in prop::collection::vec(prop::collection::vec(
        prop_oneof![
            any::<f64>().prop_map(|v| format!("{v:?}")),
            (-2.0f64..2.0).prop_map(|v| format!("{v}")),
            Just(String::new()),
            Just("1e308".to_string()),
            Just("x".to_string()),
        ], 0..6), 0..8),
        header in prop_oneof![
            Just("t,q1,qd1,tau1".to_string()),
            Just("t,q1,q2,qd1,qd2,tau1,tau2".to_string()),
            Just("q1,t,tau1,qd1".to_string()),
            Just("t,q1,q1,qd1,tau1".to_string()),
            Just("t,q99999999999999999999,qd1,tau1".to_string()),
            ".{0,40}",
        ]) {
        let text = std::iter::once(header)
            .chain(rows.iter().map(|r| r.join(",")))
            .collect::<Vec<_>>()
            .join("\n");
        match FreeMotionDataset::read_csv(text.as_bytes(), "fuzz.csv") {
            Ok(d) => {
                prop_assert!(d.q().iter().all(|v| v.abs() <= limits::MAX_ABS_Q));
                prop_assert!(d.qd().iter().all(|v| v.abs() <= limits::MAX_ABS_QD));
                prop_assert!(d.tau().iter().all(|v| v.abs() <= limits::MAX_ABS_TAU));
            }
            Err(e) => prop_assert!(e.to_string().contains("fuzz.csv"), "{}", e),
        }
    }

    /// Random bytes, and random bytes after a valid 8-byte header length.
    #[test]
    fn random_model_bytes(mut bytes in prop::collection::vec(any::<u8>(), 0..512), claim in any::<u64>()) {
        prop_assert!(AnyBiasModel::from_bytes(&bytes).is_err());
        bytes.splice(0..0, claim.to_le_bytes());
        prop_assert!(AnyBiasModel::from_bytes(&bytes).is_err());
    }

    /// Valid model files with bytes overwritten: a typed error, or a model that predicts
    /// finite values.
    #[test]
    fn mutated_model_files(kind in 0usize..5, edits in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6)) {
        let mut bytes = model_bytes()[kind].1.clone();
        for (at, b) in edits {
            let i = at % bytes.len();
            bytes[i] = b;
        }
        if let Ok(m) = AnyBiasModel::from_bytes(&bytes) {
            use tg_calibration::BiasModel;
            let n = m.dof();
            let mut out = vec![0.0; n];
            // A damaged weight may overflow (a byte edited in an exponent): the checked path then
            // says so, naming the joint, instead of handing back a NaN.
            match m.predict_checked(&vec![0.5; n], &vec![0.1; n], &mut m.workspace(), &mut out) {
                Ok(()) => prop_assert!(out.iter().all(|v| v.is_finite())),
                Err(e) => prop_assert!(
                    matches!(e, tg_calibration::CalibrationError::NonFiniteResult { .. })
                        && e.to_string().contains("of joint"),
                    "{e}"
                ),
            }
        }
    }

    /// Valid model files with one metadata entry replaced by a hostile value.
    #[test]
    fn mutated_metadata(kind in 0usize..5, key in prop_oneof![
            Just("kind"), Just("dof"), Just("layers"), Just("members"), Just("residual_std"),
            Just("aleatoric_std"), Just("joint_names"), Just("direction"), Just("gravity"),
            Just("robot"), Just("format_version"), Just("features"),
        ], value in prop_oneof![
            any::<u64>().prop_map(|v| v.to_string()),
            prop::collection::vec(any::<u64>(), 0..5).prop_map(|v| format!("{v:?}")),
            prop::collection::vec(0u64..70, 0..5).prop_map(|v| format!("{v:?}")),
            prop::collection::vec(any::<f64>(), 0..7).prop_map(|v| format!("{v:?}")),
            Just("none".to_string()), Just("paper-mlp".to_string()), Just("residual-mlp".to_string()),
            Just("external".to_string()), Just("[2,1000000000,1]".to_string()), Just("{".to_string()),
        ]) {
        let b = with_meta(model_bytes()[kind].0, key, &value);
        if let Ok(m) = AnyBiasModel::from_bytes(&b) {
            use tg_calibration::BiasModel;
            prop_assert!(m.dof() <= limits::MAX_DOF);
        }
    }
}

/// How one joint of a degenerate data set moves: its angle at sample k of `len`.
#[derive(Clone, Copy, Debug)]
enum JointMotion {
    /// The same angle throughout.
    Constant(f64),
    /// Zero angle, velocity and torque.
    Zero,
    /// A sine sweep, the velocity its derivative.
    Sweep(f64),
    /// A copy of joint 1's angle and velocity: a rank-deficient combination.
    CopyOfFirst,
    /// A ramp at constant speed in one direction.
    Ramp(f64),
}

/// How the stamps of a degenerate data set run.
#[derive(Clone, Copy, Debug)]
enum Stamps {
    Increasing,
    /// Each stamp twice (a log written twice, row by row).
    Repeated,
    /// Decreasing from the first.
    Decreasing,
    /// Two neighbours swapped at the given fraction of the log.
    Swapped(f64),
}

fn joint_motion() -> impl Strategy<Value = JointMotion> {
    prop_oneof![
        (-3.0f64..3.0).prop_map(JointMotion::Constant),
        Just(JointMotion::Zero),
        (0.01f64..2.0).prop_map(JointMotion::Sweep),
        Just(JointMotion::CopyOfFirst),
        (-0.5f64..0.5).prop_map(JointMotion::Ramp),
    ]
}

fn stamps() -> impl Strategy<Value = Stamps> {
    prop_oneof![
        4 => Just(Stamps::Increasing),
        1 => Just(Stamps::Repeated),
        1 => Just(Stamps::Decreasing),
        1 => (0.0f64..1.0).prop_map(Stamps::Swapped),
    ]
}

/// A six-joint data set of `len` samples (each repeated `repeat` times) from the joints'
/// motions, torques `tau_mode` (0 zero, 1 constant, 2 a function of q) and `stamps`.
fn degenerate_set(
    motions: &[JointMotion],
    len: usize,
    repeat: usize,
    tau_mode: u8,
    stamps: Stamps,
) -> FreeMotionDataset {
    let n = motions.len();
    let rows = len * repeat;
    let (mut q, mut qd, mut tau) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..rows {
        let k = (r / repeat) as f64;
        let mut first = (0.0, 0.0);
        for (j, m) in motions.iter().enumerate() {
            let (a, v) = match *m {
                JointMotion::Constant(c) => (c, 0.0),
                JointMotion::Zero => (0.0, 0.0),
                JointMotion::Sweep(w) => ((w * k * 0.01).sin(), w * (w * k * 0.01).cos()),
                JointMotion::CopyOfFirst => first,
                JointMotion::Ramp(s) => (s * k * 0.01, s),
            };
            if j == 0 {
                first = (a, v);
            }
            q.push(a);
            qd.push(v);
            tau.push(match (tau_mode, m) {
                (_, JointMotion::Zero) | (0, _) => 0.0,
                (1, _) => 0.4,
                _ => 0.3 * a.sin() + 0.1 * v.signum(),
            });
        }
    }
    let mut t: Vec<f64> = (0..rows).map(|r| r as f64 * 1e-3).collect();
    match stamps {
        Stamps::Increasing => {}
        Stamps::Repeated => {
            t = (0..rows)
                .map(|r| (r / repeat.max(2)) as f64 * 1e-3)
                .collect()
        }
        Stamps::Decreasing => t.reverse(),
        Stamps::Swapped(f) if rows >= 2 => {
            let k = ((rows - 2) as f64 * f) as usize;
            t.swap(k, k + 1);
        }
        Stamps::Swapped(_) => {}
    }
    FreeMotionDataset::from_columns(n, t, q, qd, tau).unwrap()
}

const DEGENERATE_KINDS: [BiasKind; 4] = [
    BiasKind::ModelBased,
    BiasKind::PaperMlp,
    BiasKind::FullStateMlp,
    BiasKind::ResidualMlp,
];

proptest! {
    #![proptest_config(config(48))]

    /// Degenerate data sets (constant columns, all zeros, duplicated rows, a joint copying
    /// another, tiny counts, stamps that repeat, decrease or swap): training ends in a typed
    /// error, or in a model whose report is finite and names every joint that does not move.
    #[test]
    fn degenerate_datasets(
        motions in prop::collection::vec(joint_motion(), 6),
        len in 2usize..120,
        repeat in 1usize..4,
        tau_mode in 0u8..3,
        stamps in stamps(),
        kind in 0usize..4,
    ) {
        let kind = DEGENERATE_KINDS[kind];
        let data = degenerate_set(&motions, len, repeat, tau_mode, stamps);
        let Ok((tr, va)) = data.split(0.25, 10, 0) else {
            // Fewer than two blocks: the split's own typed error, nothing to train.
            return Ok(());
        };
        let cfg = TrainConfig {
            epochs: 2,
            paper_hidden: vec![4],
            full_state_hidden: vec![4],
            residual_hidden: vec![4],
            residual_members: 2,
            residual_epochs: 1,
            ..TrainConfig::default()
        };
        match train_to_end(kind, &tr, &va, &cfg, Some(&Robot::mico())) {
            Err(e) => {
                prop_assert!(
                    ["data", "fit"].contains(&e.category()),
                    "{kind:?}: unexpected {e:?}"
                );
                prop_assert!(!e.to_string().is_empty());
                // Unordered stamps are always refused, never trained around (an effort no sensor
                // gives may be the refusal found first).
                let ordered = tr.check_time_order("t").is_ok() && va.check_time_order("v").is_ok();
                prop_assert!(
                    ordered
                        || matches!(
                            e,
                            CalibrationError::TimeNotIncreasing { .. } | CalibrationError::Implausible(_)
                        ),
                    "{e}"
                );
            }
            Ok((model, report)) => {
                prop_assert!(tr.check_time_order("t").is_ok() && va.check_time_order("v").is_ok());
                let mut figures = vec![report.train_seconds, report.total_seconds, report.samples_per_second];
                figures.extend(&report.val_rmse);
                figures.extend(&report.residual_std);
                for e in &report.history {
                    figures.extend([e.train_loss, e.val_mse]);
                    figures.extend(&e.val_rmse);
                }
                prop_assert!(figures.iter().all(|v| v.is_finite()), "{kind:?}: {report:?}");
                use tg_calibration::BiasModel;
                prop_assert!(model.residual_std().iter().all(|s| s.is_finite()));
                let e = tg_calibration::evaluate(model.as_dyn(), &va, Some(&Robot::mico()));
                if let Ok(e) = e {
                    prop_assert!(!e.rms_summary().contains("NaN"));
                }
                // Every joint that does not move in the training set is named.
                for (j, m) in motions.iter().enumerate() {
                    let still = matches!(m, JointMotion::Constant(_) | JointMotion::Zero)
                        || (matches!(m, JointMotion::CopyOfFirst)
                            && matches!(motions[0], JointMotion::Constant(_) | JointMotion::Zero));
                    if still {
                        let label = format!("joint {} ", j + 1);
                        let named = report.warnings.iter().any(|w| w.starts_with(&label) && w.contains("does not move"));
                        prop_assert!(named, "{kind:?}: joint {} unnamed in {:?}", j + 1, report.warnings);
                    }
                }
            }
        }
    }
}

/// Every f64 of a network's file set to 1e300: finite and positive, so the loader takes it,
/// but the first layers overflow. The checked prediction says so, naming a joint, rather than
/// handing Python or a tool a NaN (the property `mutated_model_files` found one such edit).
#[test]
fn a_model_that_overflows_is_an_error_on_the_checked_path() {
    use tg_calibration::BiasModel;
    for kind in [
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
        BiasKind::ResidualMlp,
    ] {
        let mut bytes = bytes_of(kind);
        let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header_len]).unwrap();
        let start = 8 + header_len;
        for (name, t) in header.as_object().unwrap() {
            // The residual model's physical baseline has whole numbers and zeros the loader
            // checks as such; its networks are what overflows.
            if name == "__metadata__" || t["dtype"] != "F64" || name.starts_with("baseline") {
                continue;
            }
            let (a, b) = (
                t["data_offsets"][0].as_u64().unwrap() as usize,
                t["data_offsets"][1].as_u64().unwrap() as usize,
            );
            for v in bytes[start + a..start + b].chunks_exact_mut(8) {
                v.copy_from_slice(&1e300f64.to_le_bytes());
            }
        }
        let m = AnyBiasModel::from_bytes(&bytes).expect("finite, positive values load");
        let n = m.dof();
        let mut out = vec![0.0; n];
        let e = m
            .predict_checked(&vec![0.5; n], &vec![0.1; n], &mut m.workspace(), &mut out)
            .expect_err(&format!("{kind:?}: an overflowing model must not predict"));
        assert!(e.to_string().contains("of joint"), "{kind:?}: {e}");
    }
}
