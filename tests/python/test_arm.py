"""Arm: values against independent references (published reference poses, finite differences,
physical identities) and the boundary behaviour (bad input, pickling, repr)."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import numpy as np
import pytest
from conftest import random_q

import tactile_grasp as tg

# Hand position in the base frame for reference joint angles, by the URDF of Kinova's kinova-ros
# (kinova_description, noetic-devel 924781d3): the same table the kinematics crate tests against
# (crates/kinematics/tests/reference_poses.rs).
REFERENCE_POSES = [
    (np.zeros(6), [0.0, 0.06706, 0.39688]),
    (np.radians([270.0, 180.0, 180.0, 0.0, 0.0, 180.0]), [-0.06706, 0.0, 0.97688]),
    (np.radians([180.0, 180.0, 180.0, 180.0, 0.0, 90.0]), [0.0, 0.08106, 0.97688]),
    (np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233]), [0.21486, -0.20335, 0.41880]),
    (np.array([0.0, 2.9, 1.3, 4.2, 1.4, 0.0]), [-0.21439, -0.22985, 0.50554]),
]


def test_mico_description(arm: tg.Arm) -> None:
    assert arm.dof == 6
    assert arm.joint_names == [f"m1n6s200_joint_{i}" for i in range(1, 7)]
    assert arm.base_link == "m1n6s200_link_base"
    assert arm.tip_link == "m1n6s200_end_effector"
    for limits in (arm.lower_limits, arm.upper_limits, arm.velocity_limits, arm.effort_limits):
        assert limits.dtype == np.float64 and limits.shape == (6,)
    assert np.all(arm.lower_limits < arm.upper_limits)
    # Joints 2 and 3 are the Mico's only bounded ones; the others turn continuously.
    assert np.isfinite(arm.lower_limits).tolist() == [False, True, True, False, False, False]
    assert np.all(arm.velocity_limits > 0) and np.all(np.isfinite(arm.velocity_limits))
    np.testing.assert_array_equal(arm.gravity, [0.0, 0.0, -9.81])
    assert tg.Arm().joint_names == arm.joint_names


@pytest.mark.parametrize(("q", "position"), REFERENCE_POSES)
def test_forward_matches_reference_poses(arm: tg.Arm, q: np.ndarray, position: list[float]) -> None:
    pose = arm.forward(q)
    assert pose.shape == (4, 4) and pose.dtype == np.float64
    np.testing.assert_allclose(pose[:3, 3], position, atol=1e-4)
    np.testing.assert_allclose(pose[3], [0, 0, 0, 1])
    r = pose[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_zero_pose_orientation(arm: tg.Arm) -> None:
    r = arm.forward(np.zeros(6))[:3, :3]
    np.testing.assert_allclose(r, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-9)


def _rotation_log(r: np.ndarray) -> np.ndarray:
    """The rotation vector of a small rotation matrix (first order is enough for FD steps)."""
    return 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])


def test_jacobian_is_the_derivative_of_forward(arm: tg.Arm, rng: np.random.Generator) -> None:
    for _ in range(5):
        q = random_q(arm, rng)
        j_base = arm.jacobian(q)
        assert j_base.shape == (6, 6) and j_base.dtype == np.float64
        pose = arm.forward(q)
        h = 1e-6
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            plus, minus = arm.forward(q + dq), arm.forward(q - dq)
            v = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
            omega = _rotation_log(plus[:3, :3] @ minus[:3, :3].T) / (2 * h)
            np.testing.assert_allclose(j_base[:3, i], v, atol=1e-7)
            np.testing.assert_allclose(j_base[3:, i], omega, atol=1e-7)
        # The hand-frame Jacobian is the base one with both halves rotated into the hand axes.
        r = pose[:3, :3]
        j_hand = arm.jacobian(q, frame="hand")
        np.testing.assert_allclose(j_hand[:3], r.T @ j_base[:3], atol=1e-12)
        np.testing.assert_allclose(j_hand[3:], r.T @ j_base[3:], atol=1e-12)


def test_inverse_dynamics_identities(arm: tg.Arm, rng: np.random.Generator) -> None:
    q = random_q(arm, rng)
    zero = np.zeros(6)
    g = arm.gravity_torques(q)
    np.testing.assert_allclose(arm.inverse_dynamics(q, zero, zero), g, atol=1e-12)
    # tau(qdd) - g is linear in qdd: its columns build the mass matrix, symmetric positive definite.
    m = np.column_stack([arm.inverse_dynamics(q, zero, e) - g for e in np.eye(6)])
    np.testing.assert_allclose(m, m.T, atol=1e-10)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    qdd = rng.normal(size=6)
    np.testing.assert_allclose(arm.inverse_dynamics(q, zero, qdd), g + m @ qdd, atol=1e-10)


def test_gravity_matches_the_analytic_double_pendulum() -> None:
    # The two-link test arm turned to swing in the vertical x-z plane (joint axes along y):
    # heights z1 = -lc1 sin q1, z2 = -(l1 sin q1 + lc2 sin(q1 + q2)), V = 9.81 (m1 z1 + m2 z2),
    # and the gravity torques are dV/dq.
    arm = tg.Arm.from_urdf_string(_two_link_urdf().replace('xyz="0 0 1"', 'xyz="0 1 0"'), "base", "tip")
    m1, lc1, m2, lc2, l1, g0 = 1.0, 0.25, 0.5, 0.2, 0.5, 9.81
    for q1, q2 in [(0.0, 0.0), (0.3, -0.4), (-1.2, 2.0)]:
        expected = [
            -g0 * (m1 * lc1 * np.cos(q1) + m2 * (l1 * np.cos(q1) + lc2 * np.cos(q1 + q2))),
            -g0 * m2 * lc2 * np.cos(q1 + q2),
        ]
        np.testing.assert_allclose(arm.gravity_torques(np.array([q1, q2])), expected, atol=1e-12)


def test_wrench_from_torques_inverts_jacobian_transpose(arm: tg.Arm, rng: np.random.Generator) -> None:
    q = np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233])
    f_hand = np.array([0.3, -0.2, -2.5, 0.01, -0.02, -0.0625])
    tau = arm.jacobian(q, frame="hand").T @ f_hand
    np.testing.assert_allclose(arm.wrench_from_torques(q, tau), f_hand, atol=1e-9)
    np.testing.assert_allclose(arm.wrench_from_torques(q, tau, frame="hand"), f_hand, atol=1e-9)
    r = arm.forward(q)[:3, :3]
    f_base = arm.wrench_from_torques(q, tau, frame="base")
    np.testing.assert_allclose(f_base[:3], r @ f_hand[:3], atol=1e-9)
    np.testing.assert_allclose(f_base[3:], r @ f_hand[3:], atol=1e-9)


def test_joint_velocities_from_twist(arm: tg.Arm, home: np.ndarray) -> None:
    twist = np.array([0.0, 0.0, 0.0055, 0.0, 0.0, 0.01])
    qd = arm.joint_velocities_from_twist(home, twist)
    np.testing.assert_allclose(arm.jacobian(home, frame="hand") @ qd, twist, atol=1e-12)
    qd_base = arm.joint_velocities_from_twist(home, twist, frame="base")
    np.testing.assert_allclose(arm.jacobian(home) @ qd_base, twist, atol=1e-12)


def test_sequences_are_accepted(arm: tg.Arm, home: np.ndarray) -> None:
    np.testing.assert_array_equal(arm.forward(home.tolist()), arm.forward(home))
    np.testing.assert_array_equal(arm.forward(tuple(home)), arm.forward(home))


def test_results_are_fresh_arrays(arm: tg.Arm, home: np.ndarray) -> None:
    a, b = arm.jacobian(home), arm.jacobian(home)
    assert a is not b and not np.shares_memory(a, b)
    a[:] = 0.0
    assert np.any(arm.jacobian(home) != 0.0)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros(5), "argument 'q' has length 5, expected 6"),
        (np.zeros(7), "argument 'q' has length 7, expected 6"),
        (np.zeros(6, dtype=np.float32), "argument 'q' must be a float64 array, got dtype float32"),
        (np.zeros(6, dtype=np.int64), "argument 'q' must be a float64 array, got dtype int64"),
        (np.zeros(12)[::2], "argument 'q' is not a C-contiguous array"),
        (np.zeros((2, 3)), "argument 'q' must be a 1-D array, got shape (2, 3)"),
        (np.array([0, 0, np.nan, 0, 0, 0.0]), "argument 'q' holds a non-finite value at index 2"),
        (np.array([0, 0, 0, 0, 0, np.inf]), "argument 'q' holds a non-finite value at index 5"),
        ([0.0] * 5, "argument 'q' has length 5, expected 6"),
        (["a"] * 6, "argument 'q' holds a non-number at index 0"),
        ("q", "argument 'q' must be a float64 numpy array, got str"),
        (None, "argument 'q' must be a float64 numpy array, got NoneType"),
    ],
)
def test_bad_q_raises_input_error(arm: tg.Arm, bad: object, message: str) -> None:
    with pytest.raises(tg.InputError) as info:
        arm.forward(bad)  # type: ignore[arg-type]
    assert message in str(info.value)
    assert isinstance(info.value, ValueError) and isinstance(info.value, tg.TactileGraspError)


def test_every_argument_is_named(arm: tg.Arm, home: np.ndarray) -> None:
    ok, short = np.zeros(6), np.zeros(4)
    with pytest.raises(tg.InputError, match="argument 'qd' has length 4"):
        arm.inverse_dynamics(home, short, ok)
    with pytest.raises(tg.InputError, match="argument 'qdd' holds a non-finite value at index 0"):
        arm.inverse_dynamics(home, ok, np.full(6, np.nan))
    with pytest.raises(tg.InputError, match="argument 'tau' must be a float64 array"):
        arm.wrench_from_torques(home, np.zeros(6, dtype=np.float32))
    with pytest.raises(tg.InputError, match="argument 'twist' has length 4, expected 6"):
        arm.joint_velocities_from_twist(home, short)
    with pytest.raises(tg.InputError, match="argument 'frame' must be 'base' or 'hand', got 'world'"):
        arm.jacobian(home, frame="world")  # type: ignore[arg-type]


def test_from_urdf_file_and_string(tmp_path: Path) -> None:
    urdf = _two_link_urdf()
    path = tmp_path / "two.urdf"
    path.write_text(urdf)
    arm = tg.Arm.from_urdf(path, "base", "tip")
    assert arm.dof == 2 and arm.joint_names == ["j1", "j2"]
    assert repr(arm) == f"Arm.from_urdf({str(path)!r}, base_link='base', tip_link='tip')"
    again = tg.Arm.from_urdf_string(urdf, "base", "tip")
    q = np.array([0.3, -0.4])
    np.testing.assert_array_equal(arm.forward(q), again.forward(q))
    # Planar two-link arm along x, joints about z: the tip is at the analytic position.
    x = 0.5 * np.cos(0.3) + 0.4 * np.cos(-0.1)
    y = 0.5 * np.sin(0.3) + 0.4 * np.sin(-0.1)
    np.testing.assert_allclose(arm.forward(q)[:3, 3], [x, y, 0.1], atol=1e-12)
    assert arm.jacobian(q).shape == (6, 2)


def test_pickle_and_copy(tmp_path: Path, home: np.ndarray) -> None:
    mico = tg.Arm.mico()
    for arm in (mico, tg.Arm.from_urdf_string(_two_link_urdf(), "base", "tip")):
        q = home[: arm.dof]
        for clone in (pickle.loads(pickle.dumps(arm)), copy.deepcopy(arm), copy.copy(arm)):
            assert isinstance(clone, tg.Arm)
            assert clone.joint_names == arm.joint_names
            np.testing.assert_array_equal(clone.forward(q), arm.forward(q))
    # A pickled file-based arm does not need the file any more.
    path = tmp_path / "two.urdf"
    path.write_text(_two_link_urdf())
    data = pickle.dumps(tg.Arm.from_urdf(path, "base", "tip"))
    path.unlink()
    assert pickle.loads(data).dof == 2
    assert repr(mico) == "Arm.mico()"


def test_file_errors(tmp_path: Path) -> None:
    missing = tmp_path / "missing.urdf"
    with pytest.raises(tg.MissingFileError) as info:
        tg.Arm.from_urdf(missing, "base", "tip")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, tg.FileError)
    assert info.value.filename == str(missing)
    assert "missing.urdf" in str(info.value)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(tg.FileFormatError, match="broken.urdf"):
        tg.Arm.from_urdf(broken, "a", "a")


def test_link_errors_name_the_link() -> None:
    urdf = _two_link_urdf()
    with pytest.raises(tg.InputError, match="unknown link 'hand'"):
        tg.Arm.from_urdf_string(urdf, "base", "hand")
    with pytest.raises(tg.InputError, match="do not form a chain"):
        tg.Arm.from_urdf_string(urdf, "tip", "base")
    bad_limits = urdf.replace('lower="-3" upper="3"', 'lower="3" upper="-3"', 1)
    with pytest.raises(tg.ModelError, match="j1"):
        tg.Arm.from_urdf_string(bad_limits, "base", "tip")
    with pytest.raises(tg.InputError, match="either no argument"):
        tg.Arm(urdf)  # type: ignore[call-arg]


def test_panics_become_panic_error() -> None:
    with pytest.raises(tg.PanicError, match="boom"):
        tg._native._debug_panic("boom")
    # An ordinary `except Exception` catches it (pyo3's PanicException would slip through).
    try:
        tg._native._debug_panic("again")
    except Exception as e:  # noqa: BLE001
        assert isinstance(e, tg.TactileGraspError)


def test_exception_hierarchy() -> None:
    for cls in (tg.InputError, tg.ModelError, tg.FileFormatError, tg.FileError, tg.MissingFileError,
                tg.SimulationError, tg.PanicError):
        assert issubclass(cls, tg.TactileGraspError)
    assert issubclass(tg.InputError, ValueError)
    assert issubclass(tg.FileError, OSError)
    assert issubclass(tg.MissingFileError, FileNotFoundError)
    err = pickle.loads(pickle.dumps(tg.InputError("argument 'q' is bad")))
    assert isinstance(err, tg.InputError) and str(err) == "argument 'q' is bad"


def _two_link_urdf() -> str:
    return """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="tip"/>
  <link name="l2">
    <inertial><origin xyz="0.2 0 0"/><mass value="0.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="10"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="10"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="l2"/><child link="tip"/><origin xyz="0.4 0 0"/>
  </joint>
</robot>
"""
