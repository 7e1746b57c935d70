//! How close the free-motion data come to the joint configurations the benchmark's grasps use:
//! the default excitation (one centre) against [`ExcitationPlan::covering`], measured on the
//! exact start draws of every benchmark episode (held out: the covering plan is built from the
//! range corners plus other random draws).
//!
//! `cargo run --release -p tg-sim --example diag_coverage -- [duration=600] [set=bench]`

use tg_sim::{
    collect_free_motion, coverage_distances, sample_configurations, scene_configurations,
    ExcitationPlan, ObjectSet, SimConfig,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let duration: f64 = args.first().map_or(Ok(600.0), |a| a.parse())?;
    let set = ObjectSet::from_name_or_file(args.get(1).map_or("bench", String::as_str))?;
    let objects: Vec<_> = set.entries.iter().map(|e| e.object.clone()).collect();
    let t = std::time::Instant::now();
    let configs = scene_configurations(&objects, 4, 0)?;
    println!(
        "{} scene configurations ({} objects) in {:.2} s",
        configs.len(),
        objects.len(),
        t.elapsed().as_secs_f64()
    );
    let mut bench = Vec::new();
    for (object, seed) in set.episodes() {
        bench.extend(sample_configurations(object, &[object.sample_start(seed)])?);
    }
    let bench_q: Vec<[f64; 6]> = bench.iter().map(|c| c.q).collect();
    // Benchmark draws far from every listed scene configuration: another IK branch.
    let listed: Vec<f64> = configs.iter().flat_map(|c| c.q).collect();
    for (c, d) in bench.iter().zip(coverage_distances(&listed, &bench_q)) {
        if d > 0.5 {
            println!(
                "  off the listed configurations by {d:.2} rad: {} {:?} sample {:?} q {:.2?} clearance {:.1} mm",
                c.scene, c.phase, c.sample, c.q, c.clearance * 1e3
            );
        }
    }
    let covering = ExcitationPlan::covering(&configs, duration)?;
    println!(
        "covering plan: {} centres, {} tour moves, range {:.2} rad, min clearance {:.1} mm",
        1 + covering.extra_centers.len(),
        covering.tour.len(),
        covering.range[0],
        covering.min_clearance * 1e3
    );
    let mut at = covering.center;
    let mut tour_time = 0.0;
    for w in &covering.tour {
        tour_time += tg_sim::joint_distance(&at, &w.q) / w.speed + covering.dwell;
        at = w.q;
    }
    println!("tour: about {tour_time:.0} s of moves and dwells");
    for o in &objects {
        let c: Vec<_> = configs.iter().filter(|c| c.scene == o.name).collect();
        let lo = c.iter().map(|c| c.clearance).fold(f64::INFINITY, f64::min);
        println!(
            "    {:<24} {} configurations, lowest clearance {:.1} mm, start q {:.2?}",
            o.name,
            c.len(),
            lo * 1e3,
            c[0].q
        );
    }
    let default = ExcitationPlan {
        duration,
        ..Default::default()
    };
    for (name, plan) in [("default", default), ("covering", covering)] {
        let t = std::time::Instant::now();
        let log = collect_free_motion(&SimConfig::default(), &plan)?;
        let d = coverage_distances(&log.q, &bench_q);
        let max = d.iter().copied().fold(0.0, f64::max);
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let slow = (0..log.rows)
            .filter(|&r| {
                log.qd[6 * r..6 * r + 6]
                    .iter()
                    .any(|v| v.abs() > 0.002 && v.abs() < 0.02)
            })
            .count();
        println!(
            "{name:>9}: {:.0} s in {:.1} s wall, contact rows {}, skipped {}; \
             bench distance max {max:.3} rad, mean {mean:.3} rad; rows with a joint at 0.002-0.02 rad/s: {:.1} %",
            plan.duration,
            t.elapsed().as_secs_f64(),
            log.contact_rows,
            log.skipped_moves,
            100.0 * slow as f64 / log.rows as f64
        );
        let mut worst: Vec<(String, f64)> = Vec::new();
        for (c, d) in bench.iter().zip(&d) {
            let key = format!("{} {:?}", c.scene, c.phase);
            match worst.iter_mut().find(|w| w.0 == key) {
                Some(w) => w.1 = w.1.max(*d),
                None => worst.push((key, *d)),
            }
        }
        for (k, d) in worst {
            println!("    {k:<36} {d:.3}");
        }
    }
    Ok(())
}
