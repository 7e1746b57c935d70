//! The feedback laws alone, closed around the paper's spring contact model in the hand frame
//! (Sec. III-B), no estimator, no arm: small-angle hand kinematics p += v dt, theta += omega dt.

mod common;

use common::{SpringContact, Torsion};
use tg_controller::{ControllerParams, LawParams, TactileLaws, ZRotationLaw};
use tg_kinematics::nalgebra::{Vector3, Vector6};

struct Run {
    t: Vec<f64>,
    velocity: Vec<Vector6<f64>>,
    wrench: Vec<Vector6<f64>>,
    theta_z: Vec<f64>,
}

fn simulate(laws: &LawParams, contact: SpringContact, rate_hz: f64, duration: f64) -> Run {
    let mut l = TactileLaws::new(laws, rate_hz).unwrap();
    let dt = 1.0 / rate_hz;
    let mut p = Vector3::zeros();
    let mut theta = Vector3::zeros();
    let mut run = Run {
        t: vec![],
        velocity: vec![],
        wrench: vec![],
        theta_z: vec![],
    };
    let steps = (duration * rate_hz).round() as usize;
    for k in 0..steps {
        let w = contact.wrench(&p, &theta);
        let v = l.step(&w);
        p += v.fixed_rows::<3>(0) * dt;
        theta += v.fixed_rows::<3>(3) * dt;
        run.t.push((k + 1) as f64 * dt);
        run.velocity.push(v);
        run.wrench.push(w);
        run.theta_z.push(theta.z);
    }
    run
}

fn table1() -> LawParams {
    ControllerParams::named("table1").unwrap().laws
}

#[test]
fn free_approach_settles_at_v_dz_within_4_over_b_z() {
    for b_z in [1.0, 2.5] {
        for rate in [1000.0, 100.0] {
            let mut laws = table1();
            laws.b_v[2] = b_z;
            let run = simulate(&laws, SpringContact::normal(1.0, 1000.0), rate, 6.0);
            let at = |t: f64| {
                let k = run.t.iter().position(|x| *x >= t - 1e-9).unwrap();
                run.velocity[k][2]
            };
            let v_dz = laws.v_dz;
            // First order: 63 % after 1/b, within 2 % (e^-4 = 1.8 %) after 4/b, no overshoot.
            assert!(
                (at(1.0 / b_z) / v_dz - (1.0 - (-1.0f64).exp())).abs() < 1e-9,
                "b_z {b_z} at {rate} Hz"
            );
            assert!(
                (at(4.0 / b_z) - v_dz).abs() < 0.0185 * v_dz,
                "b_z {b_z} at {rate} Hz"
            );
            assert!(run.velocity.iter().all(|v| v[2] <= v_dz));
            // The other axes stay at rest without a wrench.
            assert!(run
                .velocity
                .iter()
                .all(|v| v[0] == 0.0 && v[1] == 0.0 && v[3] == 0.0 && v[4] == 0.0));
        }
    }
}

#[test]
fn contact_force_settles_at_minus_one_over_alpha_vz_for_any_stiffness() {
    for rate in [1000.0, 100.0] {
        for k_z in [100.0, 300.0, 1000.0, 5000.0] {
            let laws = table1();
            let run = simulate(&laws, SpringContact::normal(0.01, k_z), rate, 45.0);
            let fz = run.wrench.last().unwrap()[2];
            let f_zf = -1.0 / laws.alpha_vz;
            assert!(
                (fz - f_zf).abs() < 0.01 * f_zf.abs(),
                "K_z {k_z} at {rate} Hz: f_z = {fz}"
            );
            // Settled, not passing through: the last 5 s all within 1 %.
            let last5 = run.t.iter().position(|t| *t >= 40.0).unwrap();
            assert!(run.wrench[last5..]
                .iter()
                .all(|w| (w[2] - f_zf).abs() < 0.01 * f_zf.abs()));
            assert!(run.velocity.last().unwrap()[2].abs() < 1e-5);
        }
    }
}

#[test]
fn lateral_forces_and_tilt_torques_go_to_zero() {
    for rate in [1000.0, 100.0] {
        let laws = table1();
        let run = simulate(&laws, SpringContact::full(0.01, 1000.0), rate, 60.0);
        let first_contact = run.wrench.iter().position(|w| w[2] < 0.0).unwrap();
        let w0 = run.wrench[first_contact];
        let w = run.wrench.last().unwrap();
        for k in [0, 1, 3, 4] {
            assert!(w0[k].abs() > 0.03, "axis {k} starts loaded: {w0}");
            assert!(
                w[k].abs() < 0.01 * w0[k].abs(),
                "axis {k} at {rate} Hz: {} from {}",
                w[k],
                w0[k]
            );
        }
        assert!((w[2] + 2.5).abs() < 0.025);
    }
}

#[test]
fn corrected_z_rotation_stops_at_the_paper_torque() {
    let torsion = Torsion::CAN;
    for rate in [1000.0, 100.0] {
        let laws = table1();
        assert_eq!(laws.z_rotation, ZRotationLaw::Corrected);
        let run = simulate(&laws, SpringContact::normal(0.01, 1000.0), rate, 60.0);
        let w = run.wrench.last().unwrap();
        let v = run.velocity.last().unwrap();
        // The torque the hand applies, -tau_z (tau_z is the reaction), settles at
        // beta_wz f_z = 0.025 x (-2.5) = -0.0625 N m (eq. 38), the rotation stops where
        // d mu = beta_wz (eq. 37).
        let applied = -w[5];
        assert!(
            (applied - laws.beta_wz * w[2]).abs() < 0.01 * 0.0625,
            "{rate} Hz: {applied}"
        );
        assert!(
            (applied + 0.0625).abs() < 0.01 * 0.0625,
            "{rate} Hz: {applied}"
        );
        assert!(v[5].abs() < 1e-5, "omega_z = {}", v[5]);
        let theta = *run.theta_z.last().unwrap();
        assert!(
            (theta - torsion.stop_angle(laws.beta_wz)).abs() < 2e-3,
            "theta_z = {theta}"
        );
        // The friction model assumes the hand turns one way only; the loop is overdamped.
        assert!(run.velocity.iter().all(|v| v[5] <= 1e-12));
    }
}

#[test]
fn published_z_rotation_never_stops_against_friction() {
    let mut laws = table1();
    laws.z_rotation = ZRotationLaw::Published;
    let run = simulate(&laws, SpringContact::normal(0.01, 1000.0), 1000.0, 60.0);
    let theta = *run.theta_z.last().unwrap();
    let omega = run.velocity.last().unwrap()[5];
    // Positive feedback: the resisting torque raises the command, the hand spins ever faster.
    assert!(theta < -1.0, "theta_z = {theta}");
    assert!(omega < -0.05, "omega_z = {omega}");
    let mid = run.velocity[run.velocity.len() / 2][5];
    assert!(omega < mid, "still accelerating: {mid} -> {omega}");
}

#[test]
fn exact_discretisation_gives_the_same_trajectory_at_both_rates() {
    let laws = table1();
    let fast = simulate(&laws, SpringContact::full(0.01, 1000.0), 1000.0, 30.0);
    let slow = simulate(&laws, SpringContact::full(0.01, 1000.0), 100.0, 30.0);
    for (k, t) in slow.t.iter().enumerate().step_by(100) {
        let kf = fast.t.iter().position(|x| (x - t).abs() < 1e-9).unwrap();
        let d = (fast.velocity[kf] - slow.velocity[k]).abs();
        assert!(d[2] < 2e-4 && d[5] < 2e-3, "t = {t}: {d}");
    }
}
