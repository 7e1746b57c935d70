//! `TactileController::snapshot` / `restore`: a restored controller continues bit-identically
//! from any tick of an attempt (every status it reaches), the snapshot's size does not grow
//! with the ticks run, and bytes that are not a snapshot of this controller are refused.

mod common;

use common::{controller, Fingers, MicoLoop, SpringContact, Q0};
use tg_controller::{
    Command, ControllerError, ControllerParams, SensorSample, SNAPSHOT_MAGIC, SNAPSHOT_VERSION,
};

/// Runs an attempt in `env` for `ticks`; every `every` ticks, snapshots the controller, restores
/// the bytes into a fresh one and steps both on the same samples for `follow` ticks, checking
/// command and state bit for bit. Returns the statuses seen and the snapshot sizes.
fn continue_from_snapshots(
    params: &ControllerParams,
    mut env: MicoLoop,
    rate: f64,
    ticks: usize,
    every: usize,
    follow: usize,
) -> (std::collections::BTreeSet<&'static str>, Vec<usize>) {
    let mut a = controller(params.clone(), rate);
    let (mut cmd_a, mut cmd_b) = (Command::new(6), Command::new(6));
    let mut copy: Option<(tg_controller::TactileController<_>, usize)> = None;
    let (mut seen, mut sizes) = (std::collections::BTreeSet::new(), Vec::new());
    for k in 0..ticks {
        if k % every == 0 {
            let bytes = a.snapshot();
            sizes.push(bytes.len());
            let mut b = controller(params.clone(), rate);
            b.restore(&bytes).unwrap();
            assert_eq!(format!("{:?}", b.state()), format!("{:?}", a.state()));
            copy = Some((b, k + follow));
        }
        env.sense();
        let sample = env.sample();
        let state_a = format!("{:?}", a.step(&sample, &mut cmd_a));
        seen.insert(a.state().status.name());
        if let Some((b, until)) = &mut copy {
            let state_b = format!("{:?}", b.step(&sample, &mut cmd_b));
            let bits = |c: &Command| {
                let mut v: Vec<u64> = c.joint_velocity.iter().map(|x| x.to_bits()).collect();
                v.push(c.finger.to_bits());
                v
            };
            assert_eq!(bits(&cmd_b), bits(&cmd_a), "command at tick {k}");
            assert_eq!(state_b, state_a, "state at tick {k}");
            if k + 1 >= *until {
                copy = None;
            }
        }
        env.apply(&cmd_a);
    }
    (seen, sizes)
}

#[test]
fn a_restored_controller_continues_bit_identically_in_every_phase() {
    let table1 = ControllerParams::named("table1").unwrap();
    for rate in [1000.0, 100.0] {
        let env = MicoLoop::grasp_scene(rate);
        let ticks = (15.0 * rate) as usize;
        let (seen, sizes) =
            continue_from_snapshots(&table1, env, rate, ticks, ticks / 30, ticks / 40);
        for status in ["approaching", "closing", "grasped", "lifting", "lifted"] {
            assert!(seen.contains(status), "{status} not reached: {seen:?}");
        }
        assert!(sizes.iter().all(|s| *s == sizes[0]), "sizes {sizes:?}");
        assert!(sizes[0] < 4096, "a snapshot of {} bytes", sizes[0]);
        // Over force: retreating, then failed.
        let env = MicoLoop::new(
            Q0,
            SpringContact::normal(-0.0002, 1e5),
            Fingers::new(None),
            rate,
        );
        let ticks = (2.0 * rate) as usize;
        let (seen, _) = continue_from_snapshots(&table1, env, rate, ticks, ticks / 20, ticks / 20);
        assert!(
            seen.contains("retreating") && seen.contains("failed"),
            "{seen:?}"
        );
    }
}

#[test]
fn a_faulted_controller_restores_its_fault() {
    let params = ControllerParams::named("table1").unwrap();
    let mut a = controller(params.clone(), 1000.0);
    let mut cmd = Command::new(6);
    let q = Q0;
    let sample = SensorSample {
        t: 0.0,
        q: &q,
        qd: &[0.0; 6],
        tau_s: &[0.0; 6],
        finger_closure: 2.0,
    };
    a.step(&sample, &mut cmd);
    let detail = a.state().status.to_string();
    assert!(
        detail.contains("'finger_closure' is 2, outside [-0.1, 1.5]"),
        "{detail}"
    );
    let mut b = controller(params, 1000.0);
    b.restore(&a.snapshot()).unwrap();
    assert_eq!(b.state().status.to_string(), detail);
}

#[test]
fn bytes_that_are_not_this_controllers_snapshot_are_refused_and_leave_it_reset() {
    let params = ControllerParams::named("table1").unwrap();
    let mut a = controller(params.clone(), 1000.0);
    let mut env = MicoLoop::grasp_scene(1000.0);
    let mut cmd = Command::new(6);
    for _ in 0..200 {
        env.sense();
        a.step(&env.sample(), &mut cmd);
        env.apply(&cmd);
    }
    let good = a.snapshot();
    assert_eq!(&good[..8], SNAPSHOT_MAGIC);
    let mut future = good.clone();
    future[8..12].copy_from_slice(&(SNAPSHOT_VERSION + 1).to_le_bytes());
    let mut flag = good.clone();
    // The estimator's `filtered` option flag follows the four torque vectors (4 x 6 words).
    flag[16 + 8 * 24..16 + 8 * 25].copy_from_slice(&0.5f64.to_le_bytes());
    let cases: [(&[u8], &str); 5] = [
        (&good[..good.len() - 8], "ends early"),
        (
            &[good.as_slice(), &[0u8; 8]].concat(),
            "words, a 6-joint controller's state has",
        ),
        (&future, &format!("version {}", SNAPSHOT_VERSION + 1)),
        (&flag, "a flag is 0.5"),
        (b"not a snapshot at all", "not a controller snapshot"),
    ];
    for (bytes, expected) in cases {
        let mut b = controller(params.clone(), 1000.0);
        b.restore(&good).unwrap();
        let e = b.restore(bytes).unwrap_err();
        assert!(matches!(e, ControllerError::Snapshot { .. }), "{e:?}");
        assert!(
            e.to_string().contains(expected),
            "{e} (expected '{expected}')"
        );
        assert_eq!(b.state().t, 0.0, "not reset after a refused snapshot");
        assert_eq!(b.state().status.name(), "approaching");
    }
}

/// With `estimator.motion = "momentum-observer"` the observer's state is in the snapshot too.
#[test]
fn a_restored_controller_with_the_momentum_observer_continues_bit_identically() {
    let mut params = ControllerParams::named("table1").unwrap();
    params.estimator.motion = tg_controller::MotionModel::MomentumObserver;
    let rate = 1000.0;
    let env = MicoLoop::grasp_scene(rate);
    let ticks = (15.0 * rate) as usize;
    let (seen, sizes) = continue_from_snapshots(&params, env, rate, ticks, ticks / 30, ticks / 40);
    for status in ["approaching", "closing", "grasped"] {
        assert!(seen.contains(status), "{status} not reached: {seen:?}");
    }
    assert!(sizes.iter().all(|s| *s == sizes[0]), "sizes {sizes:?}");
}
