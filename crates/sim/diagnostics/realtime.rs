//! Real-time factor of the simulation: a 40 s grasp episode at 1 kHz on one core (the
//! paper's length), the same at 100 Hz control, free-space stepping, and the batch runner on
//! all cores. Prints wall-clock and CPU-time figures.
//!
//! ```text
//! cargo run --release -p tg-sim --example diag_realtime [-- --episodes 3 --batch 22 --scene scene.json]
//! (also --iters N, --pgs N, --prediction METRES to try other solver settings)
//! ```
//!
//! `--scene FILE` writes the start configuration and the object pose of the measured grasp as
//! JSON, for the MuJoCo peer script (`crates/sim/benches/mujoco_peer.py`).

use std::time::Instant;

use tg_plant::ControlLoop;
use tg_sim::excitation::GRASP_WORKSPACE_CENTER;
use tg_sim::{
    run_batch, EpisodeGrader, JointCommand, ObjectSet, ObjectSpec, Scene, Sim, SimConfig,
};
use tg_test_support::scripted::ScriptedGrasp;

/// CPU time of this thread, s (Linux; falls back to 0 elsewhere).
fn thread_cpu() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map(|ns| ns * 1e-9)
        .unwrap_or(0.0)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn data(path: &str) -> String {
    format!("{}/data/objects/{path}", env!("CARGO_MANIFEST_DIR"))
}

/// One full-length scripted grasp episode (no early stop); returns (wall RTF, CPU RTF, success).
fn episode(config: &SimConfig, object: &ObjectSpec, seed: u64, length: f64) -> (f64, f64, bool) {
    let mut sim = Sim::with_object(config.clone(), object.clone()).unwrap();
    sim.reset(seed).unwrap();
    let mut policy = ScriptedGrasp::new(sim.start().sample.gap);
    let mut grader = EpisodeGrader::begin(sim.step_truth());
    let mut control = ControlLoop::for_plant(&sim);
    let (wall, cpu) = (Instant::now(), thread_cpu());
    // Full length: the grader's stop at success is not heeded.
    while sim.time() < length - 1e-9 {
        control
            .tick(&mut sim, &mut policy, &mut [&mut grader])
            .unwrap();
    }
    let (wall, cpu) = (wall.elapsed().as_secs_f64(), thread_cpu() - cpu);
    (
        length / wall,
        if cpu > 0.0 { length / cpu } else { f64::NAN },
        grader.metrics().success,
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let episodes: usize = arg("--episodes").map(|v| v.parse().unwrap()).unwrap_or(3);
    let batch: usize = arg("--batch").map(|v| v.parse().unwrap()).unwrap_or(22);
    let iters: Option<usize> = arg("--iters").map(|v| v.parse().unwrap());
    let pgs: Option<usize> = arg("--pgs").map(|v| v.parse().unwrap());
    let mut config = SimConfig::default();
    if let Some(i) = iters {
        config.solver_iterations = i;
    }
    if let Some(p) = pgs {
        config.pgs_iterations = p;
    }
    if let Some(d) = arg("--prediction").map(|v| v.parse().unwrap()) {
        config.prediction_distance = d;
    }
    println!(
        "settings: physics 1 kHz, solver_iterations {}, pgs_iterations {}, contact {} Hz, prediction distance {} m",
        config.solver_iterations, config.pgs_iterations, config.contact_frequency_hz, config.prediction_distance
    );
    let can = ObjectSpec::from_file(data("soda_can_heavy.toml")).unwrap();

    for rate in [1000, 100] {
        let config = SimConfig {
            control_rate_hz: rate,
            ..config.clone()
        };
        let (mut wall, mut cpu) = (Vec::new(), Vec::new());
        let mut successes = 0;
        for k in 0..episodes {
            let (w, c, ok) = episode(&config, &can, 2000 + k as u64, 40.0);
            wall.push(w);
            cpu.push(c);
            successes += ok as usize;
        }
        println!(
            "grasp episode, 40 s simulated, control {rate} Hz, one core: real-time factor median {:.1} (wall), {:.1} (CPU); {} episodes, {successes} lifted and held",
            median(&mut wall),
            median(&mut cpu),
            episodes
        );
    }

    // Free space (no object, no contact): the arm alone.
    {
        let mut sim = Sim::new(
            config.clone(),
            Scene::FreeSpace {
                start: GRASP_WORKSPACE_CENTER,
            },
        )
        .unwrap();
        let cmd = JointCommand {
            joint_velocity: [0.05, -0.05, 0.05, 0.1, -0.1, 0.1],
            finger: 0.0,
        };
        let n = 10_000;
        let (wall, cpu) = (Instant::now(), thread_cpu());
        for _ in 0..n {
            sim.step(&cmd).unwrap();
        }
        let (wall, cpu) = (wall.elapsed().as_secs_f64(), thread_cpu() - cpu);
        println!(
            "free space, 1 kHz: {:.1} us/step wall, {:.1} us/step CPU ({:.0} steps/s CPU)",
            wall / n as f64 * 1e6,
            cpu / n as f64 * 1e6,
            n as f64 / cpu
        );
    }

    // The default calibration data collection.
    {
        let plan = tg_sim::ExcitationPlan::default();
        let wall = Instant::now();
        let log = tg_sim::collect_free_motion(&config, &plan).unwrap();
        println!(
            "free-motion collection (default plan, {} s, 1 kHz): {} rows in {:.1} s wall, {} rows in contact",
            plan.duration,
            log.rows,
            wall.elapsed().as_secs_f64(),
            log.contact_rows
        );
    }

    // Batch: the bench set's first episodes, every core.
    let set = ObjectSet::from_file(data("bench.toml")).unwrap();
    let all = set.episodes();
    let chosen: Vec<_> = (0..batch)
        .map(|i| all[(i * all.len()) / batch.max(1)])
        .collect();
    let wall = Instant::now();
    let reports = run_batch(
        &config,
        &chosen,
        |object, seed| ScriptedGrasp::new(object.sample_start(seed).gap),
        40.0,
    );
    let wall = wall.elapsed().as_secs_f64();
    let reports: Vec<_> = reports.into_iter().map(|r| r.unwrap()).collect();
    let simulated: f64 = reports.iter().map(|r| r.metrics.duration).sum();
    let held = reports.iter().filter(|r| r.metrics.success).count();
    println!(
        "batch: {} scripted episodes (<= 40 s, stop on success; {held} succeeded) on {} threads: {:.0} simulated s in {:.1} s wall = aggregate real-time factor {:.1}",
        chosen.len(),
        rayon::current_num_threads(),
        simulated,
        wall,
        simulated / wall
    );

    if let Some(path) = arg("--scene") {
        let mut sim = Sim::with_object(config.clone(), can.clone()).unwrap();
        sim.reset(2000).unwrap();
        let s = sim.start();
        let o = s.object_pose.unwrap().translation.vector;
        let json = format!(
            "{{\"q\": {:?}, \"object\": [{}, {}, {}], \"gap\": {}, \"radius\": 0.033, \"height\": 0.122, \"mass\": {}}}\n",
            s.q, o.x, o.y, o.z, s.sample.gap, can.mass
        );
        std::fs::write(&path, json).unwrap();
        println!("wrote {path}");
    }
}
