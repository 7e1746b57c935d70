//! Stepping a grasp and grading it allocates nothing once the simulation is built: the
//! observer path (`Sim::step_observed` -> `EpisodeGrader::observe`) included (the shared
//! counting allocator, this thread's allocations).

mod common;

use common::object;
use tg_sim::{EpisodeGrader, Sim, SimConfig};
use tg_test_support::alloc::{allocations_on_this_thread, counter_is_installed, CountingAllocator};
use tg_test_support::scripted::ScriptedGrasp;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Rapier's own step allocates (about ten times per physics step, in its solver), so the
/// test compares: the grader allocates nothing, and a control step with the grader observing
/// allocates exactly what the same step without an observer does, at 1 kHz and at 100 Hz
/// (ten physics steps per control step), through approach, contact and grasp.
#[test]
fn grading_an_episode_adds_no_allocation_to_the_step() {
    assert!(counter_is_installed());
    let count = allocations_on_this_thread;
    for rate in [1000, 100] {
        let config = SimConfig {
            control_rate_hz: rate,
            ..SimConfig::default()
        };
        let mut plain = Sim::with_object(config.clone(), object("soda_can_heavy")).unwrap();
        let mut graded = Sim::with_object(config, object("soda_can_heavy")).unwrap();
        plain.reset(2).unwrap();
        graded.reset(2).unwrap();
        let mut policy = ScriptedGrasp::new(graded.start().sample.gap);
        let mut grader = EpisodeGrader::begin(graded.step_truth());
        let mut command = tg_plant::Command::new(6);
        let (mut in_observer, mut observed) = (0, 0);
        while graded.time() < 7.0 {
            let cmd = common::act(&mut policy, &graded, &mut command);
            let before = count();
            plain.step(&cmd).unwrap();
            let without = count() - before;
            let before = count();
            graded
                .step_observed(&cmd, |truth| {
                    let before = count();
                    grader.observe(truth);
                    in_observer += count() - before;
                    observed += 1;
                })
                .unwrap();
            let with = count() - before;
            assert_eq!(
                with,
                without,
                "{rate} Hz, t = {}: the observed step allocated {with} times, the plain one {without}",
                graded.time()
            );
        }
        assert_eq!(in_observer, 0, "{rate} Hz: the grader allocated");
        assert_eq!(observed, graded.physics_steps());
        assert_eq!(
            plain.state_hash(),
            graded.state_hash(),
            "observing changes nothing"
        );
        let m = grader.metrics();
        assert!(
            m.time_to_grasp.is_some(),
            "{rate} Hz: the episode reached the grasp: {m:?}"
        );
    }
}
