//! A simulation step allocates nothing once the scene is built and its contacts exist: `Sim`
//! owns every buffer it touches (sensor model, bias state, contact sums), and rapier reuses its
//! own once the contact set stops growing. Counted on this thread by the shared counting
//! allocator, through free motion, the approach, the contact, the closing and the lift.

use tg_sim::{JointCommand, ObjectSpec, Policy, Sim, SimConfig};
use tg_test_support::alloc::{allocations_on_this_thread, counter_is_installed, CountingAllocator};
use tg_test_support::scripted::ScriptedGrasp;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn steps_allocate_nothing_after_the_first_contacts() {
    assert!(counter_is_installed());
    let can = ObjectSpec::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/objects/soda_can_heavy.toml"
    ))
    .unwrap();
    let mut sim = Sim::with_object(SimConfig::default(), can).unwrap();
    sim.reset(2).unwrap();
    let mut policy = ScriptedGrasp::new(sim.start().sample.gap);
    let mut cmd = JointCommand::default();
    let period = 1.0 / sim.config().control_rate_hz as f64;
    let end = policy.lift_end() + 1.0;
    // Per phase: allocations counted while the policy drives the grasp. The first steps after
    // the reset and the first contact are where rapier sizes its pools; every phase after the
    // first contact must then be free of allocation.
    let mut per_phase: Vec<(&str, u64, u64)> = Vec::new();
    let phases = [
        ("approach", policy.approach_end() - 0.5),
        ("contact", policy.approach_end() + 0.5),
        ("closing", policy.approach_end() + policy.close_time),
        ("lift", policy.lift_end()),
        ("hold", end),
    ];
    for (name, until) in phases {
        let before = allocations_on_this_thread();
        let mut steps = 0;
        while sim.time() + 0.5 * period < until {
            policy.act(sim.observation(), &mut cmd);
            sim.step(&cmd).unwrap();
            steps += 1;
        }
        per_phase.push((name, steps, allocations_on_this_thread() - before));
    }
    eprintln!("(phase, control steps, allocations): {per_phase:?}");
    assert!(per_phase.iter().all(|&(_, steps, _)| steps > 100), "{per_phase:?}");
    for &(name, _, allocations) in &per_phase[2..] {
        assert_eq!(allocations, 0, "{name}: {per_phase:?}");
    }
}
