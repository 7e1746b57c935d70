//! Per-call cost of the kernels on the bundled Mico, with the `k` crate (openrr's kinematics on
//! urdf-rs) measured side by side in the same run as the Rust peer.
//!
//! `cargo bench -p tg-kinematics --bench kinematics -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;
use std::hint::black_box;
use tg_kinematics::{mico, Damping, Frame, Robot};
use tg_test_support::kinematics::{configurations, urdf_without_collisions};

fn bench(c: &mut Criterion) {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    // 64 configurations cycled through, so the branch predictor and the caches see variety.
    let qs = configurations(&robot, 64);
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
    let urdf_for_k = urdf_without_collisions(mico::URDF);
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

    // That k computes the same thing is the test tests/k_agreement.rs.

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

criterion_group!(benches, bench);
criterion_main!(benches);
