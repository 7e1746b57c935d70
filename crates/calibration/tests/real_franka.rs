//! The motion-aware kinds on the real Franka log of Gaz et al. (`../shared/data/real`, issue
//! 32), first 80 % / last 20 % (t >= 16.8 s): identified dynamics and the motion-residual
//! model beat Gaz et al.'s identified model on every joint, and the motion-residual sigma
//! covers its error. Subsampled (every 4th sample) and small networks, so that it runs in
//! seconds. The data directory is found by `tg_test_support::real_data`; when it is missing the
//! test fails under `CI=true` and says loudly that it skipped otherwise.

use std::ops::ControlFlow;
use std::path::PathBuf;

use tg_calibration::{
    estimate_qdd, train, AnyBiasModel, BiasKind, BiasModel, FreeMotionDataset, TrainConfig,
    DEFAULT_QDD_HALF_WINDOW_S,
};
use tg_kinematics::Robot;

/// Gaz et al.'s identified model on the last 20 % of this log (the data README), N m.
const GAZ_RMS: [f64; 7] = [0.743, 1.703, 0.738, 0.983, 0.142, 0.149, 0.065];

/// The Franka log's folder ([`tg_test_support::real_data`]: `TG_REAL_DATA`, else the first
/// `shared/data/real` above the repository; a failure under `CI=true` when missing).
fn data_dir() -> Option<PathBuf> {
    tg_test_support::real_data::real_data("franka-panda-gaz2019/exciting_traj_torques.txt")
        .and_then(|f| f.parent().map(std::path::Path::to_path_buf))
}

fn column(dir: &std::path::Path, name: &str) -> Vec<f64> {
    std::fs::read_to_string(dir.join(name))
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect()
}

fn franka(dir: &std::path::Path) -> FreeMotionDataset {
    let t = column(dir, "exciting_traj_time.txt");
    let t: Vec<f64> = t.iter().map(|s| s - t[0]).collect();
    let data = FreeMotionDataset::from_columns(
        7,
        t,
        column(dir, "exciting_traj_positions.txt"),
        column(dir, "exciting_traj_velocity.txt"),
        column(dir, "exciting_traj_torques.txt"),
    )
    .unwrap();
    let qdd = estimate_qdd(&data, DEFAULT_QDD_HALF_WINDOW_S).unwrap();
    data.with_qdd(qdd).unwrap()
}

fn pick(data: &FreeMotionDataset, f: impl Fn(usize, f64) -> bool) -> FreeMotionDataset {
    let idx: Vec<usize> = (0..data.len()).filter(|&k| f(k, data.t()[k])).collect();
    data.select(&idx).unwrap()
}

/// Per joint RMS and the 1- and 2-sigma coverage over all joints' samples.
fn score(model: &AnyBiasModel, set: &FreeMotionDataset) -> (Vec<f64>, f64, f64) {
    let mut ws = model.workspace();
    let (mut tau, mut std) = ([0.0; 7], [0.0; 7]);
    let (mut r2, mut c1, mut c2) = ([0.0; 7], 0usize, 0usize);
    for k in 0..set.len() {
        let qdd = set.qdd_row(k).unwrap();
        model.predict_torques_with_std(
            set.q_row(k),
            set.qd_row(k),
            qdd,
            &mut ws,
            None,
            &mut tau,
            &mut std,
        );
        for j in 0..7 {
            let e = set.tau_row(k)[j] - tau[j];
            r2[j] += e * e;
            c1 += usize::from(e.abs() <= std[j]);
            c2 += usize::from(e.abs() <= 2.0 * std[j]);
        }
    }
    let len = set.len() as f64;
    (
        r2.iter().map(|v| (v / len).sqrt()).collect(),
        c1 as f64 / (7.0 * len),
        c2 as f64 / (7.0 * len),
    )
}

#[test]
fn on_the_real_franka_log_the_motion_kinds_beat_gaz_et_al_on_every_joint() {
    let Some(dir) = data_dir() else { return };
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/panda/panda_dynamics.urdf"
    );
    let robot = Robot::from_urdf_file(urdf, "panda_link0", "panda_hand_tcp").unwrap();
    let data = franka(&dir);
    let tr = pick(&data, |k, t| t < 15.12 && k % 4 == 0);
    let va = pick(&data, |k, t| (15.12..16.8).contains(&t) && k % 4 == 0);
    let test = pick(&data, |k, t| t >= 16.8 && k % 4 == 0);
    let cfg = TrainConfig {
        residual_hidden: vec![16],
        residual_members: 3,
        residual_epochs: 8,
        ..TrainConfig::default()
    };
    for kind in [BiasKind::Identified, BiasKind::MotionResidual] {
        let (model, _) = train(kind, &tr, &va, &cfg, Some(&robot), &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap();
        let (rms, c1, c2) = score(&model, &test);
        for j in 0..7 {
            assert!(
                rms[j] < GAZ_RMS[j],
                "{kind}: joint {} {:.3} N m, Gaz et al. {}",
                j + 1,
                rms[j],
                GAZ_RMS[j]
            );
        }
        if kind == BiasKind::MotionResidual {
            assert!((0.55..=0.85).contains(&c1), "1-sigma coverage {c1}");
            assert!(c2 >= 0.88, "2-sigma coverage {c2}");
        }
    }
}

/// Off its data on a real arm: trained on the first half-period of the trajectory (t < 6.65 s,
/// the series repeats every 13.3 s), scored on the second (6.65-13.3 s), states the training
/// never visited. The learned correction must do no worse than the physics baseline it starts
/// from (it falls back on it, within 5 % per joint), and its sigma, grown there, must cover its
/// error: measured with the full log and default networks, 99 % at 1 sigma against the
/// baseline's constant sigma's 61 %.
#[test]
fn off_its_data_the_learned_correction_falls_back_on_its_baseline_and_says_so() {
    let Some(dir) = data_dir() else { return };
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/panda/panda_dynamics.urdf"
    );
    let robot = Robot::from_urdf_file(urdf, "panda_link0", "panda_hand_tcp").unwrap();
    let data = franka(&dir);
    let tr = pick(&data, |k, t| t < 6.0 && k % 4 == 0);
    let va = pick(&data, |k, t| (6.0..6.65).contains(&t) && k % 4 == 0);
    let off = pick(&data, |k, t| (6.65..13.3).contains(&t) && k % 4 == 0);
    let cfg = TrainConfig {
        residual_hidden: vec![16],
        residual_members: 3,
        residual_epochs: 8,
        ..TrainConfig::default()
    };
    let fit = |kind| {
        train(kind, &tr, &va, &cfg, Some(&robot), &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap()
        .0
    };
    let (base_rms, base_c1, _) = score(&fit(BiasKind::Identified), &off);
    let (rms, c1, c2) = score(&fit(BiasKind::MotionResidual), &off);
    for j in 0..7 {
        assert!(
            rms[j] <= 1.05 * base_rms[j],
            "joint {}: {:.3} N m against the baseline's {:.3}",
            j + 1,
            rms[j],
            base_rms[j]
        );
    }
    assert!(
        c1 >= 0.683 && c1 > base_c1,
        "1-sigma coverage {c1} (baseline {base_c1})"
    );
    assert!(c2 >= 0.9, "2-sigma coverage {c2}");
}
