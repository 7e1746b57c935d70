//! Cost of one 1 kHz physics step (free space, and holding a can: contacts on both fingers and
//! the palm), and of a reset (IK + world rebuild).
//!
//! `cargo bench -p tg-sim --bench sim -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tg_plant::{Command, Plant, Policy};
use tg_sim::excitation::GRASP_WORKSPACE_CENTER;
use tg_sim::{JointCommand, ObjectSpec, Scene, Sim, SimConfig};
use tg_test_support::scripted::ScriptedGrasp;

fn can() -> ObjectSpec {
    ObjectSpec::bundled("soda_can").unwrap()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    let mut free = Sim::new(
        SimConfig::default(),
        Scene::FreeSpace {
            start: GRASP_WORKSPACE_CENTER,
        },
    )
    .unwrap();
    let still = JointCommand::default();
    group.bench_function("free_space_1khz", |b| {
        b.iter(|| black_box(free.step(&still).unwrap().t))
    });

    // Run the scripted grasp until the can is held, then measure the holding steps.
    let mut held = Sim::with_object(SimConfig::default(), can()).unwrap();
    held.reset(1).unwrap();
    let mut policy = ScriptedGrasp::new(held.start().sample.gap);
    let mut command = Command::new(6);
    let mut cmd = JointCommand::default();
    while held.time() < policy.lift_end() + 0.5 {
        policy.act(&held.sample(), &mut command);
        cmd = JointCommand::from_command(&command).unwrap();
        held.step(&cmd).unwrap();
    }
    assert!(held.ground_truth().contacts.finger_object == [true, true]);
    eprintln!(
        "holding: {} contact points",
        held.ground_truth().contact_points
    );
    group.bench_function("holding_can_1khz", |b| {
        b.iter(|| black_box(held.step(&cmd).unwrap().t))
    });
    group.finish();

    let mut sim = Sim::with_object(SimConfig::default(), can()).unwrap();
    let mut seed = 0;
    c.bench_function("reset/soda_can", |b| {
        b.iter(|| {
            seed += 1;
            black_box(sim.reset(seed).unwrap().t)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
