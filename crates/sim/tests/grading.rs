//! Episode grading as an observer of the simulation: a grader fed from `Sim::step_observed`
//! reports what `run_episode` reports, and the grader alone on hand-made sequences of truths.

mod common;

use common::object;
use tg_kinematics::nalgebra::Isometry3;
use tg_sim::grading::criteria::{GRIP_FORCE, GRIP_TIME, HOLD_TIME, LIFT_HEIGHT, MAX_SLIP};
use tg_sim::{run_episode, ContactFlags, EpisodeGrader, Sim, SimConfig, StepTruth, PHYSICS_DT};
use tg_test_support::scripted::ScriptedGrasp;

/// A quicker scripted grasp than the default one (approach, close, lift 6 cm, hold).
fn quick_grasp(sim: &Sim) -> ScriptedGrasp {
    let mut policy = ScriptedGrasp::new(sim.start().sample.gap);
    policy.approach_speed = 0.02;
    policy.close_time = 1.5;
    policy.lift_speed = 0.03;
    policy
}

#[test]
fn a_grader_fed_from_step_observed_reports_what_run_episode_reports() {
    let can = object("soda_can_heavy");
    let max_time = 12.0;
    for rate in [1000, 100] {
        let config = SimConfig {
            control_rate_hz: rate,
            ..SimConfig::default()
        };
        let mut sim = Sim::with_object(config.clone(), can.clone()).unwrap();
        sim.reset(2).unwrap();
        let mut policy = quick_grasp(&sim);
        let report = run_episode(&mut sim, &mut policy, max_time).unwrap();
        let m = report.metrics;
        assert!(
            m.success,
            "{rate} Hz: the quick grasp lifts and holds: {m:#?}"
        );

        // The same episode by hand: run_episode's loop, the grader fed every physics step.
        let mut sim = Sim::with_object(config, can.clone()).unwrap();
        sim.reset(2).unwrap();
        let mut policy = quick_grasp(&sim);
        let mut grader = EpisodeGrader::begin(sim.step_truth());
        let substeps = (1000 / rate) as u64;
        let (mut command, mut steps, mut observed) = (tg_plant::Command::new(6), 0, 0u64);
        let period = 1.0 / rate as f64;
        let mut last_time = 0.0;
        while sim.time() + 0.5 * period < max_time {
            let cmd = common::act(&mut policy, &sim, &mut command);
            sim.step_observed(&cmd, |truth| {
                assert!(
                    (truth.time - last_time - PHYSICS_DT).abs() < 1e-9,
                    "one truth per physics step: {} after {last_time}",
                    truth.time
                );
                last_time = truth.time;
                observed += 1;
                grader.observe(truth);
            })
            .unwrap();
            steps += 1;
            assert_eq!(observed, steps * substeps);
            assert_eq!(
                sim.step_truth().time,
                last_time,
                "the last truth stays readable"
            );
            if grader.succeeded() {
                break;
            }
        }
        assert_eq!(steps, report.control_steps, "{rate} Hz");
        assert_eq!(observed, sim.physics_steps());
        // Bit for bit, every field.
        assert_eq!(grader.metrics(), m, "{rate} Hz");
        assert_eq!(grader.metrics().duration, sim.time());
        if rate == 100 {
            // Success falls between two control periods: the grader saw the physics steps.
            let k = (m.time_of_success.unwrap() / PHYSICS_DT).round() as u64;
            assert_ne!(k % substeps, 0, "success at {:?}", m.time_of_success);
        }
    }
}

/// A hand-made episode of physics-step truths: the object (its frame at height `z`) and the
/// hand that holds it, 10 cm above it, `slip` higher still.
struct Episode {
    k: u64,
    z: f64,
    slip: f64,
    on_table: bool,
    fingers: bool,
    force: f64,
}

impl Episode {
    fn new() -> Self {
        Episode {
            k: 0,
            z: 0.0,
            slip: 0.0,
            on_table: true,
            fingers: false,
            force: 0.0,
        }
    }

    fn truth(&self) -> StepTruth {
        StepTruth {
            time: self.k as f64 * PHYSICS_DT,
            object_pose: Some(Isometry3::translation(0.4, 0.1, self.z)),
            hand_pose: Isometry3::translation(0.4, 0.1, 0.1 + self.z + self.slip),
            contacts: ContactFlags {
                finger_object: [self.fingers; 2],
                palm_object: false,
                robot_object: self.fingers,
                object_table: self.on_table,
                robot_fixture: false,
            },
            finger_force: [self.force; 2],
            hand_force: 2.0 * self.force,
            penetration: 1e-5,
        }
    }

    /// Plays `steps` physics steps with `change` applied before each.
    fn play(&mut self, g: &mut EpisodeGrader, steps: u64, mut change: impl FnMut(&mut Self)) {
        for _ in 0..steps {
            self.k += 1;
            change(self);
            g.observe(&self.truth());
        }
    }

    /// Grip (from step 1), lift 6 cm in 0.6 s; returns the step the hold starts at.
    fn grip_and_lift(&mut self, g: &mut EpisodeGrader) -> u64 {
        self.play(g, 200, |e| {
            e.fingers = true;
            e.force = 2.0 * GRIP_FORCE;
        });
        let mut hold_start = None;
        self.play(g, 600, |e| {
            e.z += 1e-4;
            e.on_table = false;
            if hold_start.is_none() && e.z >= LIFT_HEIGHT {
                hold_start = Some(e.k);
            }
        });
        hold_start.expect("the lift reaches LIFT_HEIGHT")
    }
}

fn at(k: u64) -> f64 {
    k as f64 * PHYSICS_DT
}

#[test]
fn a_lift_held_for_hold_time_succeeds() {
    let mut e = Episode::new();
    let mut g = EpisodeGrader::begin(&e.truth());
    let k0 = e.grip_and_lift(&mut g);
    let m = g.metrics();
    assert_eq!(m.time_to_first_contact, Some(at(1)));
    assert_eq!(
        m.time_to_grasp,
        Some(at(1)),
        "gripped from step 1 for {GRIP_TIME} s"
    );
    assert_eq!(m.time_to_liftoff, Some(at(201)));
    assert!((m.max_lift - 0.06).abs() < 1e-9, "{}", m.max_lift);
    assert_eq!(m.peak_contact_force, 4.0 * GRIP_FORCE);
    assert_eq!(m.max_penetration, 1e-5);
    assert!(!g.succeeded());
    // Hold still, the object moving in the hand by less than MAX_SLIP.
    let held = (HOLD_TIME / PHYSICS_DT).round() as u64;
    let before = held - (e.k - k0) - 1;
    e.play(&mut g, before, |e| e.slip = 0.5 * MAX_SLIP);
    assert!(!g.succeeded(), "one step short of {HOLD_TIME} s");
    e.play(&mut g, 1, |_| {});
    assert!(g.succeeded());
    let m = g.metrics();
    assert_eq!(m.time_of_success, Some(at(k0 + held)));
    assert!(
        (m.hold_slip - 0.5 * MAX_SLIP).abs() < 1e-9,
        "{}",
        m.hold_slip
    );
    // After success the verdict stays, whatever happens.
    e.play(&mut g, 100, |e| {
        e.z = 0.0;
        e.on_table = true;
    });
    let after = g.metrics();
    assert!(after.success);
    assert_eq!(after.time_of_success, m.time_of_success);
    assert_eq!(after.duration, at(e.k));
}

#[test]
fn slipping_more_than_max_slip_resets_the_hold() {
    let mut e = Episode::new();
    let mut g = EpisodeGrader::begin(&e.truth());
    let k0 = e.grip_and_lift(&mut g);
    let held = (HOLD_TIME / PHYSICS_DT).round() as u64;
    // Hold 1.5 s, then the object slips 1.1 MAX_SLIP down in the hand at one step.
    e.play(&mut g, 1500 - (e.k - k0), |_| {});
    let k_slip = e.k + 1;
    e.play(&mut g, 1, |e| e.slip = 1.1 * MAX_SLIP);
    // Held 2 s since the lift but not since the slip.
    e.play(&mut g, k0 + held - e.k, |_| {});
    assert!(!g.succeeded(), "the slip reset the hold");
    // The new hold starts at the step after the slip.
    let k1 = k_slip + 1;
    e.play(&mut g, k1 + held - e.k - 1, |_| {});
    assert!(!g.succeeded());
    e.play(&mut g, 1, |_| {});
    let m = g.metrics();
    assert!(m.success);
    assert_eq!(m.time_of_success, Some(at(k1 + held)));
    assert_eq!(m.hold_slip, 0.0, "no slip within the successful hold");
}

#[test]
fn touching_the_table_resets_the_hold_and_free_space_grades_nothing() {
    let mut e = Episode::new();
    let mut g = EpisodeGrader::begin(&e.truth());
    let k0 = e.grip_and_lift(&mut g);
    e.play(&mut g, 1000 - (e.k - k0), |_| {});
    let k_touch = e.k + 1;
    e.play(&mut g, 1, |e| e.on_table = true);
    e.play(&mut g, 1, |e| e.on_table = false);
    let held = (HOLD_TIME / PHYSICS_DT).round() as u64;
    e.play(&mut g, k_touch + held - e.k, |_| {});
    assert!(!g.succeeded(), "the touch reset the hold");
    e.play(&mut g, 1, |_| {});
    assert_eq!(g.metrics().time_of_success, Some(at(k_touch + 1 + held)));

    // Without an object nothing is graded; the duration still follows the truths.
    let mut free = Episode::new().truth();
    free.object_pose = None;
    let mut g = EpisodeGrader::begin(&free);
    for k in 1..=500 {
        free.time = at(k);
        free.contacts.robot_object = true;
        free.hand_force = 7.0;
        g.observe(&free);
    }
    let m = g.metrics();
    assert_eq!(m.duration, at(500));
    assert_eq!(
        m,
        tg_sim::EpisodeMetrics {
            duration: at(500),
            ..Default::default()
        }
    );
}
