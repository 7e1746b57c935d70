//! One full control tick (bias model, estimator, laws, closing, joint-velocity mapping) and its
//! parts. Run: `cargo bench -p tg-controller --bench controller -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use tg_calibration::{
    BiasModel, BiasWorkspace, Direction, Mlp, ModelBasedBias, NoBias, Normalization,
    PhysicalParams, ResidualMlpBias, WorkspaceShape,
};
use tg_controller::{
    ClosingRule, Command, ControllerParams, JointVelocityMapper, MomentumObserver, MotionModel,
    SensorSample, TactileController, TactileEstimator, TactileLaws, DEFAULT_OBSERVER_GAIN,
};
use tg_kinematics::nalgebra::Vector6;
use tg_kinematics::{Damping, Frame, Robot};

const Q0: [f64; 6] = [4.8, 3.3, 1.3, 4.2, 1.4, 1.3];

/// A stand-in with the cost of the calibration crate's full-state MLP: 18 inputs (q, qd, a
/// direction feature per joint), ReLU hidden layers 64 and 64, 6 outputs, f64; its two
/// activation buffers live in the workspace.
#[derive(Debug)]
struct MlpStandIn {
    sizes: [usize; 4],
    weights: Vec<Vec<f64>>,
    biases: Vec<Vec<f64>>,
    residual_std: Vec<f64>,
    shape: WorkspaceShape,
}

impl MlpStandIn {
    fn new() -> Self {
        let sizes = [18, 64, 64, 6];
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let weights = (0..3)
            .map(|l| (0..sizes[l] * sizes[l + 1]).map(|_| next() * 0.3).collect())
            .collect();
        let biases = (0..3)
            .map(|l| (0..sizes[l + 1]).map(|_| next() * 0.1).collect())
            .collect();
        MlpStandIn {
            sizes,
            weights,
            biases,
            residual_std: vec![0.05; 6],
            shape: WorkspaceShape::new("mlp-stand-in", 6)
                .with_buffer(2 * 64)
                .with_network(&sizes),
        }
    }
}

/// y = act(W x + b), with four partial sums per row so the compiler vectorises the dot product
/// (an optimised inference kernel, not a naive one).
fn layer(w: &[f64], b: &[f64], x: &[f64], y: &mut [f64], relu: bool) {
    for (o, yo) in y.iter_mut().enumerate() {
        let row = &w[o * x.len()..(o + 1) * x.len()];
        let mut acc = [0.0; 4];
        let (rc, xc) = (row.chunks_exact(4), x.chunks_exact(4));
        let tail: f64 = rc
            .remainder()
            .iter()
            .zip(xc.remainder())
            .map(|(a, v)| a * v)
            .sum();
        for (r4, x4) in rc.zip(xc) {
            for k in 0..4 {
                acc[k] += r4[k] * x4[k];
            }
        }
        let s = b[o] + tail + (acc[0] + acc[1]) + (acc[2] + acc[3]);
        *yo = if relu { s.max(0.0) } else { s };
    }
}

impl BiasModel for MlpStandIn {
    fn dof(&self) -> usize {
        6
    }
    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((buffer, _)) = ws.parts_for(&self.shape) else {
            tau_bias.fill(f64::NAN);
            return;
        };
        let (a0, a1) = buffer.split_at_mut(64);
        let mut x = [0.0; 18];
        for j in 0..6 {
            x[j] = q[j];
            x[6 + j] = qd[j];
            x[12 + j] = (qd[j] / 0.01).tanh();
        }
        layer(
            &self.weights[0],
            &self.biases[0],
            &x,
            &mut a0[..self.sizes[1]],
            true,
        );
        layer(
            &self.weights[1],
            &self.biases[1],
            a0,
            &mut a1[..self.sizes[2]],
            true,
        );
        layer(&self.weights[2], &self.biases[2], a1, tau_bias, false);
    }
    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }
    fn kind_name(&self) -> &'static str {
        "mlp-stand-in"
    }
}

fn params() -> ControllerParams {
    // Closing disabled so every iteration runs the laws on the path it names (no grasp, no
    // timeout).
    // No tare: a tare would average the constant contact wrench of the first ticks away and
    // leave the approach path running until its timeout.
    let mut p = ControllerParams::default();
    p.closing.rule = ClosingRule::Disabled;
    p.estimator.tare_time = 0.0;
    // The arm stands still in the benchmark, so the start check would refuse its contact from
    // the first ticks: the measured path is the one in contact.
    p.closing.contact_min_travel = 0.0;
    // The residual model's untrained members disagree widely; the evidence threshold would then
    // wait. Its sigma is still computed every tick; only the verdict is the fixed threshold's.
    p.closing.contact_sigma = 0.0;
    p
}

/// The wrench on the standing arm's hand: a 2.5 N push along hand z with 0.2 N sideways and
/// small torques (the path in contact, the zero held), or nothing (the approach, with the zero
/// tracked every tick).
#[derive(Clone, Copy)]
enum Touch {
    Pressed,
    Free,
}

impl Touch {
    fn wrench(self) -> Vector6<f64> {
        match self {
            Touch::Pressed => Vector6::new(0.2, -0.15, -2.5, 0.01, -0.02, 0.06),
            Touch::Free => Vector6::zeros(),
        }
    }
}

/// tau_s for the wrench `w` plus the bias model's own prediction, so that the estimated wrench
/// is `w` whatever the bias model.
fn sensed_torques(robot: &Robot, bias: &impl BiasModel, w: &Vector6<f64>) -> Vec<f64> {
    let mut ws = robot.workspace();
    let j = robot.jacobian(&Q0, Frame::Hand, &mut ws).unwrap().clone();
    let mut b = [0.0; 6];
    bias.predict(&Q0, &[0.0; 6], &mut bias.workspace(), &mut b);
    (0..6).map(|i| b[i] - j.column(i).dot(w)).collect()
}

fn tick<B: BiasModel>(c: &mut Criterion, name: &str, bias: B, touch: Touch) {
    let robot = Robot::mico();
    let tau = sensed_torques(&robot, &bias, &touch.wrench());
    let mut p = params();
    // The standing arm never reaches anything: the approach must not time out meanwhile.
    p.closing.approach_timeout = f64::INFINITY;
    let mut ctrl = TactileController::new(robot, bias, p, 1000.0).unwrap();
    let mut cmd = Command::new(6);
    let mut t = 0.0;
    let mut ticks = 0u64;
    c.bench_function(&format!("controller_tick/{name}"), |b| {
        b.iter(|| {
            ticks += 1;
            t += 1e-3;
            let s = SensorSample {
                t,
                q: black_box(&Q0),
                qd: black_box(&[0.0; 6]),
                tau_s: black_box(&tau),
                finger_closure: 0.0,
            };
            black_box(ctrl.step(&s, &mut cmd).twist_hand);
        })
    });
    // A benchmark that a filter left out never ticked: nothing to check.
    if ticks == 0 {
        return;
    }
    let (status, tracking) = match touch {
        Touch::Pressed => ("in_contact", false),
        Touch::Free => ("approaching", true),
    };
    assert_eq!(
        (ctrl.state().status.name(), ctrl.estimator().tracking_zero()),
        (status, tracking),
        "the benchmark ran the path it names: {}",
        ctrl.state().status
    );
}

/// The calibration crate's residual model at its default size (the model-based baseline plus
/// five 30-32-6 members): the whole tick with the model the demo grasps with. Inference cost
/// does not depend on the weights, so untrained members serve; the baseline has a gear ripple
/// of order 9 on every joint, the most a fitted one evaluates (the demo's has four).
fn residual_model(robot: &Robot) -> ResidualMlpBias {
    let n = robot.dof();
    let baseline = ModelBasedBias::new(
        robot,
        PhysicalParams {
            ripple_order: vec![9.0; n],
            ripple_sin: vec![0.02; n],
            ripple_cos: vec![0.01; n],
            ..PhysicalParams::nominal(n)
        },
        Direction::default(),
        vec![0.05; n],
    )
    .expect("nominal parameters");
    let members = (0..5)
        .map(|k| Mlp::new(&[5 * n, 32, n], k).expect("valid sizes"))
        .collect();
    ResidualMlpBias::new(
        baseline,
        members,
        Normalization::identity(5 * n),
        Normalization::identity(n),
        vec![0.05; n],
        vec![0.05; n],
    )
    .expect("consistent sizes")
}

fn ticks(c: &mut Criterion) {
    tick(c, "no-bias", NoBias::new(vec![0.05; 6]), Touch::Pressed);
    tick(
        c,
        "mlp-stand-in-18-64-64-6",
        MlpStandIn::new(),
        Touch::Pressed,
    );
    tick(
        c,
        "residual-mlp",
        residual_model(&Robot::mico()),
        Touch::Pressed,
    );
    tick(
        c,
        "residual-mlp-approaching",
        residual_model(&Robot::mico()),
        Touch::Free,
    );
}

fn parts(c: &mut Criterion) {
    let robot = Robot::mico();
    let p = params();
    let bias = NoBias::new(vec![0.05; 6]);
    let tau = sensed_torques(&robot, &bias, &Touch::Pressed.wrench());
    let mut est = TactileEstimator::new(robot.clone(), bias, &p, 1000.0).unwrap();
    c.bench_function("parts/estimator", |b| {
        b.iter(|| {
            black_box(
                est.update(black_box(&Q0), black_box(&[0.0; 6]), black_box(&tau))
                    .unwrap(),
            )
        })
    });
    let mut laws = TactileLaws::new(&p.laws, 1000.0).unwrap();
    let w = Vector6::new(0.2, -0.15, -2.5, 0.01, -0.02, 0.06);
    c.bench_function("parts/laws", |b| {
        b.iter(|| black_box(laws.step(black_box(&w))))
    });
    let mut mapper = JointVelocityMapper::new(robot.clone(), &p, 1000.0).unwrap();
    let v = Vector6::new(0.001, -0.002, 0.0055, 0.001, 0.0, -0.01);
    let mut qd = [0.0; 6];
    c.bench_function("parts/mapper", |b| {
        b.iter(|| black_box(mapper.map(black_box(&Q0), black_box(&v), &mut qd).unwrap()))
    });
    let mlp = MlpStandIn::new();
    let mut mlp_ws = mlp.workspace();
    let mut tau_bias = [0.0; 6];
    c.bench_function("parts/mlp-stand-in-18-64-64-6", |b| {
        b.iter(|| {
            mlp.predict(
                black_box(&Q0),
                black_box(&[0.1; 6]),
                &mut mlp_ws,
                &mut tau_bias,
            )
        })
    });
    // The peers inside the tick: the kinematics crate's calls. The controller runs the first
    // and reuses its factorisation instead of the second.
    let mut ws = robot.workspace();
    let damping = Damping::default();
    let sigma = [0.05; 6];
    let mut out = [0.0; 6];
    c.bench_function("kinematics/wrench_from_torques_with_uncertainty", |b| {
        b.iter(|| {
            black_box(
                robot
                    .wrench_from_torques_with_uncertainty(
                        black_box(&Q0),
                        black_box(&tau),
                        &sigma,
                        &damping,
                        &mut ws,
                    )
                    .map(|r| (r.estimate, r.std_hand))
                    .unwrap(),
            )
        })
    });
    c.bench_function("kinematics/joint_velocities_from_twist", |b| {
        b.iter(|| {
            robot
                .joint_velocities_from_twist(
                    black_box(&Q0),
                    black_box(&v),
                    Frame::Hand,
                    &damping,
                    &mut ws,
                    &mut out,
                )
                .unwrap();
            black_box(out)
        })
    });
}

/// The momentum observer's tick as the estimator runs it (M(q), the observer update; C(q, qd)
/// qd too, for a bias without it), on the 6-joint Mico and the 7-joint Panda fixture, and the Mico's whole estimator
/// tick with `estimator.motion = "momentum-observer"`.
fn observer(c: &mut Criterion) {
    let panda = Robot::from_urdf_file(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/panda/panda_dynamics.urdf"
        ),
        "panda_link0",
        "panda_hand_tcp",
    )
    .unwrap();
    for robot in [Robot::mico(), panda] {
        let n = robot.dof();
        let mut ws = robot.workspace();
        let mut obs = MomentumObserver::new(n, DEFAULT_OBSERVER_GAIN, 1000.0).unwrap();
        let (mut mass, mut coriolis) = (vec![0.0; n * n], vec![0.0; n]);
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.2 * i as f64).collect();
        let mut qd = vec![0.4; n];
        c.bench_function(&format!("observer_tick/{n}-joint"), |b| {
            b.iter(|| {
                qd[0] = -qd[0];
                robot
                    .mass_matrix(black_box(&q), &mut ws, &mut mass)
                    .unwrap();
                robot
                    .coriolis_torques(black_box(&q), &qd, &mut ws, &mut coriolis)
                    .unwrap();
                black_box(obs.update(&mass, &qd, &coriolis).unwrap()[0])
            })
        });
    }
    let robot = Robot::mico();
    let mut p = params();
    p.estimator.motion = MotionModel::MomentumObserver;
    let bias = NoBias::new(vec![0.05; 6]);
    let tau = sensed_torques(&robot, &bias, &Touch::Pressed.wrench());
    let mut est = TactileEstimator::new(robot, bias, &p, 1000.0).unwrap();
    c.bench_function("parts/estimator-momentum-observer", |b| {
        b.iter(|| {
            black_box(
                est.update(black_box(&Q0), black_box(&[0.1; 6]), black_box(&tau))
                    .unwrap(),
            )
        })
    });
}

criterion_group!(benches, ticks, parts, observer);
criterion_main!(benches);
