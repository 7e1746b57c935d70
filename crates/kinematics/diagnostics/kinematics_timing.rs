//! Load-robust per-call timings: the minimum over many short chunks of calls, for each kernel
//! and for the `k` crate side by side (`cargo run --release -p tg-kinematics --example diag_kinematics_timing`).
//! On a shared machine the minimum is the figure least disturbed by other jobs.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector6;
use tg_kinematics::{mico, Damping, Frame, Robot};

fn min_ns_per_call(mut f: impl FnMut(usize)) -> f64 {
    let chunk = 2000;
    let mut best = f64::INFINITY;
    for _ in 0..300 {
        let t = Instant::now();
        for i in 0..chunk {
            f(i);
        }
        best = best.min(t.elapsed().as_nanos() as f64 / chunk as f64);
    }
    best
}

fn main() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let qs: Vec<[f64; 6]> = (0..64)
        .map(|k| {
            let s = k as f64 * 0.37;
            [
                s.sin(),
                2.5 + 0.5 * s.cos(),
                1.5 + 0.3 * s.sin(),
                s,
                -s,
                0.5 * s,
            ]
        })
        .collect();
    let qd = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let tau = [0.05, 0.4, -0.3, 0.1, 0.05, 0.01];
    let sigma = [0.05, 0.2, 0.1, 0.04, 0.03, 0.02];
    let d = Damping::default();
    let mut out = [0.0; 6];
    let twist = Vector6::new(0.0, 0.0, 0.0055, 0.0, 0.0, 0.01);
    let mut rows: Vec<(&str, f64)> = Vec::new();
    rows.push((
        "forward (tip pose)",
        min_ns_per_call(|i| {
            black_box(robot.forward(black_box(&qs[i % 64]), &mut ws).unwrap());
        }),
    ));
    rows.push((
        "fk + jacobian",
        min_ns_per_call(|i| {
            black_box(
                robot
                    .jacobian(black_box(&qs[i % 64]), Frame::Base, &mut ws)
                    .unwrap()[(0, 0)],
            );
        }),
    ));
    rows.push((
        "gravity",
        min_ns_per_call(|i| {
            robot
                .gravity_torques(black_box(&qs[i % 64]), &mut ws, &mut out)
                .unwrap();
            black_box(out[1]);
        }),
    ));
    rows.push((
        "inverse dynamics (RNEA)",
        min_ns_per_call(|i| {
            robot
                .inverse_dynamics(black_box(&qs[i % 64]), &qd, &qd, &mut ws, &mut out)
                .unwrap();
            black_box(out[1]);
        }),
    ));
    rows.push((
        "wrench estimate",
        min_ns_per_call(|i| {
            black_box(
                robot
                    .wrench_from_torques(black_box(&qs[i % 64]), &tau, &d, &mut ws)
                    .unwrap()
                    .hand,
            );
        }),
    ));
    rows.push((
        "wrench estimate + uncertainty",
        min_ns_per_call(|i| {
            black_box(
                robot
                    .wrench_from_torques_with_uncertainty(
                        black_box(&qs[i % 64]),
                        &tau,
                        &sigma,
                        &d,
                        &mut ws,
                    )
                    .unwrap()
                    .std_hand,
            );
        }),
    ));
    rows.push((
        "twist -> joint velocities",
        min_ns_per_call(|i| {
            robot
                .joint_velocities_from_twist(
                    black_box(&qs[i % 64]),
                    &twist,
                    Frame::Hand,
                    &d,
                    &mut ws,
                    &mut out,
                )
                .unwrap();
            black_box(out[0]);
        }),
    ));
    // The peer, k 0.32, on the same URDF (collisions stripped: its urdf-rs 0.9 has no capsule).
    let mut urdf = String::new();
    let mut rest = mico::URDF;
    while let Some(s) = rest.find("<collision>") {
        urdf.push_str(&rest[..s]);
        rest = &rest[s + rest[s..].find("</collision>").unwrap() + "</collision>".len()..];
    }
    urdf.push_str(rest);
    let path = std::env::temp_dir().join("tg-kinematics-timing.urdf");
    std::fs::write(&path, urdf).unwrap();
    let chain = k::Chain::<f64>::from_urdf_file(&path).unwrap();
    let arm = k::SerialChain::from_end(chain.find("m1n6s200_joint_end_effector").unwrap());
    let k_fkj = min_ns_per_call(|i| {
        arm.set_joint_positions_unchecked(black_box(&qs[i % 64]));
        black_box(k::jacobian(&arm)[(0, 0)]);
    });
    println!("| kernel | min ns/call |\n|---|---:|");
    for (name, ns) in &rows {
        println!("| {name} | {ns:.0} |");
    }
    println!("| k 0.32: set positions + jacobian | {k_fkj:.0} |");
    println!(
        "\nk / tactile-grasp for FK + Jacobian: {:.1}x",
        k_fkj / rows[1].1
    );
}
