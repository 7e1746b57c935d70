//! The whole controller closed around the Mico's kinematics: q += qd dt under ideal joint
//! velocity tracking, tau_s = g(q) - J^T F from the spring contact, a bias model that knows
//! gravity exactly, so every tick runs through estimator, laws and the twist -> joint mapping.

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Torsion, Q0};
use tg_controller::{ClosingRule, Command, ControllerParams, FailureReason, GraspStatus};

fn params(rule: ClosingRule) -> ControllerParams {
    let mut p = ControllerParams::named("table1").unwrap();
    p.closing.rule = rule;
    p
}

#[test]
fn approach_settles_at_v_dz_and_is_realised_by_the_joints() {
    for rate in [1000.0, 100.0] {
        let p = params(ClosingRule::Disabled);
        let v_dz = p.laws.v_dz;
        let mut ctrl = controller(p, rate);
        let mut env = MicoLoop::new(
            Q0,
            SpringContact::normal(0.03, 1000.0),
            Fingers::new(None),
            rate,
        );
        let mut cmd = Command::new(6);
        let start = env.hand_position();
        let ticks = (4.0 * rate) as usize;
        for k in 0..ticks {
            let state = env.tick(&mut ctrl, &mut cmd);
            assert_eq!(state.status, GraspStatus::Approaching);
            if k % 50 == 0 {
                // J qd = V: the commanded hand twist is what the joints do (q before the step).
                let twist = state.twist_hand;
                for i in 0..6 {
                    env.q[i] -= cmd.joint_velocity[i] * env.dt;
                }
                let realised = env.realised_twist(&cmd.joint_velocity);
                for i in 0..6 {
                    env.q[i] += cmd.joint_velocity[i] * env.dt;
                }
                assert!((realised - twist).norm() < 1e-9, "{realised} vs {twist}");
            }
        }
        let v = ctrl.state().velocity_hand;
        assert!(
            (v[2] - v_dz).abs() < 0.0185 * v_dz,
            "{rate} Hz: v_z = {}",
            v[2]
        );
        assert!(
            v.fixed_rows::<2>(0).norm() < 1e-12 && v.fixed_rows::<3>(3).norm() < 1e-12,
            "{v}"
        );
        // The hand moved along its own z axis: v_dz (t - 1 + e^-t) / b = 16.6 mm in 4 s.
        let (d, phi) = env.relative_pose();
        let expected = v_dz * (4.0 - 1.0 + (-4.0f64).exp());
        assert!(
            (d.z - expected).abs() < 0.02 * expected,
            "{rate} Hz: d = {d}"
        );
        // Only the test's forward-Euler q integration drifts (2 um over 16 mm).
        assert!(
            d.xy().norm() < 1e-5 && phi.norm() < 1e-5,
            "d = {d}, phi = {phi}"
        );
        assert!((env.hand_position() - start).norm() > 0.016);
    }
}

/// One Sec. III-B run at the Mico: returns the final state and the true final wrench.
fn sec_3b_run(k_z: f64, rate: f64, duration: f64) -> (tg_controller::ControllerState, MicoLoop) {
    let mut ctrl = controller(params(ClosingRule::Disabled), rate);
    let mut env = MicoLoop::new(Q0, SpringContact::full(0.03, k_z), Fingers::new(None), rate);
    let mut cmd = Command::new(6);
    let ticks = (duration * rate) as usize;
    let mut state = env.tick(&mut ctrl, &mut cmd);
    for _ in 1..ticks {
        state = env.tick(&mut ctrl, &mut cmd);
        assert!(!state.status.is_final(), "{}", state.status);
    }
    (state, env)
}

#[test]
fn force_settles_lateral_and_tilt_vanish_and_rotation_stops_across_stiffness_and_rates() {
    for rate in [1000.0, 100.0] {
        for k_z in [100.0, 1000.0, 5000.0] {
            let (state, env) = sec_3b_run(k_z, rate, 55.0);
            let w = state.wrench.hand;
            let truth = env.true_wrench_hand;
            let case = format!("K_z {k_z} N/m at {rate} Hz");
            // Time to contact from 30 mm: about 6.45 s (the paper: ~6 s).
            let t_contact = state.t_contact.expect("contact");
            assert!(
                (6.3..6.9).contains(&t_contact),
                "{case}: contact at {t_contact}"
            );
            // f_z = -1/alpha_vz = -2.5 N within 1 %, estimated and true.
            assert!((w[2] + 2.5).abs() < 0.025, "{case}: estimated f_z {}", w[2]);
            assert!(
                (truth[2] + 2.5).abs() < 0.025,
                "{case}: true f_z {}",
                truth[2]
            );
            // Lateral forces and tilt torques: gone down to the threshold filter's deadband.
            assert!(w[0].abs() <= 0.1 && w[1].abs() <= 0.1, "{case}: {w}");
            assert!(w[3].abs() <= 0.005 && w[4].abs() <= 0.005, "{case}: {w}");
            assert!(
                truth[0].abs() < 0.11 && truth[1].abs() < 0.11,
                "{case}: {truth}"
            );
            assert!(
                truth[3].abs() < 0.006 && truth[4].abs() < 0.006,
                "{case}: {truth}"
            );
            // The rotation stopped with the hand applying beta_wz f_z = -0.0625 N m.
            assert!(
                state.velocity_hand[5].abs() < 1e-4,
                "{case}: omega_z {}",
                state.velocity_hand[5]
            );
            assert!(
                (-w[5] + 0.0625).abs() < 0.01 * 0.0625,
                "{case}: tau_z {}",
                w[5]
            );
        }
    }
}

#[test]
fn the_lateral_and_tilt_springs_really_load_the_hand_at_contact() {
    // Guards the test above against an environment that never produces these components.
    let mut ctrl = controller(params(ClosingRule::Disabled), 1000.0);
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::full(0.03, 1000.0),
        Fingers::new(None),
        1000.0,
    );
    let mut cmd = Command::new(6);
    loop {
        let state = env.tick(&mut ctrl, &mut cmd);
        // 0.1 s after contact, past the 20 Hz low-pass.
        if state.t_contact.is_some_and(|t| state.t > t + 0.1) {
            let w = state.wrench.hand;
            assert!(w[0].abs() > 2.0 && w[1].abs() > 1.0, "{w}");
            assert!(w[3].abs() > 0.02 && w[4].abs() > 0.3, "{w}");
            break;
        }
        assert!(env.t < 8.0);
    }
}

#[test]
fn published_z_rotation_spins_the_arm_against_friction() {
    let mut p = params(ClosingRule::Disabled);
    p.laws.z_rotation = tg_controller::ZRotationLaw::Published;
    let mut ctrl = controller(p, 1000.0);
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(0.01, 1000.0),
        Fingers::new(None),
        1000.0,
    );
    let mut cmd = Command::new(6);
    // The turned angle, accumulated (the rotation vector wraps at pi).
    let mut angle = 0.0;
    for _ in 0..30_000 {
        angle += env.tick(&mut ctrl, &mut cmd).twist_hand[5] * env.dt;
    }
    let stop = Torsion::CAN.stop_angle(0.025);
    assert!(
        angle < 5.0 * stop,
        "turned {angle} rad (the corrected law stops at {stop})"
    );
    assert!(ctrl.state().velocity_hand[5] < -0.05);
}

fn grasp_run(
    p: ControllerParams,
    rate: f64,
    fingers: Fingers,
    duration: f64,
    mut each: impl FnMut(&mut MicoLoop, &tg_controller::ControllerState),
) -> (Vec<(f64, GraspStatus)>, MicoLoop) {
    let mut ctrl = controller(p, rate);
    let mut env = MicoLoop::new(Q0, SpringContact::normal(0.01, 1000.0), fingers, rate);
    let mut cmd = Command::new(6);
    let mut transitions: Vec<(f64, GraspStatus)> = vec![];
    for _ in 0..(duration * rate) as usize {
        let state = env.tick(&mut ctrl, &mut cmd);
        if transitions.last().map(|(_, s)| s.name()) != Some(state.status.name()) {
            transitions.push((state.t, state.status));
        }
        each(&mut env, &state);
        if state.status.is_final() {
            break;
        }
    }
    (transitions, env)
}

fn names(tr: &[(f64, GraspStatus)]) -> Vec<&'static str> {
    tr.iter().map(|(_, s)| s.name()).collect()
}

#[test]
fn latched_closing_grasps_lifts_and_holds() {
    for rate in [1000.0, 100.0] {
        let mut z_at_lift = None;
        let (tr, mut env) = grasp_run(
            params(ClosingRule::Latched),
            rate,
            Fingers::new(Some(0.55)),
            20.0,
            |env, s| {
                if s.status == GraspStatus::Lifting && z_at_lift.is_none() {
                    z_at_lift = Some(env.hand_position().z);
                }
            },
        );
        assert_eq!(
            names(&tr),
            ["approaching", "closing", "grasped", "lifting", "lifted"],
            "{rate} Hz: {tr:?}"
        );
        let t_contact = tr[1].0;
        let t_grasped = tr[2].0;
        // Fingers at 0.6/s reach the object at 0.55 in ~1.1 s (target at 0.5/s: 1.1 s), plus the
        // stall time.
        assert!((1.0..2.0).contains(&(t_grasped - t_contact)), "{tr:?}");
        // Lift: 0.06 m at 0.02 m/s after the settle time.
        let t_lifted = tr[4].0;
        assert!((t_lifted - tr[3].0 - 3.0).abs() < 0.1, "{tr:?}");
        let rise = env.hand_position().z - z_at_lift.unwrap();
        assert!((0.06..0.0605).contains(&rise), "{rate} Hz: rose {rise}");
    }
}

#[test]
fn latched_closing_on_nothing_fails_as_missed() {
    let (tr, _) = grasp_run(
        params(ClosingRule::Latched),
        1000.0,
        Fingers::new(None),
        20.0,
        |_, _| {},
    );
    assert_eq!(names(&tr), ["approaching", "closing", "failed"]);
    assert_eq!(
        tr[2].1,
        GraspStatus::Failed {
            reason: FailureReason::Missed
        }
    );
}

#[test]
fn fingers_closing_fully_during_the_lift_means_dropped() {
    let (tr, _) = grasp_run(
        params(ClosingRule::Latched),
        1000.0,
        Fingers::new(Some(0.55)),
        20.0,
        |env, s| {
            if s.status == GraspStatus::Lifting && s.lift_height > 0.02 {
                env.fingers.block = None;
            }
        },
    );
    assert_eq!(
        names(&tr),
        ["approaching", "closing", "grasped", "lifting", "failed"]
    );
    assert_eq!(
        tr[4].1,
        GraspStatus::Failed {
            reason: FailureReason::Dropped
        }
    );
}

#[test]
fn convergence_closing_waits_for_the_errors_to_converge() {
    let mut p = params(ClosingRule::Convergence);
    p.closing.convergence_force_scale = 0.5;
    let mut target_at_contact = None;
    let (tr, _) = grasp_run(p, 1000.0, Fingers::new(Some(0.55)), 60.0, |_, s| {
        if s.t_contact.is_some() && target_at_contact.is_none() {
            target_at_contact = Some((s.convergence, s.t));
        }
    });
    let (c0, _) = target_at_contact.unwrap();
    // At contact f_z is far from -2.5 N: the measure is tiny, the fingers barely move.
    assert!(c0 < 1e-6, "c at contact = {c0}");
    assert_eq!(
        names(&tr),
        ["approaching", "closing", "grasped", "lifting", "lifted"],
        "{tr:?}"
    );
    let latched = grasp_run(
        params(ClosingRule::Latched),
        1000.0,
        Fingers::new(Some(0.55)),
        20.0,
        |_, _| {},
    )
    .0;
    assert!(
        tr[2].0 > latched[2].0 + 1.0,
        "convergence {tr:?} vs latched {latched:?}"
    );
}

#[test]
fn frozen_approach_while_closing_holds_the_hand() {
    let mut p = params(ClosingRule::Latched);
    p.closing.approach_while_closing = false;
    let mut closing_ticks = 0;
    let (tr, _) = grasp_run(p, 1000.0, Fingers::new(Some(0.55)), 20.0, |_, s| {
        if s.status == GraspStatus::Closing {
            closing_ticks += 1;
            assert_eq!(s.twist_hand.norm(), 0.0);
        }
    });
    assert!(closing_ticks > 500);
    assert_eq!(
        names(&tr),
        ["approaching", "closing", "grasped", "lifting", "lifted"]
    );
}

#[test]
fn timeouts_end_the_attempt() {
    let mut p = params(ClosingRule::Latched);
    p.closing.approach_timeout = 2.0;
    let (tr, _) = grasp_run(p, 1000.0, Fingers::new(None), 5.0, |_, _| {});
    assert_eq!(
        tr.last().unwrap().1,
        GraspStatus::Failed {
            reason: FailureReason::NoContact
        }
    );
    assert!((tr.last().unwrap().0 - 2.0).abs() < 0.01);

    // Fingers that never move (no gripper, or a replay): no grasp, a grasp timeout.
    let mut p = params(ClosingRule::Latched);
    p.closing.grasp_timeout = 3.0;
    let mut fingers = Fingers::new(Some(0.0));
    fingers.speed = 0.0;
    let (tr, _) = grasp_run(p, 1000.0, fingers, 20.0, |_, _| {});
    assert_eq!(names(&tr), ["approaching", "closing", "failed"]);
    assert_eq!(
        tr[2].1,
        GraspStatus::Failed {
            reason: FailureReason::GraspTimeout
        }
    );
}

/// The hand's rotation after `seconds` of free approach (nothing within reach) with a constant
/// phantom tilt torque of 0.1 N m in the estimate: above the 0.02 N m deadband, below the
/// 0.3 N m contact threshold, as an aged tare leaves it.
fn turn_in_free_space(align_before_contact: bool, seconds: f64) -> (f64, f64) {
    let mut p = ControllerParams::default();
    p.estimator.tare_time = 0.0;
    // The phantom must stay: zero tracking would remove it, which is its job.
    p.estimator.zero_tracking_time = 0.0;
    p.laws.align_before_contact = align_before_contact;
    let mut ctrl = controller(p, 1000.0);
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(1.0, 1000.0),
        Fingers::new(None),
        1000.0,
    );
    let mut cmd = Command::new(6);
    let phantom = tg_kinematics::nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.1, 0.0, 0.0);
    for _ in 0..(seconds * 1000.0) as usize {
        env.sense();
        env.add_phantom(&phantom);
        let state = ctrl.step(&env.sample(), &mut cmd).clone();
        assert!(
            state.t_contact.is_none(),
            "a phantom below the threshold is no contact"
        );
        env.apply(&cmd);
    }
    let (d, phi) = env.relative_pose();
    (phi.norm(), d.z)
}

#[test]
fn before_contact_only_the_approach_law_steers_the_hand() {
    // The default: the hand goes straight along its z axis, however wrong the tilt estimate.
    let (turn, advance) = turn_in_free_space(false, 3.0);
    assert!(turn < 1e-6, "turned {turn} rad");
    assert!(advance > 0.01, "advanced {advance} m");
    // The paper's laws from the start integrate the phantom: 0.25 (rad/s^2)/(N m) x 0.1 N m
    // settles at 0.025 rad/s, about 0.05 rad in 3 s.
    let (turn, _) = turn_in_free_space(true, 3.0);
    assert!(turn > 0.03, "turned only {turn} rad");
}
