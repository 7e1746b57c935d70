//! The momentum observer on the real Franka log of Gaz et al. (issue 32): the hand force in
//! free motion (every newton is error) on the last 20 % of the log (t >= 16.8 s), with the
//! learned bias inside the observer, against the filtered-qdd estimate of `evaluate`.
//!
//! `cargo run --release -p tg-controller --example diag_real_observer [-- --franka DIR]
//! [--kinds identified,motion-residual] [--out FILE.json]`; the log is found as the tests find
//! it (`TG_REAL_DATA`, else a `shared/data/real` above the repository), the robot is the Panda
//! URDF `data/panda/panda_dynamics.urdf`, tip `panda_hand_tcp`.
//!
//! Each kind is trained on t < 15.12 s (validation 15.12-16.8 s), as `diag_real_motion`. Then
//! over the whole log, in time order:
//! - filtered qdd: r = tau_s - tau(q, qd, qdd) with the log's Savitzky-Golay qdd (+-40 ms,
//!   non-causal), what `evaluate` scores;
//! - quasi-static: r = tau_s - tau(q, qd, 0), the controller's default;
//! - observer: the momentum observer on e = tau(q, qd, 0) - tau_s (the bias inside it) with
//!   the mass matrix of the URDF fixture or of the model itself (column i =
//!   tau(q, 0, e_i) - tau(q, 0, 0), the identified inertia), each at a few gains K_O, on the
//!   log's own time steps (0.7-8.8 ms, [`MomentumObserver::update_after`]);
//! - filtered qdd, low-passed: the first road's r through the observer's own first-order lag
//!   at each K_O (the observer's figure is a low-passed one, so this is the comparison at
//!   equal bandwidth).
//!
//! The hand force is the RMS over the scored samples of |f| of the damped least-squares wrench
//! (J J^T + lambda^2 I)^-1 J r, lambda = 1e-3 (the data README's), base frame.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::PathBuf;

use tg_calibration::{train, AnyBiasModel, BiasKind, BiasModel, FreeMotionDataset, TrainConfig};
use tg_controller::MomentumObserver;
use tg_kinematics::{Damping, Robot, Workspace};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

const GAINS: [f64; 5] = [10.0, 25.0, 50.0, 100.0, 200.0];
const SCORED_FROM: f64 = 16.8;

fn indices(data: &FreeMotionDataset, f: impl Fn(f64) -> bool) -> Vec<usize> {
    (0..data.len()).filter(|&k| f(data.t()[k])).collect()
}

/// Sum of |f|^2 of the hand wrench of the joint residual `r`, and its count.
struct HandForce<'r> {
    robot: &'r Robot,
    ws: Workspace,
    sum2: f64,
    count: usize,
}

impl<'r> HandForce<'r> {
    fn new(robot: &'r Robot) -> Self {
        HandForce {
            robot,
            ws: robot.workspace(),
            sum2: 0.0,
            count: 0,
        }
    }

    fn add(&mut self, q: &[f64], r: &[f64]) -> Res<()> {
        let damping = Damping {
            manipulability_threshold: f64::INFINITY,
            max_damping: 1e-6,
        };
        let w = self
            .robot
            .wrench_from_torques(q, r, &damping, &mut self.ws)?;
        self.sum2 += w.base.fixed_rows::<3>(0).norm_squared();
        self.count += 1;
        Ok(())
    }

    fn rms(&self) -> f64 {
        (self.sum2 / self.count as f64).sqrt()
    }
}

/// The model's own mass matrix at q: tau(q, 0, e_i) - tau(q, 0, 0), symmetrised.
fn model_mass(
    model: &AnyBiasModel,
    ws: &mut tg_calibration::BiasWorkspace,
    q: &[f64],
    out: &mut [f64],
) {
    let n = q.len();
    let (zero, mut unit, mut base, mut col) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    model.predict_torques(q, &zero, &zero, ws, None, &mut base);
    for i in 0..n {
        unit.fill(0.0);
        unit[i] = 1.0;
        model.predict_torques(q, &zero, &unit, ws, None, &mut col);
        for j in 0..n {
            out[i * n + j] = col[j] - base[j];
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let m = 0.5 * (out[i * n + j] + out[j * n + i]);
            out[i * n + j] = m;
            out[j * n + i] = m;
        }
    }
}

fn run(
    model: &AnyBiasModel,
    robot: &Robot,
    data: &FreeMotionDataset,
) -> Res<BTreeMap<String, f64>> {
    let n = data.dof();
    let mut ws = model.workspace();
    let mut kin = robot.workspace();
    let (mut tau_qdd, mut tau_0, mut e, mut r) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut m_urdf, mut m_model) = (vec![0.0; n * n], vec![0.0; n * n]);
    let zero = vec![0.0; n];
    let mut filtered = HandForce::new(robot);
    let mut quasi = HandForce::new(robot);
    // (label, uses the model's M, observer, score)
    let mut observers = Vec::new();
    for own in [false, true] {
        for gain in GAINS {
            let label = format!(
                "observer, M of the {}, K_O = {gain} 1/s",
                if own { "model" } else { "URDF" }
            );
            observers.push((
                label,
                own,
                MomentumObserver::new(n, gain, 1000.0)?,
                HandForce::new(robot),
            ));
        }
    }
    // The filtered-qdd residual through a first-order lag at each gain, and its score.
    let mut lags: Vec<Option<Vec<f64>>> = vec![None; GAINS.len()];
    let mut lagged: Vec<HandForce<'_>> = GAINS.iter().map(|_| HandForce::new(robot)).collect();
    for k in 0..data.len() {
        let (q, qd, tau_s) = (data.q_row(k), data.qd_row(k), data.tau_row(k));
        let qdd = data.qdd_row(k).ok_or("the log has no qdd")?;
        let scored = data.t()[k] >= SCORED_FROM;
        model.predict_torques(q, qd, qdd, &mut ws, None, &mut tau_qdd);
        model.predict_torques(q, qd, &zero, &mut ws, None, &mut tau_0);
        for j in 0..n {
            e[j] = tau_0[j] - tau_s[j];
            r[j] = tau_qdd[j] - tau_s[j];
        }
        if scored {
            filtered.add(q, &r)?;
            quasi.add(q, &e)?;
        }
        robot.mass_matrix(q, &mut kin, &mut m_urdf)?;
        model_mass(model, &mut ws, q, &mut m_model);
        let dt = if k == 0 {
            1e-3
        } else {
            data.t()[k] - data.t()[k - 1]
        };
        for ((gain, state), score) in GAINS.iter().zip(&mut lags).zip(&mut lagged) {
            let a = 1.0 - (-gain * dt).exp();
            let y = state.get_or_insert_with(|| r.clone());
            for j in 0..n {
                y[j] += a * (r[j] - y[j]);
            }
            if scored {
                score.add(q, y)?;
            }
        }
        for (_, own, obs, score) in &mut observers {
            let mass = if *own { &m_model } else { &m_urdf };
            let out = obs
                .update_after(mass, qd, &e, dt)
                .map_err(|f| format!("observer at sample {k}: {f}"))?;
            if scored {
                score.add(q, out)?;
            }
        }
    }
    let mut figures = BTreeMap::new();
    figures.insert("filtered qdd (evaluate)".to_string(), filtered.rms());
    figures.insert("quasi-static".to_string(), quasi.rms());
    for (label, _, _, score) in &observers {
        figures.insert(label.clone(), score.rms());
    }
    for (gain, score) in GAINS.iter().zip(&lagged) {
        figures.insert(
            format!("filtered qdd, low-passed at K_O = {gain} 1/s"),
            score.rms(),
        );
    }
    Ok(figures)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let dir = get("--franka").map(PathBuf::from).unwrap_or_else(|| {
        tg_test_support::real_data::real_data_root().join("franka-panda-gaz2019")
    });
    let kinds: Vec<BiasKind> = match get("--kinds") {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![BiasKind::Identified, BiasKind::MotionResidual],
    };
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/panda/panda_dynamics.urdf"
    );
    let robot = Robot::from_urdf_file(urdf, "panda_link0", "panda_hand_tcp")?;
    let data = tg_logs::franka_gaz2019(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let train_set = data.select(&indices(&data, |t| t < 15.12))?;
    let val = data.select(&indices(&data, |t| (15.12..SCORED_FROM).contains(&t)))?;
    let scored = indices(&data, |t| t >= SCORED_FROM).len();
    println!(
        "Franka log: {} samples, {scored} scored (t >= {SCORED_FROM} s); hand force RMS, lambda = 1e-3",
        data.len()
    );
    let mut report = BTreeMap::new();
    for kind in kinds {
        let (model, _) = train(
            kind,
            &train_set,
            &val,
            &TrainConfig::default(),
            Some(&robot),
            &mut |_| ControlFlow::Continue(()),
        )?;
        let figures = run(&model, &robot, &data)?;
        for (label, f) in &figures {
            println!("{:16} {label:44} {f:6.2} N", model.kind_name());
        }
        report.insert(model.kind_name().to_string(), figures);
    }
    if let Some(out) = get("--out") {
        std::fs::write(&out, serde_json::to_string_pretty(&report)?)?;
        println!("wrote {out}");
    }
    Ok(())
}
