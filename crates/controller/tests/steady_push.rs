//! The steady-push test (`closing.contact_sustained_time`): a light object that slides away
//! under the approach pushes back with its table friction only, below the contact force. Held
//! above half the threshold on a zeroed reading, that push is a contact; without a zero it
//! could be the sensors' drift, and below half it is what the zero tracking absorbs.

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Q0};
use tg_controller::{ClosingRule, Command, ContactDetector, ControllerParams, WrenchReading};

/// The approach towards an object 10 mm ahead that slides away under a constant push of
/// `push` N (its table friction). Returns the time of the touch and of the detected contact.
fn push_against_sliding_object(push: f64, params: ControllerParams) -> (f64, Option<f64>) {
    let mut p = params;
    p.closing.rule = ClosingRule::Disabled;
    let mut ctrl = controller(p, 1000.0);
    // No spring within reach: the only force is the sliding object's.
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(1.0, 0.0),
        Fingers::new(None),
        1000.0,
    );
    let friction = tg_kinematics::nalgebra::Vector6::new(0.0, 0.0, -push, 0.0, 0.0, 0.0);
    let mut cmd = Command::new(6);
    let mut t_touch = None;
    for _ in 0..30_000 {
        env.sense();
        if t_touch.is_none() && env.relative_pose().0.norm() > 0.01 {
            t_touch = Some(env.t);
        }
        if t_touch.is_some() {
            env.add_phantom(&friction);
        }
        let state = ctrl.step(&env.sample(), &mut cmd).clone();
        env.apply(&cmd);
        if state.t_contact.is_some() || t_touch.is_some_and(|t| env.t > t + 8.0) {
            return (t_touch.unwrap(), state.t_contact);
        }
    }
    panic!("the hand never reached the object 10 mm ahead");
}

#[test]
fn a_light_push_held_on_a_zeroed_reading_is_a_contact() {
    let p = ControllerParams::default();
    let (threshold, sustained) = (p.closing.contact_force, p.closing.contact_sustained_time);
    assert!(sustained > 0.0 && p.estimator.tare_time > 0.0);
    // 0.9 N: the slim can's table friction, between half the threshold and the threshold.
    let push = 0.6 * threshold;
    let (t_touch, detected) = push_against_sliding_object(push, p.clone());
    let t = detected.expect("the steady push was never confirmed");
    // Felt once it has held for the sustained time after the smoothed force (time constant a
    // fifth of it) has crossed half the threshold: 5/6 of the push, after ln 6 = 1.8 time
    // constants, 0.36 of the sustained time.
    let lag = t - t_touch - sustained;
    assert!(
        lag > 0.3 * sustained && lag < 0.45 * sustained,
        "touch {t_touch}, detected {t}"
    );

    // Without a zero taken in free space the same push could be drift: not a contact.
    let mut unzeroed = p.clone();
    unzeroed.estimator.tare_time = 0.0;
    unzeroed.estimator.zero_tracking_time = 0.0;
    assert_eq!(push_against_sliding_object(push, unzeroed).1, None);

    // Switched off, the contact force alone decides.
    let mut off = p.clone();
    off.closing.contact_sustained_time = 0.0;
    assert_eq!(push_against_sliding_object(push, off).1, None);

    // Below half the threshold the push is what the zero tracking follows: never a contact.
    assert_eq!(push_against_sliding_object(0.4 * threshold, p).1, None);
}

#[test]
fn the_steady_push_waits_out_its_time_and_restarts_when_the_push_stops() {
    let closing = ControllerParams::default().closing;
    let sustained = closing.contact_sustained_time;
    let mut push = WrenchReading {
        zeroed: true,
        ..Default::default()
    };
    push.hand[2] = -0.6 * closing.contact_force;
    let dt = 1e-3;
    let ticks = (sustained / dt).round() as usize;
    let mut detector = ContactDetector::default();
    // Held to the last tick before the sustained time: not yet; on it, confirmed.
    assert!((0..ticks).all(|k| !detector.update(&closing, &push, k as f64 * dt)));
    assert!(detector.update(&closing, &push, ticks as f64 * dt));

    // A 20 ms transient of the sliding contact does not restart the wait (the smoothing) ...
    let mut gone = push;
    gone.hand[2] = 0.0;
    let mut detector = ContactDetector::default();
    let mut t = 0.0;
    let mut feed = |detector: &mut ContactDetector, reading: &WrenchReading, n: usize| {
        (0..n).any(|_| {
            t += dt;
            detector.update(&closing, reading, t)
        })
    };
    assert!(!feed(&mut detector, &push, ticks / 2));
    assert!(!feed(&mut detector, &gone, 20));
    assert!(feed(&mut detector, &push, ticks / 2 + 30));
    // ... a push that stops for half the sustained time does.
    let mut detector = ContactDetector::default();
    assert!(!feed(&mut detector, &push, ticks / 2));
    assert!(!feed(&mut detector, &gone, ticks / 2));
    assert!(!feed(&mut detector, &push, ticks / 2 + 30));

    // An uncertain model raises the bar by its evidence term, halved as the threshold is.
    let mut unsure = push;
    unsure.sigma_excess_hand[2] = 0.2;
    let mut detector = ContactDetector::default();
    assert!((0..=2 * ticks).all(|k| !detector.update(&closing, &unsure, k as f64 * dt)));
}
