//! The regulated closing rule (the paper's grasp): on the spring contact of Sec. III-B the
//! fingers close only once the force regulation has settled, and a regulation that never
//! settles closes on its timeout, as documented.

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Q0};
use tg_controller::{ClosingRule, Command, ControllerParams, ControllerState, GraspStatus};

fn regulated() -> ControllerParams {
    let mut p = ControllerParams::named("table1").unwrap();
    p.closing.rule = ClosingRule::Regulated;
    // The fixed thresholds of table1 are tiny; what is tested here is when the fingers close.
    p.closing.contact_sigma = 0.0;
    p
}

/// Runs until the fingers hold the object (or the attempt ends, or `duration`), returning every
/// tick's state and the true hand wrench. The lift is not part of this: the springs of Sec.
/// III-B would hold the hand in place.
fn run(
    p: ControllerParams,
    contact: SpringContact,
    rate: f64,
    duration: f64,
) -> Vec<(ControllerState, [f64; 6])> {
    let mut ctrl = controller(p, rate);
    let mut env = MicoLoop::new(Q0, contact, Fingers::new(Some(0.55)), rate);
    let mut cmd = Command::new(6);
    let mut out = Vec::new();
    for _ in 0..(duration * rate) as usize {
        let state = env.tick(&mut ctrl, &mut cmd);
        let truth: [f64; 6] = env.true_wrench_hand.into();
        let last = state.status.is_final() || state.status.is_holding();
        out.push((state, truth));
        if last {
            break;
        }
    }
    out
}

#[test]
fn regulated_closing_waits_for_the_settled_force_on_a_stiff_spring() {
    for rate in [1000.0, 100.0] {
        let p = regulated();
        let set = p.laws.set_force();
        let c = p.closing.clone();
        // K_z = 5000 N/m: the closed loop of paper Sec. III-B has damping ratio b_z / (2 w_n)
        // ~0.15 (w_n^2 = b_z v_dz alpha_vz K_z), the force overshoots and rings.
        let ticks = run(p, SpringContact::full(0.03, 5000.0), rate, 70.0);
        let last = &ticks.last().unwrap().0;
        assert_eq!(
            last.status,
            GraspStatus::Grasped,
            "{rate} Hz: {}",
            last.status
        );
        let t_contact = last.t_contact.unwrap();
        let t_closing = last.t_closing.unwrap();
        let (w0, w1) = last.settled_window.expect("a settled window");
        assert!(!last.regulation_timed_out);
        // The window is the hold time long, ends at the closing tick, and comes seconds after
        // the contact: the overshoot and the ringing are not taken for the regulated force.
        assert!(w1 - w0 >= c.settle_hold_time - 1e-6, "{w0}..{w1}");
        assert!(
            (t_closing - w1).abs() < 1e-9,
            "closing {t_closing}, window end {w1}"
        );
        assert!(
            t_closing - t_contact > 3.0,
            "{rate} Hz: closed {} s after contact",
            t_closing - t_contact
        );
        // Nothing closes before the window ends.
        let before: Vec<_> = ticks.iter().filter(|(s, _)| s.t < w1 - 1e-9).collect();
        assert!(before.iter().all(|(s, _)| s.finger_target == 0.0));
        // The overshoot was really there: the contact force passed 1.5x the set force.
        let peak = before.iter().map(|(_, w)| w[2]).fold(0.0, f64::min);
        assert!(peak < 1.5 * set, "{rate} Hz: peak true f_z {peak}");
        // In the window: every low-passed f_z in its band, the mean at the set force within
        // the tolerance, estimated and true (the calibration is exact here).
        let window: Vec<_> = ticks
            .iter()
            .filter(|(s, _)| s.t >= w0 - 1e-9 && s.t <= w1 + 1e-9)
            .collect();
        let n = window.len() as f64;
        assert!(window
            .iter()
            .all(|(s, _)| (s.wrench.hand_filtered[2] - set).abs() <= c.settle_force_band));
        let mean_est = window
            .iter()
            .map(|(s, _)| s.wrench.hand_filtered[2])
            .sum::<f64>()
            / n;
        let mean_true = window.iter().map(|(_, w)| w[2]).sum::<f64>() / n;
        assert!(
            (mean_est - set).abs() <= c.settle_force_tolerance,
            "{mean_est}"
        );
        assert!((mean_true - set).abs() <= 0.05 * set.abs(), "{mean_true}");
    }
}

#[test]
fn regulated_closing_closes_on_its_timeout_when_the_regulation_never_settles() {
    let mut p = regulated();
    // A tolerance no real reading meets: the regulation can never be called settled.
    p.closing.settle_force_tolerance = 1e-12;
    p.closing.regulation_timeout = 5.0;
    let ticks = run(p, SpringContact::full(0.03, 1000.0), 1000.0, 40.0);
    let last = &ticks.last().unwrap().0;
    let t_contact = last.t_contact.unwrap();
    let t_closing = last.t_closing.unwrap();
    assert!(last.regulation_timed_out);
    assert!(last.settled_window.is_none());
    assert!(
        (t_closing - t_contact - 5.0).abs() < 2e-3,
        "closed {} s after contact",
        t_closing - t_contact
    );
    // Then the grasp goes on as with any closing: the object is at the hand.
    assert_eq!(last.status, GraspStatus::Grasped, "{}", last.status);
}

#[test]
fn a_regulation_timeout_beyond_the_grasp_timeout_is_refused() {
    let mut p = regulated();
    p.closing.regulation_timeout = p.closing.grasp_timeout + 1.0;
    let err = p.validate().unwrap_err().to_string();
    assert!(err.contains("closing.regulation_timeout"), "{err}");
}

/// Runs the regulated rule on the stiff spring with white noise of `noise_n` N (std, per tick,
/// on every force axis of the sensed hand wrench) until the fingers start closing; whether
/// it settled, and when it closed after contact.
fn close_with_noise(settle_low_pass_hz: f64, noise_n: f64) -> (bool, f64) {
    let mut p = regulated();
    p.closing.settle_low_pass_hz = settle_low_pass_hz;
    p.closing.regulation_timeout = 20.0;
    let mut ctrl = controller(p, 1000.0);
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::full(0.03, 5000.0),
        Fingers::new(Some(0.55)),
        1000.0,
    );
    let mut cmd = Command::new(6);
    // A fixed-seed generator: the sum of 12 uniforms minus 6 is close to N(0, 1).
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..60_000 {
        env.sense();
        let mut noise = tg_kinematics::nalgebra::Vector6::zeros();
        for k in 0..3 {
            noise[k] = noise_n * ((0..12).map(|_| uniform()).sum::<f64>() - 6.0);
        }
        env.add_phantom(&noise);
        let state = ctrl.step(&env.sample(), &mut cmd).clone();
        env.apply(&cmd);
        if let (Some(tc), Some(t0)) = (state.t_closing, state.t_contact) {
            return (state.settled_window.is_some(), tc - t0);
        }
    }
    panic!("the fingers never started closing");
}

#[test]
fn the_settle_bands_look_through_the_estimators_noise() {
    // 1.2 N per tick is about 0.3 N on the 20 Hz low-passed reading: single readings leave
    // the 0.5 N bands every few hundred milliseconds, so no 1 s window of them stays inside.
    let (settled, after) = close_with_noise(0.0, 1.2);
    assert!(
        !settled,
        "settled {after} s after contact on the raw readings"
    );
    // Smoothed once more at the default 2 Hz the trend is what is checked, and it settles.
    let default_hz = ControllerParams::default().closing.settle_low_pass_hz;
    assert!(default_hz > 0.0);
    let (settled, after) = close_with_noise(default_hz, 1.2);
    assert!(settled, "timed out after {after} s");
    assert!(
        after > 3.0 && after < 20.0,
        "closed {after} s after contact"
    );
}
