//! The start check (`closing.contact_min_travel`): a contact the detector confirms before the
//! hand has moved is the estimate's error at rest, and the attempt is refused instead of
//! approached, regulated and closed on air.

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Q0};
use tg_controller::{
    ClosingRule, Command, ControllerParams, ControllerState, FailureReason, GraspStatus,
};
use tg_kinematics::nalgebra::Vector6;

/// The surface is 10 mm ahead of the palm (the smallest start gap the rules allow).
const GAP: f64 = 0.01;

struct Run {
    states: Vec<ControllerState>,
    /// How far the hand moved from its start, m.
    travel: f64,
    /// Whether the spring was ever touched.
    touched: bool,
}

/// An approach without a tare at 1 kHz for `duration` s, with a phantom hand force of
/// `phantom_fz` N along z (the estimate's error with nothing touching) from `phantom_from` s on.
fn approach(min_travel: f64, phantom_fz: f64, phantom_from: f64, duration: f64) -> Run {
    let mut p = ControllerParams::default();
    p.closing.rule = ClosingRule::Disabled;
    p.estimator.tare_time = 0.0;
    p.closing.contact_min_travel = min_travel;
    let mut ctrl = controller(p, 1000.0);
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(GAP, 2000.0),
        Fingers::new(None),
        1000.0,
    );
    let start = env.hand_position();
    let phantom = Vector6::new(0.0, 0.0, phantom_fz, 0.0, 0.0, 0.0);
    let mut cmd = Command::new(6);
    let mut run = Run {
        states: Vec::new(),
        travel: 0.0,
        touched: false,
    };
    while env.t < duration {
        env.sense();
        run.touched |= env.true_wrench_hand.norm() > 0.0;
        if env.t >= phantom_from {
            env.add_phantom(&phantom);
        }
        run.states.push(ctrl.step(&env.sample(), &mut cmd).clone());
        env.apply(&cmd);
    }
    run.travel = (env.hand_position() - start).norm();
    run
}

fn refused(state: &ControllerState) -> Option<(f64, f64)> {
    match state.status {
        GraspStatus::Failed {
            reason: FailureReason::SensedAtStart { force, travel },
        } => Some((force, travel)),
        _ => None,
    }
}

#[test]
fn a_contact_sensed_at_rest_is_refused_and_the_hand_stays() {
    let min_travel = ControllerParams::default().closing.contact_min_travel;
    assert!(min_travel > 0.0 && min_travel < GAP, "{min_travel}");
    // 3 N at rest, twice the contact threshold: the calibration is off at the start pose.
    let run = approach(min_travel, -3.0, 0.0, 3.0);
    let k = run
        .states
        .iter()
        .position(|s| refused(s).is_some())
        .expect("the attempt is refused");
    let (force, travel) = refused(&run.states[k]).unwrap();
    // Refused once the contact test has held for its hold time, before the hand moved 2 mm.
    let hold = ControllerParams::default().closing.contact_hold_time;
    assert!(
        (hold..hold + 0.01).contains(&run.states[k].t),
        "{}",
        run.states[k].t
    );
    assert!(force > 2.5 && force < 3.5, "{force}");
    assert!(travel < min_travel, "{travel}");
    // Never a detection: nothing is approached, regulated or closed on.
    assert!(run.states.iter().all(|s| s.t_contact.is_none()));
    assert!(run.states[k..].iter().all(|s| refused(s).is_some()));
    assert!(run.states.iter().all(|s| s.finger_target == 0.0));
    // The hand holds still from the refusal on: it moved less than min_travel in 3 s.
    assert!(run.travel < min_travel, "{}", run.travel);
    assert!(!run.touched);
    let message = run.states[k].status.to_string();
    assert!(
        message.contains("sensed at start") && message.contains("tare"),
        "{message}"
    );
}

#[test]
fn without_the_check_the_same_error_is_a_false_contact() {
    let run = approach(0.0, -3.0, 0.0, 3.0);
    let last = run.states.last().unwrap();
    let t = last.t_contact.expect("detected");
    assert!(t < 0.1, "{t}");
    assert!(refused(last).is_none());
    // The detector took its own error for a touch: the spring 10 mm ahead was never reached.
    assert!(!run.touched);
}

#[test]
fn a_real_touch_and_a_late_error_are_detections() {
    let min_travel = ControllerParams::default().closing.contact_min_travel;
    // The surface itself, reached after about 2.6 s of approach.
    let run = approach(min_travel, 0.0, f64::INFINITY, 6.0);
    let last = run.states.last().unwrap();
    assert!(run.touched);
    assert!(last.t_contact.is_some_and(|t| t > 2.0), "{last:?}");
    assert!(run.states.iter().all(|s| refused(s).is_none()));
    // An error that appears once the hand has moved beyond the check is a (false) detection:
    // the check looks at the start only and does not hide the estimator's errors en route.
    let run = approach(min_travel, -3.0, 1.8, 3.0);
    let last = run.states.last().unwrap();
    assert!(last.t_contact.is_some_and(|t| t > 1.8), "{last:?}");
    assert!(refused(last).is_none());
}
