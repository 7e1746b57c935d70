//! A tick of the loop allocates nothing once the loop is made (the shared counting allocator,
//! this thread's allocations only), whatever stops it.

use std::convert::Infallible;

use tg_plant::{Command, ControlLoop, Flow, Plant, Policy, Replay, SensorSample, Stop, Tick};
use tg_test_support::alloc::{allocations_on_this_thread, counter_is_installed, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Six joints integrating their commands, with a truth (the commanded speed's norm).
struct Arm {
    t: f64,
    q: [f64; 6],
    qd: [f64; 6],
    truth: f64,
}

impl Plant for Arm {
    type Truth = f64;
    type Error = Infallible;
    fn dof(&self) -> usize {
        6
    }
    fn period(&self) -> f64 {
        0.001
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn sample(&self) -> SensorSample<'_> {
        SensorSample {
            t: self.t,
            q: &self.q,
            qd: &self.qd,
            tau_s: &self.qd,
            finger_closure: 0.0,
        }
    }
    fn apply(&mut self, command: &Command) -> Result<(), Infallible> {
        for (j, v) in command.joint_velocity.iter().enumerate() {
            self.qd[j] = *v;
            self.q[j] += v * 0.001;
        }
        self.truth = self.qd.iter().map(|v| v * v).sum::<f64>().sqrt();
        self.t += 0.001;
        Ok(())
    }
    fn truth(&self) -> Option<&f64> {
        Some(&self.truth)
    }
}

struct Spring {
    state: [f64; 2],
}

impl Policy for Spring {
    type State = [f64; 2];
    fn act(&mut self, sample: &SensorSample<'_>, command: &mut Command) {
        for (v, q) in command.joint_velocity.iter_mut().zip(sample.q) {
            *v = 1.0 - q;
        }
        command.finger = sample.t;
        self.state = [sample.t, command.joint_velocity[0]];
    }
    fn state(&self) -> &[f64; 2] {
        &self.state
    }
}

#[test]
fn ticks_and_runs_allocate_nothing() {
    assert!(counter_is_installed());
    let mut plant = Arm {
        t: 0.0,
        q: [0.0; 6],
        qd: [0.0; 6],
        truth: 0.0,
    };
    let mut policy = Spring { state: [0.0; 2] };
    let mut control = ControlLoop::for_plant(&plant);
    let (mut sum, mut seen) = (0.0, 0u64);
    let mut sums = |tick: &Tick<'_, [f64; 2], f64>| {
        sum += tick.truth.copied().unwrap_or(f64::NAN) + tick.state[1] + tick.sample.q[5];
        Flow::Continue
    };
    let mut count = |tick: &Tick<'_, [f64; 2], f64>| {
        seen = tick.index + 1;
        if tick.sample.t > 0.5 {
            Flow::Stop
        } else {
            Flow::Continue
        }
    };
    let never = || false;
    let before = allocations_on_this_thread();
    for _ in 0..100 {
        control
            .tick(&mut plant, &mut policy, &mut [&mut sums, &mut count])
            .unwrap();
    }
    let stop = Stop::at(2.0).or_when(&never);
    let ended = control
        .run(&mut plant, &mut policy, &mut [&mut sums, &mut count], &stop)
        .unwrap();
    let allocations = allocations_on_this_thread() - before;
    assert_eq!(allocations, 0);
    assert_eq!(ended, tg_plant::Ended::ObserverStopped);
    assert_eq!(seen, control.ticks());
    assert!(control.ticks() > 500 && sum.is_finite());
}

#[test]
fn a_replay_allocates_nothing() {
    let t: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
    let q = vec![0.5; 6000];
    let mut log = Replay::new(&t, &q, &q, &q, 6, 1e-3).unwrap();
    let mut policy = Spring { state: [0.0; 2] };
    let mut control = ControlLoop::for_plant(&log);
    let mut last = 0.0;
    let mut obs = |tick: &Tick<'_, [f64; 2], ()>| {
        last = tick.sample.t;
        Flow::Continue
    };
    let before = allocations_on_this_thread();
    control
        .run(&mut log, &mut policy, &mut [&mut obs], &Stop::never())
        .unwrap();
    assert_eq!(allocations_on_this_thread() - before, 0);
    assert_eq!((control.ticks(), last), (1000, t[999]));
}
