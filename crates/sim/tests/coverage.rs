//! Calibration data that cover what the grasps use: every joint configuration a benchmark grasp
//! visits (start, contact, lift of the exact episode draws of `data/objects/bench.toml`) must
//! have a collected free-motion sample near it. The covering plan is built from other samples
//! (range corners and other random draws), so the benchmark's own draws are held out.

use tg_sim::{
    collect_free_motion, coverage_distances, sample_configurations, scene_configurations,
    ExcitationPlan, GraspPhase, ObjectSet, SceneConfiguration, SimConfig, APPROACH_SPEEDS,
};

fn bench() -> ObjectSet {
    ObjectSet::from_file(format!(
        "{}/../../data/objects/bench.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn episode_configurations(set: &ObjectSet) -> Vec<SceneConfiguration> {
    set.episodes()
        .into_iter()
        .flat_map(|(object, seed)| {
            sample_configurations(object, &[object.sample_start(seed)]).unwrap()
        })
        .collect()
}

#[test]
fn scene_configurations_follow_the_approach_and_the_lift() {
    let set = bench();
    let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
    let configs = scene_configurations(&objects, 2, 5).unwrap();
    assert_eq!(configs.len() % 3, 0);
    let robot = tg_kinematics::Robot::mico();
    let mut ws = robot.workspace();
    for grasp in configs.chunks_exact(3) {
        let [start, contact, lift] = grasp else {
            unreachable!()
        };
        assert_eq!(
            (start.phase, contact.phase, lift.phase),
            (GraspPhase::Start, GraspPhase::Contact, GraspPhase::Lift)
        );
        let p = |q: &[f64; 6], ws: &mut tg_kinematics::Workspace| robot.forward(q, ws).unwrap();
        let (a, b, c) = (p(&start.q, &mut ws), p(&contact.q, &mut ws), p(&lift.q, &mut ws));
        // Contact: the hand moved by the gap along its own z; lift: 6 cm straight up.
        let along = a.inverse_transform_vector(&(b.translation.vector - a.translation.vector));
        assert!(
            (along.z - start.sample.gap).abs() < 1e-5 && along.xy().norm() < 1e-5,
            "{}: {along:?}",
            start.scene
        );
        let up = c.translation.vector - b.translation.vector;
        assert!((up.z - tg_sim::SCENE_LIFT).abs() < 1e-5 && up.xy().norm() < 1e-5);
        assert!(b.rotation.angle_to(&a.rotation) < 1e-5);
    }
}

#[test]
fn the_covering_plan_reaches_every_benchmark_configuration_and_the_default_does_not() {
    let set = bench();
    let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
    let held_out: Vec<[f64; 6]> = episode_configurations(&set).iter().map(|c| c.q).collect();
    let configs = scene_configurations(&objects, 4, 0).unwrap();
    let duration = 240.0;
    let config = SimConfig::default();

    let covering = ExcitationPlan::covering(&configs, duration).unwrap();
    let log = collect_free_motion(&config, &covering).unwrap();
    assert_eq!(log.contact_rows, 0, "the arm touched the table");
    assert_eq!(log.skipped_moves, 0, "every centre and tour move is reachable");
    let near = coverage_distances(&log.q, &held_out);
    let worst = near.iter().copied().fold(0.0, f64::max);

    let default = ExcitationPlan {
        duration,
        ..Default::default()
    };
    let old = collect_free_motion(&config, &default).unwrap();
    assert_eq!(old.contact_rows, 0);
    let far = coverage_distances(&old.q, &held_out);
    let old_worst = far.iter().copied().fold(0.0, f64::max);
    let old_outside = far.iter().filter(|d| **d > BOUND).count();
    eprintln!(
        "largest distance to the nearest sample over {} benchmark configurations: \
         covering {worst:.3} rad, default {old_worst:.3} rad ({old_outside} beyond {BOUND} rad)",
        held_out.len()
    );
    // Measured (240 s, seed 0): covering 0.031 rad, default 1.28 rad with 198 of 330
    // configurations beyond the bound. The bound sits well above the covering plan's worst
    // case (tracking error plus the spread between the tour's samples and the held-out draws)
    // and far below the default's.
    assert!(worst <= BOUND, "covering plan: worst {worst:.3} rad");
    assert!(old_worst > 4.0 * BOUND, "default plan: worst {old_worst:.3} rad");
    assert!(
        old_outside * 4 > held_out.len(),
        "default plan: only {old_outside} beyond the bound"
    );

    // The approach's joint speeds (inside the tanh(qd / 0.01) transition) are in the data: a
    // clear share of the rows has a moving joint slower than the fastest approach speed.
    let slow = (0..log.rows)
        .filter(|&r| {
            log.qd[6 * r..6 * r + 6]
                .iter()
                .any(|v| v.abs() > 0.002 && v.abs() < APPROACH_SPEEDS[2])
        })
        .count() as f64
        / log.rows as f64;
    assert!(slow > 0.15, "only {:.1} % slow rows", 100.0 * slow);
}

/// Coverage bound of the covering plan, rad (largest joint difference to the nearest sample).
const BOUND: f64 = 0.1;
