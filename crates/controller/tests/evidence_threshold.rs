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
