//! Criterion benchmarks of the calibration crate: per-tick inference of every bias model kind
//! and training throughput (time per optimiser step at batch 20, samples per second per epoch).
//!
//! `cargo bench -p tg-calibration --bench calibration -- --warm-up-time 1 --measurement-time 3`
//! Results and the comparison with the PyTorch figures are in `docs/perf/calibration.md`.

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};
use tg_calibration::{
    AnyBiasModel, BiasKind, BiasModel, Direction, FreeMotionDataset, IdentifiedBias, Mlp,
    ModelBasedBias, MotionResidualBias, Normalization, Optimizer, PhysicalParams, ResidualMlpBias,
    Simd, Support, TrainConfig, Trainer,
};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::{step_batch, train_to_end};

fn data(samples: usize) -> (Robot, FreeMotionDataset, FreeMotionDataset) {
    let robot = Robot::mico();
    let all = free_motion(&robot, &SyntheticBias::mico_like(), samples, 0.01, 11).unwrap();
    let (tr, va) = all.split(0.2, 100, 1).unwrap();
    (robot, tr, va)
}

/// The model with a gear ripple of order 9 on every joint of its baseline, the most a fitted
/// baseline evaluates per tick: 2000 synthetic samples are too few for the fit to choose orders.
fn with_ripple_on_every_joint(model: AnyBiasModel) -> AnyBiasModel {
    let rippled = |b: &ModelBasedBias| {
        let n = b.params().dof();
        let params = PhysicalParams {
            ripple_order: vec![9.0; n],
            ripple_sin: vec![0.02; n],
            ripple_cos: vec![0.01; n],
            ..b.params().clone()
        };
        ModelBasedBias::new(b.robot(), params, b.direction(), b.residual_std().to_vec()).unwrap()
    };
    match &model {
        AnyBiasModel::ModelBased(m) => rippled(m).into(),
        AnyBiasModel::ResidualMlp(m) => ResidualMlpBias::new(
            rippled(m.baseline()),
            m.members().to_vec(),
            m.input().clone(),
            m.output().clone(),
            m.aleatoric_std().to_vec(),
            m.residual_std().to_vec(),
        )
        .unwrap()
        .into(),
        _ => model,
    }
}

/// `model.predict` on the validation samples in turn, one per iteration.
fn bench_predict(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    model: &AnyBiasModel,
    va: &FreeMotionDataset,
) {
    let mut ws = model.workspace();
    let (mut out, mut k) = ([0.0; 6], 0);
    group.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % va.len();
            model.predict(
                black_box(va.q_row(k)),
                black_box(va.qd_row(k)),
                &mut ws,
                &mut out,
            );
            black_box(out[0])
        })
    });
}

fn inference(c: &mut Criterion) {
    let (robot, tr, va) = data(2000);
    let cfg = TrainConfig {
        epochs: 2,
        residual_epochs: 2,
        ..TrainConfig::default()
    };
    let mut group = c.benchmark_group("inference-6-joint-tick");
    for kind in BiasKind::ALL {
        let (model, _): (AnyBiasModel, _) =
            train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap();
        // The ripple's cost, side by side: the same baseline without it.
        if kind == BiasKind::ModelBased {
            bench_predict(&mut group, "model-based-without-ripple", &model, &va);
        }
        let model = with_ripple_on_every_joint(model);
        bench_predict(&mut group, kind.name(), &model, &va);
        let mut ws = model.workspace();
        let (mut out, mut k) = ([0.0; 6], 0);
        // The whole ensemble with its per-input sigma (the default members and widths).
        if kind == BiasKind::ResidualMlp {
            let mut sigma = [0.0; 6];
            group.bench_function("residual-mlp-predict-with-std", |b| {
                b.iter(|| {
                    k = (k + 1) % va.len();
                    model.predict_with_std(
                        black_box(va.q_row(k)),
                        black_box(va.qd_row(k)),
                        &mut ws,
                        &mut out,
                        &mut sigma,
                    );
                    black_box(sigma[0])
                })
            });
        }
    }
    group.finish();
}

/// One optimiser step at batch 20 for a network of the given widths.
fn step_bench(c: &mut Criterion, group: &str, name: &str, sizes: &[usize], simd: Simd) {
    let mut mlp = Mlp::new(sizes, 1).unwrap();
    let (x, y) = step_batch(sizes, 20);
    let mut trainer = Trainer::new(&mlp, Optimizer::default(), 20, 1)
        .unwrap()
        .with_simd(simd);
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(20));
    g.bench_function(name, |b| {
        b.iter(|| {
            black_box(
                trainer
                    .step(&mut mlp, black_box(&x), black_box(&y))
                    .unwrap(),
            )
        })
    });
    g.finish();
}

fn training_steps(c: &mut Criterion) {
    step_bench(
        c,
        "train-step-batch20",
        "paper-joint-2-32-32-1",
        &[2, 32, 32, 1],
        Simd::Auto,
    );
    step_bench(
        c,
        "train-step-batch20",
        "full-state-18-64-64-6",
        &[18, 64, 64, 6],
        Simd::Auto,
    );
    // The PyTorch peer's network (performance-peers.md section 5), for a like-for-like ratio.
    step_bench(
        c,
        "train-step-batch20",
        "peer-12-128-128-6",
        &[12, 128, 128, 6],
        Simd::Auto,
    );
    step_bench(
        c,
        "train-step-batch20-no-avx2",
        "peer-12-128-128-6",
        &[12, 128, 128, 6],
        Simd::Baseline,
    );
    step_bench(
        c,
        "train-step-batch20-no-avx2",
        "paper-joint-2-32-32-1",
        &[2, 32, 32, 1],
        Simd::Baseline,
    );
}

/// Whole epochs of the paper setup (6 joint networks, batch 20) through the public `train`.
fn training_epochs(c: &mut Criterion) {
    let (robot, tr, va) = data(12_500);
    let mut g = c.benchmark_group("train-epoch");
    g.sample_size(10);
    for kind in [
        BiasKind::PaperMlp,
        BiasKind::FullStateMlp,
        BiasKind::ModelBased,
    ] {
        let cfg = TrainConfig {
            epochs: 1,
            ..TrainConfig::default()
        };
        g.throughput(Throughput::Elements(tr.len() as u64));
        g.bench_function(format!("{}-{}-samples", kind.name(), tr.len()), |b| {
            b.iter(|| train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap())
        });
    }
    g.finish();
}

/// A 7-joint arm (Panda-like proportions: alternating +-90 degree twists, 0.3-0.4 m links,
/// 0.6-4 kg bodies) as URDF text, for the 7-joint inference figures.
fn seven_joint_urdf() -> String {
    let mut s = String::from("<robot name='arm7'><link name='base'/>");
    for i in 1..=7 {
        let (rpy, z) = if i % 2 == 0 {
            ("1.5708 0 0", 0.0)
        } else {
            ("-1.5708 0 0", 0.33)
        };
        let m = 4.0 - 0.5 * i as f64;
        s += &format!(
            "<link name='l{i}'><inertial><origin xyz='0.01 -0.02 0.05'/><mass value='{m}'/>\
             <inertia ixx='0.02' ixy='0.001' ixz='0' iyy='0.02' iyz='0' izz='0.01'/></inertial></link>\
             <joint name='j{i}' type='revolute'><parent link='{}'/><child link='l{i}'/>\
             <origin xyz='0 0 {z}' rpy='{rpy}'/><axis xyz='0 0 1'/>\
             <limit lower='-2.8' upper='2.8' effort='87' velocity='2.2'/></joint>",
            if i == 1 { "base".to_string() } else { format!("l{}", i - 1) }
        );
    }
    s + "</robot>"
}

/// Per-sample inference of the 7-joint residual models (issue 32: <= 3 us): the residual MLP
/// on (q, qd) and the motion-residual model on (q, qd, qdd) with its sigma, default widths
/// (5 members of one hidden layer of 32).
fn inference_7_joint(c: &mut Criterion) {
    let robot = Robot::from_urdf_str(&seven_joint_urdf(), "base", "l7").unwrap();
    let n = 7;
    let direction = Direction::default();
    let baseline =
        ModelBasedBias::new(&robot, PhysicalParams::nominal(n), direction, vec![0.1; n]).unwrap();
    let members = |inputs: usize| -> Vec<Mlp> {
        (0..5)
            .map(|k| Mlp::new(&[inputs, 32, n], k).unwrap())
            .collect()
    };
    let residual = ResidualMlpBias::new(
        baseline.clone(),
        members(5 * n),
        Normalization::identity(5 * n),
        Normalization::identity(n),
        vec![0.05; n],
        vec![0.06; n],
    )
    .unwrap();
    let identified =
        IdentifiedBias::new(baseline, robot.inertial_parameters(), vec![0.1; n]).unwrap();
    let support = Support {
        lo: vec![-1.0; 3 * n],
        hi: vec![1.0; 3 * n],
        scale: vec![0.5; 3 * n],
        width: 1.0,
    };
    let motion = MotionResidualBias::new(
        identified.clone(),
        members(6 * n),
        Normalization::identity(6 * n),
        Normalization::identity(n),
        vec![0.05; n],
        vec![0.2; n],
        support,
        vec![0.06; n],
    )
    .unwrap();
    let inputs: Vec<[f64; 21]> = (0..997)
        .map(|k| {
            let s = k as f64 * 0.013;
            let mut x = [0.0; 21];
            for j in 0..n {
                x[j] = (s + j as f64).sin();
                x[n + j] = 1.2 * (1.3 * s + j as f64).cos();
                x[2 * n + j] = 0.8 * (0.7 * s - j as f64).sin();
            }
            x
        })
        .collect();
    let mut group = c.benchmark_group("inference-7-joint-sample");
    let residual: AnyBiasModel = residual.into();
    let motion: AnyBiasModel = motion.into();
    let identified: AnyBiasModel = identified.into();
    let (mut out, mut sigma, mut k) = ([0.0; 7], [0.0; 7], 0);
    let mut ws = residual.workspace();
    group.bench_function("residual-mlp-predict-with-std", |b| {
        b.iter(|| {
            k = (k + 1) % inputs.len();
            let x = black_box(&inputs[k]);
            residual.predict_with_std(&x[..7], &x[7..14], &mut ws, &mut out, &mut sigma);
            black_box(sigma[0])
        })
    });
    for (name, model) in [
        ("identified-predict-torques", &identified),
        ("motion-residual-predict-torques-with-std", &motion),
    ] {
        let mut ws = model.workspace();
        group.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % inputs.len();
                let x = black_box(&inputs[k]);
                model.predict_torques_with_std(
                    &x[..7],
                    &x[7..14],
                    &x[14..],
                    &mut ws,
                    None,
                    &mut out,
                    &mut sigma,
                );
                black_box(sigma[0])
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    inference,
    inference_7_joint,
    training_steps,
    training_epochs
);
criterion_main!(benches);
