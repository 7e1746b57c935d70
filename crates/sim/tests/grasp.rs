//! A scripted grasp: approach, close the fingers on the can, lift, hold. The can must not
//! fall, and the contact read-back must obey Newton's second law on the object throughout.

mod common;

use common::{object, phase, TwistPolicy};
use tg_kinematics::nalgebra::Vector3;
use tg_kinematics::Frame;
use tg_sim::grading::criteria::{HOLD_TIME, LIFT_HEIGHT};
use tg_sim::{EpisodeGrader, SensorBias, Sim, SimConfig};

#[test]
fn a_held_can_does_not_fall() {
    let can = object("soda_can");
    let mass = can.mass;
    let config = SimConfig {
        bias: SensorBias::off(),
        ..Default::default()
    };
    let mut sim = Sim::with_object(config, can).unwrap();
    sim.reset(1).unwrap();
    let gap = sim.start().sample.gap;
    let approach = (gap - 0.005) / 0.01;
    let mut policy = TwistPolicy::new(vec![
        phase(approach, Frame::Hand, [0.0, 0.0, 0.01], 0.0),
        phase(2.5, Frame::Hand, [0.0, 0.0, 0.0], 1.0),
        phase(3.5, Frame::Base, [0.0, 0.0, 0.02], 1.0),
        phase(10.0, Frame::Base, [0.0, 0.0, 0.0], 1.0),
    ]);
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let mut v_prev = sim.ground_truth().object_velocity.unwrap();
    let mut worst_newton: f64 = 0.0;
    let mut hold_sum = Vector3::zeros();
    let mut hold_n = 0.0;
    // A manual loop rather than run_episode, which stops at success: hold for the full time.
    let mut command = tg_plant::Command::new(6);
    let mut grader = EpisodeGrader::begin(sim.step_truth());
    while sim.time() < approach + 12.0 {
        let cmd = common::act(&mut policy, &sim, &mut command);
        sim.step_observed(&cmd, |t| grader.observe(t)).unwrap();
        let truth = sim.ground_truth();
        let v = truth.object_velocity.unwrap();
        let newton = (v - v_prev) / 1e-3 * mass - gravity * mass;
        v_prev = v;
        worst_newton = worst_newton.max((newton - truth.object_contact_force).norm());
        if sim.time() > approach + 7.0 {
            // Holding still: on average the hand carries the weight, the reaction on it
            // points down.
            hold_sum += truth.contact_wrench_base.fixed_rows::<3>(0).into_owned();
            hold_n += 1.0;
        }
    }
    let m = grader.metrics();
    let hold_weight_error = (hold_sum / hold_n - gravity * mass).norm();
    eprintln!("{m:#?}\nworst Newton residual {worst_newton:.2e} N, hold weight error {hold_weight_error:.2e} N");
    assert!(m.time_to_grasp.is_some(), "both fingers gripped");
    assert!(m.max_lift >= LIFT_HEIGHT, "lifted {} m", m.max_lift);
    assert!(m.success, "held {HOLD_TIME} s without slipping");
    assert!(m.hold_slip < 0.002, "slip {} m", m.hold_slip);
    assert!(m.max_penetration < 1e-3);
    assert!(
        worst_newton < 0.05,
        "contact read-back vs m (a - g) on the object: {worst_newton} N"
    );
    assert!(
        hold_n > 100.0 && hold_weight_error < 0.02 * mass * 9.81,
        "hand carries the weight: error {hold_weight_error} N"
    );
    // The object is still in the hand at the end, above its start.
    let end = sim.ground_truth().object_pose.unwrap().translation.z;
    assert!(end > LIFT_HEIGHT, "the can is still up at the end: {end}");
}
