//! Diagnostic: the Rust side of `scripts/soak.py`. The simulation (`tg_sim::Sim`, "soda_can")
//! and the controller (`TactileController` with the oracle calibration, the default
//! parameters) run through the control loop (`run_episode_with`) for `ticks` control periods
//! at 1 kHz (default 3,600,000: an hour), episode after episode (each up to 30 s of simulated
//! time, the next seed after each), and RSS (`/proc/self/statm`) is read after each episode.
//!
//! `cargo run --release -p tg-app --example diag_soak -- [ticks]` prints RSS after the first
//! 100,000 ticks, at the end and its maximum, and exits 1 if it grew more than 10 % after them.
//!
//! Writes nothing.

use tg_app::oracle::OracleBias;
use tg_controller::{ControllerParams, TactileController};
use tg_kinematics::Robot;
use tg_plant::Stop;
use tg_sim::{run_episode_with, ObjectSpec, Sim, SimConfig};

fn rss_bytes() -> Result<u64, Box<dyn std::error::Error>> {
    let statm = std::fs::read_to_string("/proc/self/statm")?;
    let pages: u64 = statm.split_whitespace().nth(1).ok_or("statm")?.parse()?;
    Ok(pages * 4096)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ticks: u64 = match std::env::args().nth(1) {
        Some(t) => t.parse()?,
        None => 3_600_000,
    };
    let config = SimConfig::default();
    let oracle = OracleBias::new(Robot::mico(), config.bias.clone())?;
    let mut sim = Sim::with_object(config.clone(), ObjectSpec::bundled("soda_can")?)?;
    let mut ctrl = TactileController::new(
        Robot::mico(),
        oracle,
        ControllerParams::default(),
        f64::from(config.control_rate_hz),
    )?;
    let (mut done, mut seed, mut episodes, mut successes) = (0u64, 1u64, 0u64, 0u64);
    let (mut start, mut max, mut end) = (None, 0u64, 0u64);
    let wall = std::time::Instant::now();
    while done < ticks {
        if sim.reset(seed).is_err() {
            seed += 1;
            continue;
        }
        ctrl.reset();
        let report = run_episode_with(&mut sim, &mut ctrl, &mut [], &Stop::at(30.0))?;
        done += report.control_steps;
        episodes += 1;
        successes += u64::from(report.metrics.success);
        seed += 1;
        let rss = rss_bytes()?;
        if done >= 100_000 {
            start.get_or_insert(rss);
            max = max.max(rss);
            end = rss;
        }
    }
    let start = start.ok_or("fewer than 100,000 ticks")?;
    let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
    let growth = (max as f64 - start as f64) / start as f64;
    println!(
        "soak (Rust): {done} ticks in {:.0} s, {episodes} episodes ({successes} successes); RSS \
         after 100,000 ticks {:.1} MiB, at the end {:.1} MiB, max {:.1} MiB: growth {:+.2} %",
        wall.elapsed().as_secs_f64(),
        mib(start),
        mib(end),
        mib(max),
        100.0 * growth
    );
    if growth > 0.10 {
        eprintln!("FAIL: RSS grew more than 10 %");
        std::process::exit(1);
    }
    Ok(())
}
