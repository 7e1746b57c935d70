//! The readers on the real logs of `../shared/data/real/` (`TG_REAL_DATA` overrides the folder):
//! they fail under `CI=true` when the logs are missing, and skip loudly otherwise.

use tg_calibration::FreeMotionDataset;
use tg_test_support::real_data::real_data;

/// Per-joint RMS of a row-major `[len, dof]` buffer.
fn rms(buf: &[f64], dof: usize) -> Vec<f64> {
    let len = (buf.len() / dof) as f64;
    (0..dof)
        .map(|j| (buf.iter().skip(j).step_by(dof).map(|v| v * v).sum::<f64>() / len).sqrt())
        .collect()
}

/// Central difference of q̇ over ±`half` samples (a second estimate of q̈).
fn central_qdd(d: &FreeMotionDataset, half: usize) -> Vec<f64> {
    let (n, len) = (d.dof(), d.len());
    let mut out = vec![0.0; len * n];
    for k in half..len - half {
        let span = d.t()[k + half] - d.t()[k - half];
        for j in 0..n {
            out[k * n + j] = (d.qd_row(k + half)[j] - d.qd_row(k - half)[j]) / span;
        }
    }
    out
}

#[test]
fn franka_log_reads_whole_with_estimated_accelerations() {
    let Some(dir) = real_data("franka-panda-gaz2019") else {
        return;
    };
    let d = tg_logs::franka_gaz2019(&dir).unwrap();
    assert_eq!((d.len(), d.dof()), (20544, 7));
    assert_eq!(
        d.joint_names().unwrap(),
        tg_logs::FRANKA_JOINTS.map(String::from).as_slice()
    );
    // The README: 21 s; the issue: up to 1.8 rad/s and 6.3 rad/s².
    let duration = d.t()[d.len() - 1] - d.t()[0];
    assert!((20.0..22.0).contains(&duration), "{duration} s");
    let qd_max = d.qd().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!((1.6..2.0).contains(&qd_max), "max |qd| {qd_max}");
    // Both estimates of q̈ (the default slope, the README's Savitzky-Golay) are derivatives of
    // the logged q̇.
    let sg = tg_logs::franka_gaz2019_with(&dir, &tg_logs::AccelerationEstimate::default()).unwrap();
    for d in [&d, &sg] {
        check_qdd(d);
    }
    // load_any tells the folder from the path.
    assert_eq!(tg_logs::load_any(&dir).unwrap(), d);
}

#[test]
fn kuka_runs_read_with_logged_accelerations_and_repeat_each_other() {
    let (Some(run1), Some(run2)) = (
        real_data("kuka-lwr4-flobaroid/measurements_1.npz"),
        real_data("kuka-lwr4-flobaroid/measurements_2.npz"),
    ) else {
        return;
    };
    let a = tg_logs::kuka_flobaroid(&run1).unwrap();
    let b = tg_logs::load_any(&run2).unwrap();
    for d in [&a, &b] {
        assert_eq!((d.len(), d.dof()), (5027, 7));
        assert_eq!(d.t()[0], 0.0);
        let duration = d.t()[d.len() - 1];
        // 5027 samples at 200 Hz.
        assert!((24.0..26.5).contains(&duration), "{duration} s");
        assert_eq!(d.joint_names().unwrap()[6], "lwr_6_joint");
        // The logged q̈ is the derivative of the logged q̇ (a central difference agrees).
        let qdd = d.qdd().unwrap();
        let cd = central_qdd(d, 2);
        let inner = 7 * 10..7 * (d.len() - 10);
        let diff: Vec<f64> = qdd[inner.clone()]
            .iter()
            .zip(&cd[inner.clone()])
            .map(|(x, y)| x - y)
            .collect();
        let (signal, noise) = (rms(&qdd[inner], 7), rms(&diff, 7));
        for j in 0..7 {
            assert!(
                noise[j] < 0.5 * signal[j],
                "joint {}: {} vs {}",
                j + 1,
                noise[j],
                signal[j]
            );
        }
    }
    // The two runs repeat one trajectory.
    let dq: Vec<f64> = a.q().iter().zip(b.q()).map(|(x, y)| x - y).collect();
    let max_dq = dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(max_dq < 0.05, "max |q2 - q1| {max_dq} rad");
}

/// `d`'s q̈ is the derivative of its q̇, large enough to matter.
fn check_qdd(d: &FreeMotionDataset) {
    let qdd = d.qdd().unwrap();
    let qdd_max = qdd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // (4.2 rad/s² by the ±40 ms slope, 6.3 by the noisier Savitzky-Golay.)
    assert!((3.5..8.0).contains(&qdd_max), "max |qdd| {qdd_max}");
    // The first sample is the trajectory's q0 (gen_q0.txt), as logged.
    assert_eq!(d.q_row(0)[0], -0.9584);
    // The estimate is the derivative of the logged q̇: integrated over the
    // stamps (trapezoids) it gives q̇ back, to a small fraction of q̇'s own RMS. (Sample to
    // sample it differs from any other estimate by the sensor noise above ~20 Hz that each
    // filter passes differently; the integral is where the gain and the timing show.)
    let mut integral = vec![0.0; d.len() * 7];
    for k in 1..d.len() {
        let h = d.t()[k] - d.t()[k - 1];
        for j in 0..7 {
            integral[k * 7 + j] =
                integral[(k - 1) * 7 + j] + 0.5 * h * (qdd[(k - 1) * 7 + j] + qdd[k * 7 + j]);
        }
    }
    let drift: Vec<f64> = (0..d.len() * 7)
        .map(|i| integral[i] - (d.qd()[i] - d.qd()[i % 7]))
        .collect();
    let (signal, error) = (rms(d.qd(), 7), rms(&drift, 7));
    for j in 0..7 {
        assert!(
            error[j] < 0.02 * signal[j],
            "joint {}: {} vs {}",
            j + 1,
            error[j],
            signal[j]
        );
    }
    // The signal itself is not small: the inertial torque matters here.
    assert!(rms(qdd, 7).iter().all(|r| *r > 0.5), "{:?}", rms(qdd, 7));
}
