//! Zero tracking (`estimator.zero_tracking_time`): in free space the per-joint zero follows the
//! sensors' drift up to the touch, and its cap keeps a contact that builds too slowly to tell
//! from drift from being tracked away.

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Q0};
use tg_controller::{ClosingRule, Command, ControllerParams};

/// Per-joint drift rates of the sensors' zero, N m/s, for the first [`DRIFT_UNTIL`] s: about
/// what the simulated sensor's Ornstein-Uhlenbeck drift does over a long approach.
const DRIFT_RATE: [f64; 6] = [0.012, -0.016, 0.012, 0.004, -0.004, 0.003];
const DRIFT_UNTIL: f64 = 8.0;

struct Run {
    /// Time of the confirmed contact, s.
    t_contact: Option<f64>,
    /// The first time anything touched the spring, s.
    t_touch: Option<f64>,
    /// The true normal force when the contact was confirmed, N (reaction on the hand, < 0).
    true_fz_at_contact: f64,
    /// Mean estimated and true f_z over the last second, N.
    estimated_fz: f64,
    true_fz: f64,
}

/// A regulated approach (the fingers never close) to a spring `gap` m ahead of stiffness `k_z`
/// N/m for `duration` s at 1 kHz, with the sensors' zero drifting by [`DRIFT_RATE`] if `drift`.
fn approach(tracking_time: f64, gap: f64, k_z: f64, drift: bool, duration: f64) -> Run {
    let mut p = ControllerParams::default();
    p.closing.rule = ClosingRule::Disabled;
    p.estimator.zero_tracking_time = tracking_time;
    let mut ctrl = controller(p, 1000.0);
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(gap, k_z),
        Fingers::new(None),
        1000.0,
    );
    let mut cmd = Command::new(6);
    let mut run = Run {
        t_contact: None,
        t_touch: None,
        true_fz_at_contact: 0.0,
        estimated_fz: 0.0,
        true_fz: 0.0,
    };
    let mut last_second = 0;
    while env.t < duration {
        env.sense();
        if env.true_wrench_hand.norm() > 0.0 && run.t_touch.is_none() {
            run.t_touch = Some(env.t);
        }
        if drift {
            let t = env.t.min(DRIFT_UNTIL);
            for (tau, rate) in env.tau_s.iter_mut().zip(DRIFT_RATE) {
                *tau += rate * t;
            }
        }
        let state = ctrl.step(&env.sample(), &mut cmd).clone();
        if run.t_contact.is_none() && state.t_contact.is_some() {
            run.t_contact = state.t_contact;
            run.true_fz_at_contact = env.true_wrench_hand[2];
        }
        // Tracked until the touch (when on), held from the confirmed contact on.
        let tracking = ctrl.estimator().tracking_zero();
        assert_eq!(
            tracking,
            tracking_time > 0.0 && run.t_contact.is_none(),
            "t = {}",
            env.t
        );
        if env.t >= duration - 1.0 {
            run.estimated_fz += state.wrench.hand_filtered[2];
            run.true_fz += env.true_wrench_hand[2];
            last_second += 1;
        }
        env.apply(&cmd);
    }
    run.estimated_fz /= last_second as f64;
    run.true_fz /= last_second as f64;
    run
}

#[test]
fn a_drifting_zero_is_followed_until_the_touch_and_the_regulated_force_is_the_true_one() {
    let tracking = ControllerParams::default().estimator.zero_tracking_time;
    assert!(tracking > 0.0, "on by default");
    // 50 mm ahead: about 10 s of approach, the drift stops 2 s before the touch; 15 s of regulation.
    let tracked = approach(tracking, 0.05, 2000.0, true, 25.0);
    let untracked = approach(0.0, 0.05, 2000.0, true, 25.0);
    for run in [&tracked, &untracked] {
        let (contact, touch) = (run.t_contact.expect("detected"), run.t_touch.unwrap());
        assert!(
            contact >= touch && contact < touch + 0.25,
            "{contact} {touch}"
        );
    }
    assert!(
        (tracked.estimated_fz + 2.5).abs() < 0.05,
        "the regulation holds the set force: {}",
        tracked.estimated_fz
    );
    let error = |r: &Run| r.estimated_fz - r.true_fz;
    assert!(
        error(&tracked).abs() < 0.05,
        "tracked: estimated {} true {}",
        tracked.estimated_fz,
        tracked.true_fz
    );
    assert!(
        error(&untracked).abs() > 0.15,
        "the same drift untracked: estimated {} true {}",
        untracked.estimated_fz,
        untracked.true_fz
    );
}

#[test]
fn a_contact_too_soft_to_tell_from_drift_is_still_felt_within_the_cap() {
    let p = ControllerParams::default();
    let tracking = p.estimator.zero_tracking_time;
    // 40 N/m at 5.5 mm/s builds 0.22 N/s: an uncapped tracker would lag it by only 0.44 N,
    // under the half threshold at which tracking stops, and never let the touch be felt.
    let k_z = 40.0;
    assert!(k_z * p.laws.v_dz * tracking < 0.5 * p.closing.contact_force);
    let run = approach(tracking, 0.01, k_z, false, 16.0);
    let contact = run.t_contact.expect("felt");
    let touch = run.t_touch.expect("touched");
    assert!(contact > touch, "{contact} {touch}");
    // The cap: at most half a threshold hidden, so felt by 1.5 thresholds of true force.
    let felt_at = -run.true_fz_at_contact;
    assert!(
        felt_at > p.closing.contact_force && felt_at < 1.5 * p.closing.contact_force + 0.1,
        "true force when felt: {felt_at}"
    );
}
