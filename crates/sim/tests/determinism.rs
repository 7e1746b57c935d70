//! Same object file, seed and commands: bit-identical trajectories.

mod common;

use common::object;
use tg_sim::{JointCommand, Sim, SimConfig};

/// A command sequence that makes contact (approach), closes the fingers and moves.
fn command(k: usize) -> JointCommand {
    let t = k as f64 * 1e-3;
    JointCommand {
        joint_velocity: [
            0.02 * (3.0 * t).sin(),
            0.03,
            -0.03,
            0.05 * t.cos(),
            0.0,
            0.04,
        ],
        finger: if t > 0.5 { 0.8 } else { 0.0 },
    }
}

fn trajectory(sim: &mut Sim, seed: u64, steps: usize) -> Vec<u64> {
    sim.reset(seed).unwrap();
    (0..steps)
        .map(|k| {
            sim.step(&command(k)).unwrap();
            sim.state_hash()
        })
        .collect()
}

#[test]
fn same_scene_seed_and_commands_give_identical_bits() {
    let config = SimConfig::default(); // bias on: noise and drift are seeded too
    let mut a = Sim::with_object(config.clone(), object("soda_can")).unwrap();
    let mut b = Sim::with_object(config.clone(), object("soda_can")).unwrap();
    let first = trajectory(&mut a, 42, 1500);
    // A fresh simulation, and one that ran another episode before: the same bits.
    assert_eq!(first, trajectory(&mut b, 42, 1500));
    trajectory(&mut a, 7, 700);
    assert_eq!(first, trajectory(&mut a, 42, 1500));
    // The observations too.
    let obs_a = *a.observation();
    trajectory(&mut b, 42, 1500);
    assert_eq!(obs_a, *b.observation());
    // Another seed is another episode.
    assert_ne!(first, trajectory(&mut b, 43, 1500));
}

#[test]
fn episodes_are_identical_on_other_threads() {
    let config = SimConfig::default();
    let here = {
        let mut sim = Sim::with_object(config.clone(), object("box")).unwrap();
        trajectory(&mut sim, 5, 600)
    };
    let there = std::thread::spawn(move || {
        let mut sim = Sim::with_object(config, object("box")).unwrap();
        trajectory(&mut sim, 5, 600)
    })
    .join()
    .unwrap();
    assert_eq!(here, there);
}
