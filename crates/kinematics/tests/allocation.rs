//! The 1 kHz kernels allocate nothing once the workspace exists (the shared counting allocator,
//! this thread's allocations only).

use nalgebra::Vector6;
use tg_kinematics::{Damping, Frame, Robot};
use tg_test_support::alloc::{allocations_on_this_thread, counter_is_installed, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn kernels_do_not_allocate() {
    let robot = Robot::mico();
    let mut ws = robot.workspace();
    let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
    let qd = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let tau = [0.0, 0.4, -0.3, 0.1, 0.05, 0.01];
    let twist = Vector6::new(0.0, 0.0, 0.0055, 0.0, 0.0, 0.01);
    let damping = Damping::default();
    let mut out = [0.0; 6];
    let mut mass = [0.0; 36];
    assert!(counter_is_installed());
    let before = allocations_on_this_thread();
    for _ in 0..100 {
        robot.forward(&q, &mut ws).unwrap();
        let frames = robot.joint_frames(&q, &mut ws).unwrap();
        std::hint::black_box((frames.hand(), frames.iter().last()));
        robot.jacobian(&q, Frame::Hand, &mut ws).unwrap();
        robot.gravity_torques(&q, &mut ws, &mut out).unwrap();
        robot
            .inverse_dynamics(&q, &qd, &qd, &mut ws, &mut out)
            .unwrap();
        robot
            .wrench_from_torques(&q, &tau, &damping, &mut ws)
            .unwrap();
        robot.mass_matrix(&q, &mut ws, &mut mass).unwrap();
        robot.coriolis_torques(&q, &qd, &mut ws, &mut out).unwrap();
        let with_std = robot
            .wrench_from_torques_with_uncertainty(&q, &tau, &[0.05; 6], &damping, &mut ws)
            .unwrap();
        std::hint::black_box((with_std.hand_pose(), with_std.wrench_map[(0, 0)]));
        robot
            .joint_velocities_from_twist(&q, &twist, Frame::Hand, &damping, &mut ws, &mut out)
            .unwrap();
    }
    assert_eq!(allocations_on_this_thread() - before, 0);
}
