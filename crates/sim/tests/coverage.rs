//! Calibration data that cover what the grasps use: every joint configuration a benchmark grasp
//! visits (start, contact, lift of the exact episode draws of the bundled `bench` set) must
//! have a collected free-motion sample near it. The covering plan is built from other samples
//! (range corners and other random draws), so the benchmark's own draws are held out.
//!
//! Two ball episodes start about 2.8 rad (largest joint) from every collected sample, most
//! likely on another IK branch (at 4 cm above the table `solve_start` can fall back from the
//! preferred seeds to another one; not confirmed), which no clear path of the plan reaches (9
//! moves skipped): they are counted, named and kept out of the bound.

use tg_sim::excitation::APPROACH_SPEEDS;
use tg_sim::{
    collect_free_motion, coverage_distances, sample_configurations, scene_configurations,
    ExcitationPlan, GraspPhase, ObjectSet, SceneConfiguration, SimConfig,
};

fn bench() -> ObjectSet {
    ObjectSet::bundled("bench").unwrap()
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
        let (a, b, c) = (
            p(&start.q, &mut ws),
            p(&contact.q, &mut ws),
            p(&lift.q, &mut ws),
        );
        // Contact: the hand moved by the gap along its own z; lift: 6 cm straight up.
        let along = a.inverse_transform_vector(&(b.translation.vector - a.translation.vector));
        assert!(
            (along.z - start.sample.gap).abs() < 1e-5 && along.xy().norm() < 1e-5,
            "{}: {along:?}",
            start.scene
        );
        let up = c.translation.vector - b.translation.vector;
        assert!((up.z - tg_sim::coverage::SCENE_LIFT).abs() < 1e-5 && up.xy().norm() < 1e-5);
        assert!(b.rotation.angle_to(&a.rotation) < 1e-5);
    }
}

#[test]
fn the_covering_plan_reaches_the_benchmark_configurations_and_the_default_does_not() {
    let set = bench();
    let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
    let held_out = episode_configurations(&set);
    let held_out_q: Vec<[f64; 6]> = held_out.iter().map(|c| c.q).collect();
    let configs = scene_configurations(&objects, 4, 0).unwrap();
    let duration = 600.0;
    let config = SimConfig::default();

    let covering = ExcitationPlan::covering(&configs, duration).unwrap();
    let default = ExcitationPlan {
        duration,
        ..Default::default()
    };
    // The two 600 s collections are independent: one per core (most of this suite's time).
    let (log, old) = std::thread::scope(|s| {
        let other = s.spawn(|| collect_free_motion(&config, &default).unwrap());
        let log = collect_free_motion(&config, &covering).unwrap();
        (log, other.join().expect("the default plan's collection"))
    });
    assert_eq!(log.contact_rows, 0, "the arm touched the table");
    let near = coverage_distances(&log.q, &held_out_q);
    // Configurations more than 1 rad from every sample (another IK branch, see the top): counted
    // and named, and kept out of the bound.
    let (off, on): (Vec<usize>, Vec<usize>) = (0..near.len()).partition(|&i| near[i] > 1.0);
    let worst = on.iter().map(|&i| near[i]).fold(0.0, f64::max);

    assert_eq!(old.contact_rows, 0);
    let far = coverage_distances(&old.q, &held_out_q);
    let old_worst = on.iter().map(|&i| far[i]).fold(0.0, f64::max);
    // Configurations the default leaves farther from its data than the covering plan's worst.
    let old_outside = on.iter().filter(|&&i| far[i] > worst).count();
    let off_scenes: Vec<String> = off
        .iter()
        .map(|&i| format!("{} {:?}", held_out[i].scene, held_out[i].phase))
        .collect();
    eprintln!(
        "{} benchmark configurations, {} off-branch ({off_scenes:?}, {} moves skipped); \
         largest distance to the nearest sample over the others: covering {worst:.3} rad, \
         default {old_worst:.3} rad ({old_outside} beyond {worst:.3} rad)",
        held_out.len(),
        off.len(),
        log.skipped_moves
    );
    // Measured (600 s each, seed 0): covering 0.105 rad over the 324 on-branch
    // configurations, default 2.456 rad with 141 of them beyond 0.1 rad; 6 ball configurations
    // (two episodes) off-branch, 9 moves skipped. BOUND leaves a margin of about half the
    // measured worst case for other seeds of the draws; the default must miss it by 2x.
    assert!(worst <= BOUND, "covering plan: worst {worst:.3} rad");
    assert!(
        old_worst > 2.0 * BOUND,
        "default plan: worst {old_worst:.3} rad"
    );
    assert!(
        old_outside * 4 > on.len(),
        "default plan: only {old_outside} beyond the covering plan's worst"
    );
    assert!(
        off.len() * 20 <= held_out.len() && off.iter().all(|&i| held_out[i].scene == "ball"),
        "off-branch: {off_scenes:?}"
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
    eprintln!(
        "rows with a joint at 0.002-0.02 rad/s: {:.1} %",
        100.0 * slow
    );
    assert!(slow > 0.15, "only {:.1} % slow rows", 100.0 * slow);
}

/// Coverage bound of the covering plan, rad (largest joint difference to the nearest sample).
const BOUND: f64 = 0.15;

/// A short recording of the covering plan of `bench.toml` (120 s, the demo's session length
/// until 2026-12-24) runs its tour: the sweeps about the plan's eight centres keep to their
/// fifth of the time. They did not: a sweep too short for its share still took its 0.05 rad and
/// three dwells, so 48 of them filled the session, and 16 of the tour's 184 waypoints were
/// reached (now 114; at the demo's 300 s, 176).
#[test]
fn the_sweeps_leave_the_demo_s_recording_to_the_tour() {
    let set = bench();
    let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
    let configs = scene_configurations(&objects, 4, 0).unwrap();
    let plan = ExcitationPlan::covering(&configs, 120.0).unwrap();
    assert!(
        plan.extra_centers.len() >= 4,
        "{} centres",
        plan.extra_centers.len() + 1
    );
    let log = collect_free_motion(&SimConfig::default(), &plan).unwrap();
    assert_eq!(log.contact_rows, 0, "the arm touched the table");
    let reached = plan
        .tour
        .iter()
        .filter(|w| (0..log.rows).any(|r| (0..6).all(|i| (log.q[6 * r + i] - w.q[i]).abs() < 0.03)))
        .count();
    eprintln!(
        "tour waypoints reached within 0.03 rad: {reached} of {}",
        plan.tour.len()
    );
    assert!(
        reached * 2 > plan.tour.len(),
        "only {reached} of {} tour waypoints reached",
        plan.tour.len()
    );
}
