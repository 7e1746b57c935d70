//! Per-call cost of the kernels on the bundled Mico, with the `k` crate (openrr's kinematics on
//! urdf-rs) measured side by side in the same run as the Rust peer.
//!
//! `cargo bench -p tg-kinematics --bench kinematics -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;
use std::hint::black_box;
use tg_kinematics::{Damping, Frame, Robot, MICO_URDF};

/// 64 configurations inside the joint limits, cycled through so the branch predictor and the
/// caches see realistic variety.
fn configurations(robot: &Robot) -> Vec<[f64; 6]> {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..64)
        .map(|_| {
            let mut q = [0.0; 6];
            for (qi, joint) in q.iter_mut().zip(robot.joints()) {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                let (lo, hi) = if joint.limits.lower.is_finite() {
                    (joint.limits.lower, joint.limits.upper)
                } else {
                    (-3.0, 3.0)
                };
                *qi = lo + u * (hi - lo);
            }
            q
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let qs = configurations(&robot);
    let qd = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let qdd = [0.5, -0.3, 0.2, 0.1, -0.4, 0.3];
    let tau = [0.05, 0.4, -0.3, 0.1, 0.05, 0.01];
    let damping = Damping::default();
    let mut out = [0.0; 6];
    let mut k = 0usize;
    let mut next = || {
        k = (k + 1) % 64;
        &qs[k]
    };

    let mut group = c.benchmark_group("fk_jacobian/mico6");
    group.bench_function("tactile-grasp", |b| {
        b.iter(|| {
            let q = next();
            black_box(robot.jacobian(black_box(q), Frame::Base, &mut ws).unwrap()[(0, 0)])
        })
    });
    // The peer: k 0.32 loads the same URDF (collision shapes removed: k's urdf-rs 0.9 has no capsule).
    let urdf_for_k = strip_collisions(MICO_URDF);
    let dir = std::env::temp_dir().join("tg-kinematics-bench");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mico.urdf");
    std::fs::write(&path, urdf_for_k).unwrap();
    let chain = k::Chain::<f64>::from_urdf_file(&path).unwrap();
    let arm = k::SerialChain::from_end(chain.find("m1n6s200_joint_end_effector").unwrap());
    group.bench_function("k-0.32", |b| {
        b.iter(|| {
            let q = next();
            arm.set_joint_positions_unchecked(black_box(q));
            let j = k::jacobian(&arm);
            black_box(j[(0, 0)])
        })
    });
    group.finish();

    // Cross-check that the peer computes the same thing, so the comparison is fair.
    let q = qs[3];
    arm.set_joint_positions_unchecked(&q);
    let jk = k::jacobian(&arm);
    let jt = robot.jacobian(&q, Frame::Base, &mut ws).unwrap().clone();
    for r in 0..6 {
        for col in 0..6 {
            assert!(
                (jk[(r, col)] - jt[(r, col)]).abs() < 1e-9,
                "k and tactile-grasp disagree at ({r},{col})"
            );
        }
    }

    c.bench_function("forward/mico6", |b| {
        b.iter(|| black_box(robot.forward(black_box(next()), &mut ws).unwrap()))
    });
    c.bench_function("gravity/mico6", |b| {
        b.iter(|| {
            robot
                .gravity_torques(black_box(next()), &mut ws, &mut out)
                .unwrap();
            black_box(out[1])
        })
    });
    c.bench_function("inverse_dynamics/mico6", |b| {
        b.iter(|| {
            robot
                .inverse_dynamics(black_box(next()), &qd, &qdd, &mut ws, &mut out)
                .unwrap();
            black_box(out[1])
        })
    });
    c.bench_function("wrench_estimate/mico6", |b| {
        b.iter(|| {
            black_box(
                robot
                    .wrench_from_torques(black_box(next()), &tau, &damping, &mut ws)
                    .unwrap()
                    .hand,
            )
        })
    });
    let sigma = [0.05, 0.2, 0.1, 0.04, 0.03, 0.02];
    c.bench_function("wrench_estimate_with_uncertainty/mico6", |b| {
        b.iter(|| {
            black_box(
                robot
                    .wrench_from_torques_with_uncertainty(
                        black_box(next()),
                        &tau,
                        &sigma,
                        &damping,
                        &mut ws,
                    )
                    .unwrap()
                    .std_hand,
            )
        })
    });
    let twist = Vector6::new(0.0, 0.0, 0.0055, 0.0, 0.0, 0.01);
    c.bench_function("twist_to_joint_velocities/mico6", |b| {
        b.iter(|| {
            robot
                .joint_velocities_from_twist(
                    black_box(next()),
                    &twist,
                    Frame::Hand,
                    &damping,
                    &mut ws,
                    &mut out,
                )
                .unwrap();
            black_box(out[0])
        })
    });
}

fn strip_collisions(urdf: &str) -> String {
    let mut out = String::with_capacity(urdf.len());
    let mut rest = urdf;
    while let Some(start) = rest.find("<collision>") {
        out.push_str(&rest[..start]);
        let end = rest[start..].find("</collision>").unwrap() + start + "</collision>".len();
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

criterion_group!(benches, bench);
criterion_main!(benches);
