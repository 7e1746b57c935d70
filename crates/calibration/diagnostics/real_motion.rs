//! Every bias kind trained and scored on the real arms' free-motion logs of
//! `../shared/data/real` (issue 32): Franka first 80 % / last 20 % (t >= 16.8 s), KUKA run 1 /
//! run 2. Prints a table and writes a JSON of every kind's figures.
//!
//! `cargo run --release -p tg-calibration --example diag_real_motion -- --franka DIR
//! --panda-urdf PANDA.urdf [--kuka1 RUN1.csv --kuka2 RUN2.csv --kuka-urdf URDF] [--out FILE.json]
//! [--kinds a,b,...]`; `scripts/real_motion_bench.sh` converts the KUKA .npz into the CSVs
//! (`t,q1..q7,qd1..qd7,tau1..tau7,qdd1..qdd7`) and runs it.
//!
//! Scoring: the torque of motion (`AnyBiasModel::predict_torques_with_std`; the quasi-static kinds
//! get the URDF's M(q) qdd added back, as they were trained with it taken out), qdd logged (KUKA)
//! or estimated from qd (Franka, `estimate_qdd` ±40 ms). The hand force is the RMS over samples of
//! |f| of the damped least-squares wrench (J J^T + lambda^2 I)^-1 J r, lambda = 1e-3, at the tip
//! link. The sigma of each kind is calibrated on the last 10 % of its training data (by time),
//! never on the scored data.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::Path;

use tg_calibration::{
    estimate_qdd, train, AnyBiasModel, BiasKind, BiasModel, FreeMotionDataset, TrainConfig,
    DEFAULT_QDD_HALF_WINDOW_S,
};
use tg_kinematics::{Damping, Robot};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn read_column(path: &Path) -> Res<Vec<f64>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.split_whitespace()
        .map(|v| {
            v.parse::<f64>()
                .map_err(|e| format!("{}: '{v}': {e}", path.display()).into())
        })
        .collect()
}

/// The Franka log (README: one value a line, 7 per sample).
fn franka(dir: &Path) -> Res<FreeMotionDataset> {
    let t = read_column(&dir.join("exciting_traj_time.txt"))?;
    let t0 = t[0];
    let t: Vec<f64> = t.iter().map(|s| s - t0).collect();
    let q = read_column(&dir.join("exciting_traj_positions.txt"))?;
    let qd = read_column(&dir.join("exciting_traj_velocity.txt"))?;
    let tau = read_column(&dir.join("exciting_traj_torques.txt"))?;
    let data = FreeMotionDataset::from_columns(7, t, q, qd, tau)?;
    let qdd = estimate_qdd(&data, DEFAULT_QDD_HALF_WINDOW_S)?;
    Ok(data.with_qdd(qdd)?)
}

/// A CSV `t,q1..qN,qd1..qdN,tau1..tauN,qdd1..qddN` (the script's conversion of the .npz).
fn csv_with_qdd(path: &Path) -> Res<FreeMotionDataset> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or("empty csv")?;
    let cols = header.split(',').count();
    let n = (cols - 1) / 4;
    let (mut t, mut q, mut qd, mut tau, mut qdd) = (vec![], vec![], vec![], vec![], vec![]);
    for line in lines {
        let v: Vec<f64> = line.split(',').map(str::parse).collect::<Result<_, _>>()?;
        t.push(v[0]);
        q.extend_from_slice(&v[1..1 + n]);
        qd.extend_from_slice(&v[1 + n..1 + 2 * n]);
        tau.extend_from_slice(&v[1 + 2 * n..1 + 3 * n]);
        qdd.extend_from_slice(&v[1 + 3 * n..1 + 4 * n]);
    }
    Ok(FreeMotionDataset::from_columns(n, t, q, qd, tau)?.with_qdd(qdd)?)
}

fn indices(data: &FreeMotionDataset, f: impl Fn(f64) -> bool) -> Vec<usize> {
    (0..data.len()).filter(|&k| f(data.t()[k])).collect()
}

#[derive(serde::Serialize)]
struct Figures {
    kind: String,
    torque_rms_nm: Vec<f64>,
    hand_force_rms_n: f64,
    coverage_1sigma: f64,
    coverage_2sigma: f64,
    train_seconds: f64,
}

fn score(model: &AnyBiasModel, robot: &Robot, test: &FreeMotionDataset) -> Res<Figures> {
    let n = test.dof();
    let mut ws = model.workspace();
    let mut kin = robot.workspace();
    let mut kin2 = robot.workspace();
    let damping = Damping {
        manipulability_threshold: f64::INFINITY,
        max_damping: 1e-6,
    };
    let (mut tau, mut std, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut sq = vec![0.0; n];
    let (mut f2, mut c1, mut c2) = (0.0, 0usize, 0usize);
    let inertia = model.kind().is_motion_aware().then_some(()).is_none();
    for k in 0..test.len() {
        let (q, qd) = (test.q_row(k), test.qd_row(k));
        let qdd = test.qdd_row(k).ok_or("no qdd")?;
        let ctx = if inertia {
            Some((robot, &mut kin))
        } else {
            None
        };
        model.predict_torques_with_std(q, qd, qdd, &mut ws, ctx, &mut tau, &mut std);
        for j in 0..n {
            r[j] = test.tau_row(k)[j] - tau[j];
            sq[j] += r[j] * r[j];
            c1 += usize::from(r[j].abs() <= std[j]);
            c2 += usize::from(r[j].abs() <= 2.0 * std[j]);
        }
        let w = robot.wrench_from_torques(q, &r, &damping, &mut kin2)?;
        f2 += w.base.fixed_rows::<3>(0).norm_squared();
    }
    let len = test.len() as f64;
    Ok(Figures {
        kind: model.kind().name().into(),
        torque_rms_nm: sq.iter().map(|s| (s / len).sqrt()).collect(),
        hand_force_rms_n: (f2 / len).sqrt(),
        coverage_1sigma: c1 as f64 / (len * n as f64),
        coverage_2sigma: c2 as f64 / (len * n as f64),
        train_seconds: 0.0,
    })
}

fn run_arm(
    name: &str,
    robot: &Robot,
    train_set: &FreeMotionDataset,
    val: &FreeMotionDataset,
    test: &FreeMotionDataset,
    kinds: &[BiasKind],
) -> Res<Vec<Figures>> {
    let mut out = Vec::new();
    for &kind in kinds {
        let cfg = TrainConfig::default();
        let t0 = std::time::Instant::now();
        let (model, _) = train(kind, train_set, val, &cfg, Some(robot), &mut |_| {
            ControlFlow::Continue(())
        })?;
        let mut fig = score(&model, robot, test)?;
        fig.train_seconds = t0.elapsed().as_secs_f64();
        println!(
            "{name:7} {:16} joints {:?}  hand {:5.2} N  cover {:.2} {:.2}  ({:.0} s)",
            fig.kind,
            fig.torque_rms_nm
                .iter()
                .map(|v| (v * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            fig.hand_force_rms_n,
            fig.coverage_1sigma,
            fig.coverage_2sigma,
            fig.train_seconds
        );
        out.push(fig);
    }
    Ok(out)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let kinds: Vec<BiasKind> = match get("--kinds") {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![
            BiasKind::ModelBased,
            BiasKind::PaperMlp,
            BiasKind::FullStateMlp,
            BiasKind::ResidualMlp,
            BiasKind::Identified,
            BiasKind::MotionResidual,
        ],
    };
    let mut report: BTreeMap<String, Vec<Figures>> = BTreeMap::new();
    if let (Some(dir), Some(urdf)) = (get("--franka"), get("--panda-urdf")) {
        let robot = Robot::from_urdf_file(&urdf, "panda_link0", "panda_hand_tcp")?;
        let data = franka(Path::new(&dir))?;
        let train_set = data.select(&indices(&data, |t| t < 15.12))?;
        let val = data.select(&indices(&data, |t| (15.12..16.8).contains(&t)))?;
        let test = data.select(&indices(&data, |t| t >= 16.8))?;
        report.insert(
            "franka".into(),
            run_arm("franka", &robot, &train_set, &val, &test, &kinds)?,
        );
    }
    if let (Some(r1), Some(r2), Some(urdf)) = (get("--kuka1"), get("--kuka2"), get("--kuka-urdf")) {
        let robot = Robot::from_urdf_file(&urdf, "box", "lwr_7_link")?;
        let run1 = csv_with_qdd(Path::new(&r1))?;
        let run2 = csv_with_qdd(Path::new(&r2))?;
        let cut = run1.t()[0] + 0.9 * (run1.t()[run1.len() - 1] - run1.t()[0]);
        let train_set = run1.select(&indices(&run1, |t| t < cut))?;
        let val = run1.select(&indices(&run1, |t| t >= cut))?;
        report.insert(
            "kuka".into(),
            run_arm("kuka", &robot, &train_set, &val, &run2, &kinds)?,
        );
    }
    if let Some(out) = get("--out") {
        std::fs::write(&out, serde_json::to_string_pretty(&report)?)?;
        println!("wrote {out}");
    }
    Ok(())
}
