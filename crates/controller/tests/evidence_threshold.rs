//! The contact detector fires on evidence: a threshold that grows with the bias model's
//! predictive uncertainty beyond its typical residual, so an uncertain model waits.

mod common;

use common::{Fingers, GravityBias, MicoLoop, SpringContact, Q0};
use tg_calibration::{BiasModel, BiasWorkspace, WorkspaceShape};
use tg_controller::{ClosingRule, Command, ControllerParams, TactileController};
use tg_kinematics::Robot;

/// Exact gravity, but reporting `extra` N m of predictive std on every joint beyond its
/// typical residual (as an ensemble does where it extrapolates).
#[derive(Debug)]
struct Unsure {
    inner: GravityBias,
    extra: f64,
}

impl BiasModel for Unsure {
    fn dof(&self) -> usize {
        6
    }
    fn workspace_shape(&self) -> &WorkspaceShape {
        self.inner.workspace_shape()
    }
    fn workspace(&self) -> BiasWorkspace {
        self.inner.workspace()
    }
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        self.inner.predict(q, qd, ws, tau_bias);
    }
    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        std: &mut [f64],
    ) {
        self.inner.predict(q, qd, ws, tau_bias);
        for (s, typical) in std.iter_mut().zip(self.inner.residual_std()) {
            *s = (typical * typical + self.extra * self.extra).sqrt();
        }
    }
    fn residual_std(&self) -> &[f64] {
        self.inner.residual_std()
    }
    fn kind_name(&self) -> &'static str {
        "test-unsure"
    }
}

/// Time of the detected contact and |f| (thresholded estimate) then.
fn detect(extra: f64) -> (f64, f64, f64) {
    let mut p = ControllerParams::default();
    p.closing.rule = ClosingRule::Disabled;
    p.estimator.tare_time = 0.0;
    // The soft surface's slow rise would be confirmed as a steady push first
    // (`tests/steady_push.rs`): this test is about the contact test's evidence term alone.
    p.closing.contact_sustained_time = 0.0;
    let robot = Robot::mico();
    let bias = Unsure {
        inner: GravityBias::new(&robot),
        extra,
    };
    let mut ctrl = TactileController::new(robot, bias, p, 1000.0).unwrap();
    // A soft surface 10 mm ahead: the force grows slowly after the touch.
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(0.01, 200.0),
        Fingers::new(None),
        1000.0,
    );
    let mut cmd = Command::new(6);
    for _ in 0..20_000 {
        let state = env.tick(&mut ctrl, &mut cmd).clone();
        if let Some(t) = state.t_contact {
            let f = state.wrench.hand.fixed_rows::<3>(0).norm();
            let excess = state.wrench.sigma_excess_hand.fixed_rows::<3>(0).norm();
            return (t, f, excess);
        }
    }
    panic!("no contact with extra sigma {extra}");
}

#[test]
fn an_uncertain_model_needs_more_evidence_before_it_calls_contact() {
    let k = ControllerParams::default().closing.contact_sigma;
    let floor = ControllerParams::default().closing.contact_force;
    let (t_sure, f_sure, excess_sure) = detect(0.0);
    let (t_unsure, f_unsure, excess_unsure) = detect(0.02);
    // A model as sure as usual gets the fixed threshold.
    assert_eq!(excess_sure, 0.0);
    assert!(f_sure > floor && f_sure < floor + 0.2, "{f_sure}");
    // 0.02 N m per joint beyond the usual propagates to a sizeable hand-force sigma, and the
    // detection waits until the reading stands k of them above the floor.
    assert!(excess_unsure > 0.05, "{excess_unsure}");
    assert!(
        f_unsure > floor + k * excess_unsure,
        "{f_unsure} vs {excess_unsure}"
    );
    assert!(t_unsure > t_sure + 0.1, "{t_unsure} vs {t_sure}");
}

/// The contact time of an approach towards a stiff surface 10 mm ahead, with a 20 ms burst of
/// a 3 N phantom force (a transient of the arm's own motion) at 0.5 s, and the time the true
/// force first passed the contact threshold.
fn detect_with_transient(hold: f64) -> (f64, f64) {
    let mut p = ControllerParams::default();
    p.closing.rule = ClosingRule::Disabled;
    p.closing.contact_hold_time = hold;
    p.estimator.tare_time = 0.0;
    // The burst comes 0.6 mm into the approach, where the start check would refuse it: this
    // test is about the hold alone.
    p.closing.contact_min_travel = 0.0;
    let floor = p.closing.contact_force;
    let robot = Robot::mico();
    let mut ctrl =
        TactileController::new(robot.clone(), GravityBias::new(&robot), p, 1000.0).unwrap();
    let mut env = MicoLoop::new(
        Q0,
        SpringContact::normal(0.01, 2000.0),
        Fingers::new(None),
        1000.0,
    );
    let mut cmd = Command::new(6);
    let phantom = tg_kinematics::nalgebra::Vector6::new(0.0, 0.0, -3.0, 0.0, 0.0, 0.0);
    let mut t_true = f64::INFINITY;
    for _ in 0..20_000 {
        env.sense();
        if (0.5..0.52).contains(&env.t) {
            env.add_phantom(&phantom);
        }
        if t_true.is_infinite() && env.true_wrench_hand.fixed_rows::<3>(0).norm() > floor {
            t_true = env.t;
        }
        let state = ctrl.step(&env.sample(), &mut cmd).clone();
        env.apply(&cmd);
        if let Some(t) = state.t_contact {
            return (t, t_true);
        }
    }
    panic!("no contact with hold time {hold}");
}

#[test]
fn a_transient_shorter_than_the_hold_time_is_not_a_contact() {
    let hold = ControllerParams::default().closing.contact_hold_time;
    assert!(
        hold > 0.02,
        "the default hold must outlast a 20 ms transient: {hold}"
    );
    // Without a hold the burst is taken for a touch.
    let (t_now, _) = detect_with_transient(0.0);
    assert!((0.5..0.53).contains(&t_now), "{t_now}");
    // With it the detector waits for the surface, and confirms the touch `hold` after the
    // filtered estimate crossed the threshold (the 20 Hz low-pass lags the truth by ~8 ms).
    let (t_held, t_true) = detect_with_transient(hold);
    assert!(t_true > 1.0, "{t_true}");
    let lag = t_held - t_true;
    assert!(
        lag >= hold && lag < hold + 0.03,
        "{t_held} vs true {t_true}"
    );
}
