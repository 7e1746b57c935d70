//! Model and workspace apart: a bias model is only read by a prediction, so one model serves
//! several threads (each with its own workspace) exactly as it serves one; and a workspace made
//! by a model of another shape is refused, by name on the checked path and with NaN (never a
//! panic) on the unchecked one.

use tg_calibration::{
    AnyBiasModel, BiasKind, BiasModel, BiasWorkspace, CalibrationError, Direction,
    FreeMotionDataset, FullStateMlpBias, Mlp, ModelBasedBias, NoBias, Normalization, NormalizedMlp,
    PaperMlpBias, PhysicalParams, ResidualMlpBias, TrainConfig, WorkspaceShape,
};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

fn trained_models() -> (Vec<AnyBiasModel>, FreeMotionDataset) {
    let robot = Robot::mico();
    let data = free_motion(&robot, &SyntheticBias::mico_like(), 800, 0.01, 7).unwrap();
    let (tr, va) = data.split(0.25, 50, 0).unwrap();
    let cfg = TrainConfig {
        epochs: 2,
        residual_epochs: 2,
        ..TrainConfig::default()
    };
    let models = BiasKind::ALL
        .into_iter()
        .map(|kind| train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap().0)
        .collect();
    (models, va)
}

/// The bits of `tau_bias` and `tau_std` at sample `k`, from `predict_with_std`, with `predict`
/// checked to give the same `tau_bias`.
fn sample_bits(
    model: &dyn BiasModel,
    ws: &mut BiasWorkspace,
    data: &FreeMotionDataset,
    k: usize,
) -> Vec<u64> {
    let n = model.dof();
    let (mut b, mut s, mut p) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    model.predict_with_std(data.q_row(k), data.qd_row(k), ws, &mut b, &mut s);
    model.predict(data.q_row(k), data.qd_row(k), ws, &mut p);
    assert_eq!(
        p,
        b,
        "{}: predict and predict_with_std disagree",
        model.kind_name()
    );
    b.iter().chain(&s).map(|v| v.to_bits()).collect()
}

#[test]
fn one_model_shared_by_threads_predicts_bit_for_bit_as_one_thread() {
    const THREADS: usize = 4;
    let (models, data) = trained_models();
    for model in &models {
        // One thread, one workspace, the samples in order.
        let mut ws = model.workspace();
        let single: Vec<Vec<u64>> = (0..data.len())
            .map(|k| sample_bits(model, &mut ws, &data, k))
            .collect();
        // THREADS threads share `&model` (as a trait object: the trait is Sync); each owns a
        // workspace and visits the samples in its own rotated order, so that no workspace has
        // the history of the single-threaded run.
        let shared: &dyn BiasModel = model;
        let per_thread: Vec<Vec<(usize, Vec<u64>)>> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..THREADS)
                .map(|t| {
                    let data = &data;
                    scope.spawn(move || {
                        let mut ws = shared.workspace();
                        let start = t * data.len() / THREADS;
                        (0..data.len())
                            .map(|i| {
                                let k = (start + i) % data.len();
                                (k, sample_bits(shared, &mut ws, data, k))
                            })
                            .collect()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (t, results) in per_thread.iter().enumerate() {
            assert_eq!(results.len(), data.len());
            for (k, bits) in results {
                assert_eq!(
                    bits,
                    &single[*k],
                    "{}: thread {t}, sample {k} differs from the single-threaded run",
                    model.kind_name()
                );
            }
        }
    }
}

#[test]
fn a_fresh_and_a_used_workspace_give_the_same_bits() {
    let (models, data) = trained_models();
    for model in &models {
        let mut used = model.workspace();
        for k in 0..data.len() {
            let again = sample_bits(model, &mut used, &data, k);
            assert_eq!(
                again,
                sample_bits(model, &mut model.workspace(), &data, k),
                "{} at sample {k}",
                model.kind_name()
            );
        }
    }
}

fn full_state(hidden: usize, seed: u64) -> FullStateMlpBias {
    let net = NormalizedMlp {
        mlp: Mlp::new(&[18, hidden, 6], seed).unwrap(),
        input: Normalization::identity(18),
        output: Normalization::identity(6),
    };
    FullStateMlpBias::new(net, Direction::default(), vec![0.01; 6]).unwrap()
}

fn paper(hidden: usize) -> PaperMlpBias {
    let nets = (0..6)
        .map(|j| NormalizedMlp {
            mlp: Mlp::new(&[2, hidden, 1], j).unwrap(),
            input: Normalization::identity(2),
            output: Normalization::identity(1),
        })
        .collect();
    PaperMlpBias::new(nets, Direction::default(), vec![0.01; 6]).unwrap()
}

fn baseline(robot: &Robot) -> ModelBasedBias {
    ModelBasedBias::new(
        robot,
        PhysicalParams::nominal(robot.dof()),
        Direction::default(),
        vec![0.01; robot.dof()],
    )
    .unwrap()
}

fn residual(robot: &Robot, members: u64) -> ResidualMlpBias {
    let members = (0..members)
        .map(|m| Mlp::new(&[30, 8, 6], m).unwrap())
        .collect();
    ResidualMlpBias::new(
        baseline(robot),
        members,
        Normalization::identity(30),
        Normalization::identity(6),
        vec![0.01; 6],
        vec![0.02; 6],
    )
    .unwrap()
}

/// `model` refuses `ws` with a `WorkspaceMismatch` naming `what`, on every checked call, and
/// predicts NaN on the unchecked ones.
fn assert_refused(model: &dyn BiasModel, mut ws: BiasWorkspace, what: &str) {
    let name = model.kind_name();
    let err = model.check_workspace(&ws).unwrap_err();
    match &err {
        CalibrationError::WorkspaceMismatch { what: w, .. } => {
            assert_eq!(*w, what, "{name}: {err}")
        }
        other => panic!("{name}: expected WorkspaceMismatch, got {other:?}"),
    }
    let message = err.to_string();
    assert!(
        message.contains(&format!("mismatch in {what}"))
            && message.contains(&model.workspace_shape().to_string())
            && message.contains(&ws.shape().to_string()),
        "{message}"
    );
    assert_eq!(err.category(), "data");
    let (q, qd) = ([3.0; 6], [0.1; 6]);
    let (mut b, mut s) = ([0.0; 6], [0.0; 6]);
    let checked = model.predict_checked(&q, &qd, &mut ws, &mut b);
    assert!(
        matches!(checked, Err(CalibrationError::WorkspaceMismatch { .. })),
        "{name}: {checked:?}"
    );
    let checked = model.predict_with_std_checked(&q, &qd, &mut ws, &mut b, &mut s);
    assert!(
        matches!(checked, Err(CalibrationError::WorkspaceMismatch { .. })),
        "{name}: {checked:?}"
    );
    // The unchecked 1 kHz path: no panic, no value from the foreign buffers, NaN instead (the
    // controller faults on it).
    model.predict(&q, &qd, &mut ws, &mut b);
    assert!(b.iter().all(|v| v.is_nan()), "{name}: {b:?}");
    b = [0.0; 6];
    model.predict_with_std(&q, &qd, &mut ws, &mut b, &mut s);
    assert!(b.iter().all(|v| v.is_nan()), "{name}: {b:?}");
}

#[test]
fn a_workspace_of_another_shape_is_refused_with_a_typed_error_naming_the_difference() {
    let robot = Robot::mico();
    let full = full_state(16, 1);
    // Kind: a model of another kind with the same joint count.
    assert_refused(&full, paper(16).workspace(), "kind");
    assert_refused(&full, NoBias::new(vec![0.0; 6]).workspace(), "kind");
    assert_refused(&NoBias::new(vec![0.0; 6]), full.workspace(), "kind");
    assert_refused(&baseline(&robot), residual(&robot, 2).workspace(), "kind");
    // Dof.
    assert_refused(
        &NoBias::new(vec![0.0; 6]),
        NoBias::new(vec![0.0; 7]).workspace(),
        "dof",
    );
    // Layer widths.
    assert_refused(&full, full_state(32, 1).workspace(), "layer widths");
    assert_refused(&paper(16), paper(8).workspace(), "layer widths");
    // Ensemble size.
    assert_refused(
        &residual(&robot, 3),
        residual(&robot, 2).workspace(),
        "number of networks",
    );
    // A workspace of the right shape without its kinematics part (made without a robot).
    let model = baseline(&robot);
    let no_robot = BiasWorkspace::new(model.workspace_shape().clone(), None);
    assert!(!no_robot.shape().kinematics());
    assert_refused(&model, no_robot, "kinematics workspace");
    let res = residual(&robot, 2);
    let wrong_robot = BiasWorkspace::new(
        res.workspace_shape().clone(),
        Some(&Robot::mico().with_gravity(Default::default())),
    );
    // Any robot of the model's dof serves (the kinematics workspace depends on the dof only).
    assert!(res.check_workspace(&wrong_robot).is_ok());
    // A hand-made shape that claims the model's kind and widths but a shorter buffer.
    let short = WorkspaceShape::new("full-state-mlp", 6)
        .with_buffer(3)
        .with_network(&[18, 16, 6]);
    assert_refused(&full, BiasWorkspace::new(short, None), "buffer length");
}

#[test]
fn models_of_one_shape_share_a_workspace() {
    let (a, b) = (full_state(16, 1), full_state(16, 2));
    assert_eq!(a.workspace_shape(), b.workspace_shape());
    let mut ws = a.workspace();
    b.check_workspace(&ws).unwrap();
    let (q, qd) = ([3.0; 6], [0.1; 6]);
    let (mut ya, mut yb, mut yb_own) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    a.predict_checked(&q, &qd, &mut ws, &mut ya).unwrap();
    b.predict_checked(&q, &qd, &mut ws, &mut yb).unwrap();
    b.predict(&q, &qd, &mut b.workspace(), &mut yb_own);
    assert_eq!(yb, yb_own);
    assert_ne!(ya, yb, "other weights, other prediction");
    assert_eq!(
        a.workspace_shape().to_string(),
        "full-state-mlp model of 6 joints, 1 network of widths [18, 16, 6]"
    );
    assert_eq!(
        paper(4).workspace_shape().to_string(),
        "paper-mlp model of 6 joints, 6 networks of widths [2, 4, 1]"
    );
}

#[test]
fn the_trait_is_object_safe_and_boxes_share_across_threads() {
    let robot = Robot::mico();
    let boxed: Vec<Box<dyn BiasModel>> = vec![
        Box::new(NoBias::new(vec![0.0; 6])),
        Box::new(baseline(&robot)),
        Box::new(residual(&robot, 2)),
    ];
    let (q, qd) = ([3.0; 6], [0.1; 6]);
    std::thread::scope(|scope| {
        for model in &boxed {
            let model: &dyn BiasModel = model.as_ref();
            scope.spawn(move || {
                let mut ws = model.workspace();
                let mut b = [0.0; 6];
                model.predict_checked(&q, &qd, &mut ws, &mut b).unwrap();
                assert!(b.iter().all(|v| v.is_finite()));
            });
        }
    });
}
