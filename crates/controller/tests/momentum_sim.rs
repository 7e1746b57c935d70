//! The momentum observer (`estimator.motion = "momentum-observer"`) against the quasi-static
//! estimate, in the rapier simulation where the true contact wrench on the hand is known: fast
//! free motion (no contact: every newton read is phantom) and a contact made at speed.

mod common;

use common::GravityBias;
use tg_controller::{ControllerParams, MotionModel, TactileEstimator, WrenchReading};
use tg_kinematics::nalgebra::Vector6;
use tg_kinematics::{Damping, Frame, Robot, Workspace};
use tg_sim::{JointCommand, ObjectSpec, Scene, SensorBias, Sim, SimConfig};

const RATE: f64 = 1000.0;

fn no_bias() -> SimConfig {
    SimConfig {
        bias: SensorBias::off(),
        ..Default::default()
    }
}

/// The estimator with the rigid-body bias (the simulated sensors are unbiased, so the only
/// error left is the arm's acceleration), no tare, no zero tracking, no deadband: the reading
/// is the low-passed wrench of each motion model.
fn estimator(motion: MotionModel) -> TactileEstimator<GravityBias> {
    let robot = Robot::mico();
    // The perfect bias of the unbiased simulated sensors: C(q, qd) qd + g(q) of the URDF.
    let bias = GravityBias::rigid_body(&robot);
    let mut p = ControllerParams::default();
    p.estimator.tare_time = 0.0;
    p.estimator.zero_tracking_time = 0.0;
    p.estimator.deadband_force = [0.0; 3];
    p.estimator.deadband_torque = [0.0; 3];
    p.estimator.motion = motion;
    TactileEstimator::new(robot, bias, &p, RATE).unwrap()
}

/// Both estimators on one observation.
fn read(both: &mut [TactileEstimator<GravityBias>; 2], sim: &Sim) -> [WrenchReading; 2] {
    let obs = *sim.observation();
    [0, 1].map(|k| both[k].update(&obs.q, &obs.qd, &obs.tau_measured).unwrap())
}

fn force(w: &Vector6<f64>) -> f64 {
    w.fixed_rows::<3>(0).norm()
}

#[test]
fn in_fast_free_motion_the_observer_removes_the_phantom_force() {
    let robot = Robot::mico();
    let start = [1.415, 1.8, 4.263, 0.859, 1.818, 2.134];
    let mut sim = Sim::new(no_bias(), Scene::FreeSpace { start }).unwrap();
    let mut both = [
        estimator(MotionModel::QuasiStatic),
        estimator(MotionModel::MomentumObserver),
    ];
    // Sinusoidal joint velocities at 80 % of each joint's URDF velocity limit, 1.5 Hz, phases
    // spread so the joints do not move in step.
    let limits: Vec<f64> = robot.joints().iter().map(|j| j.limits.velocity).collect();
    let (seconds, skip) = (2.0, 0.3);
    let mut sum2 = [0.0; 2];
    let mut count = 0.0;
    let mut peak_qd: f64 = 0.0;
    for k in 0..(seconds * RATE) as usize {
        let t = k as f64 / RATE;
        let cmd = JointCommand {
            joint_velocity: std::array::from_fn(|i| {
                let phase = i as f64 * 1.1;
                0.8 * limits[i] * (2.0 * std::f64::consts::PI * 1.5 * t + phase).sin()
            }),
            finger: 0.0,
        };
        sim.step(&cmd).unwrap();
        let r = read(&mut both, &sim);
        assert_eq!(sim.ground_truth().tau_ext, [0.0; 6], "no contact");
        if t < skip {
            continue; // the servo's start transient
        }
        peak_qd = peak_qd.max(
            sim.observation()
                .qd
                .iter()
                .map(|v| v.abs())
                .fold(0.0, f64::max),
        );
        for m in 0..2 {
            sum2[m] += force(&r[m].hand_filtered).powi(2);
        }
        count += 1.0;
    }
    let rms = sum2.map(|s| (s / count).sqrt());
    eprintln!(
        "fast free motion (peak |qd| {peak_qd:.2} rad/s, limits {limits:.2?}): RMS |f| \
         quasi-static {:.3} N, momentum observer {:.4} N, ratio {:.1}",
        rms[0],
        rms[1],
        rms[0] / rms[1]
    );
    assert!(peak_qd > 0.5, "the arm moved fast: {peak_qd} rad/s");
    assert!(
        rms[0] > 0.5,
        "the quasi-static estimate sees the motion: {} N",
        rms[0]
    );
    assert!(rms[1] < rms[0] / 10.0, "observer {rms:?}");
    assert!(rms[1] < 0.1, "observer RMS {} N", rms[1]);
}

/// The default `closing.contact_force`, N: the level a contact is read at.
const LEVEL: f64 = 1.5;

/// The first time after `from` at which `f` exceeds `level`, s.
fn onset(series: &[(f64, f64)], from: f64, level: f64) -> Option<f64> {
    series
        .iter()
        .find(|(t, f)| *t >= from && *f > level)
        .map(|(t, _)| *t)
}

/// The hand driven along its +z at `speed` (reached in a 0.1 s ramp) into the
/// backstop-supported can, 0.5 mm past the touch, then held: the observer's force against the true contact force during the hold, and
/// the onset of each estimate against the truth's.
#[test]
fn a_contact_made_at_speed_is_read_by_the_observer() {
    let robot = Robot::mico();
    let mut ws: Workspace = robot.workspace();
    let mut sim =
        Sim::with_object(no_bias(), ObjectSpec::bundled("soda_can_backstop").unwrap()).unwrap();
    sim.reset(3).unwrap();
    let gap = sim.start().sample.gap;
    let speed = 0.1;
    let (push, ramp) = (0.0005, 0.1);
    // The ramp covers half its time's distance at full speed.
    let moving = (gap + push) / speed + ramp / 2.0;
    let total = moving + 0.6;
    let mut both = [
        estimator(MotionModel::QuasiStatic),
        estimator(MotionModel::MomentumObserver),
    ];
    let mut truth = Vec::new();
    let mut est: [Vec<(f64, f64)>; 2] = [Vec::new(), Vec::new()];
    let mut hold_error = [0.0_f64; 2];
    // The truth through the estimator's own 20 Hz low-pass (exact discretisation): what a
    // perfect external-torque estimate would read.
    let a = 1.0 - (-2.0 * std::f64::consts::PI * 20.0 / RATE).exp();
    let mut truth_lp = Vector6::zeros();
    let mut hold_sum2 = [0.0_f64; 2];
    let mut hold_n = 0.0;
    let mut hold_true: f64 = 0.0;
    let mut free_peak = [0.0_f64; 2];
    // Ticks before the touch on which each estimate already reads a contact.
    let mut phantom = [0usize; 2];
    let mut cmd = JointCommand::default();
    while sim.time() < total {
        let twist = if sim.time() < moving {
            Vector6::new(
                0.0,
                0.0,
                speed * (sim.time() / ramp).min(1.0),
                0.0,
                0.0,
                0.0,
            )
        } else {
            Vector6::zeros()
        };
        robot
            .joint_velocities_from_twist(
                &sim.observation().q,
                &twist,
                Frame::Hand,
                &Damping::default(),
                &mut ws,
                &mut cmd.joint_velocity,
            )
            .unwrap();
        sim.step(&cmd).unwrap();
        let r = read(&mut both, &sim);
        let t = sim.time();
        let f_now = sim.ground_truth().contact_wrench_hand;
        truth_lp += (f_now - truth_lp) * a;
        let f_true = truth_lp;
        truth.push((t, force(&f_true)));
        for m in 0..2 {
            est[m].push((t, force(&r[m].hand_filtered)));
            if force(&f_true) == 0.0 && t < moving {
                free_peak[m] = free_peak[m].max(force(&r[m].hand_filtered));
                phantom[m] += usize::from(force(&r[m].hand_filtered) > LEVEL);
            }
            // The hold, from 0.2 s after the push stops (the lags have settled).
            if t > moving + 0.2 {
                let e = (r[m].hand_filtered - f_true).fixed_rows::<3>(0).norm();
                hold_error[m] = hold_error[m].max(e);
                hold_sum2[m] += e * e;
            }
        }
        if t > moving + 0.2 {
            hold_true = hold_true.max(force(&f_true));
            hold_n += 1.0;
        }
    }
    let level = LEVEL;
    let hold_rms = hold_sum2.map(|s| (s / hold_n).sqrt());
    let touch = onset(&truth, 0.0, level).expect("the hand touched the can");
    let first_touch = truth.iter().find(|(_, f)| *f > 0.0).unwrap().0;
    let lag = [0, 1].map(|m| onset(&est[m], first_touch, level).map(|t| t - touch));
    eprintln!(
        "contact at {speed} m/s: true |f| > {level} N at {touch:.3} s; onset lag quasi-static \
         {:?} s, observer {:?} s; before the touch: peak |f| {free_peak:.2?} N, ticks over \
         {level} N {phantom:?}; \
         hold: true |f| {hold_true:.2} N, worst error {hold_error:.3?} N, RMS error {hold_rms:.3?} N",
        lag[0], lag[1]
    );
    assert!(hold_true > 2.0, "the hand presses the can: {hold_true} N");
    // During the hold the observer reads the (low-passed) true force within 10 % of it at
    // worst (measured 6 %: the impact's ringing), and as well as the quasi-static estimate
    // does once the arm is still.
    assert!(
        hold_error[1] < 0.1 * hold_true,
        "observer error {} N on {hold_true} N",
        hold_error[1]
    );
    assert!(
        hold_rms[1] < 1.5 * hold_rms[0] + 0.05,
        "hold RMS error {hold_rms:?}"
    );
    // The approach's own acceleration reads as a contact to the quasi-static estimate (a
    // phantom touch before the real one), never to the observer, which still sees the real
    // touch within a few ticks of the truth.
    assert!(
        phantom[0] > 0,
        "the quasi-static estimate is fooled: {free_peak:?}"
    );
    assert_eq!(phantom[1], 0, "observer phantom ticks: {free_peak:?}");
    assert!(
        free_peak[1] < level / 2.0,
        "the observer reads under half the contact force before the touch: {free_peak:?}"
    );
    let lag_obs = lag[1].expect("the observer sees the contact");
    assert!(
        lag_obs < 0.01,
        "observer onset {lag_obs} s after the truth's"
    );
}
