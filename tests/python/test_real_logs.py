"""The real arms' logs (the real logs' folder, ``TG_REAL_DATA``; conftest.real_data finds it) through
``tactile_grasp.read_log`` and ``tactile_grasp.evaluate``. Without the logs these tests FAIL under
``CI=true`` and skip loudly otherwise; the malformed-file tests need no data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg
from conftest import real_data




def test_the_franka_log_reads_with_estimated_accelerations() -> None:
    log = tg.read_log(real_data("franka-panda-gaz2019"))
    assert log["format"] == "franka-gaz2019"
    assert log["q"].shape == log["qd"].shape == log["tau"].shape == log["qdd"].shape == (20544, 7)
    assert log["t"].shape == (20544,)
    assert log["joint_names"] == [f"panda_joint{j}" for j in range(1, 8)]
    assert np.all(np.diff(log["t"]) > 0)
    # The Savitzky-Golay q̈ integrates back to the logged q̇.
    integral = np.concatenate([np.zeros((1, 7)), np.cumsum(0.5 * np.diff(log["t"])[:, None] * (log["qdd"][1:] + log["qdd"][:-1]), axis=0)])
    drift = integral - (log["qd"] - log["qd"][0])
    assert np.all(np.sqrt((drift**2).mean(0)) < 0.02 * np.sqrt((log["qd"] ** 2).mean(0)))


def test_the_kuka_runs_read_with_their_logged_accelerations() -> None:
    a = tg.read_log(real_data("kuka-lwr4-flobaroid/measurements_1.npz"))
    b = tg.read_log(real_data("kuka-lwr4-flobaroid/measurements_2.npz"))
    for log in (a, b):
        assert log["format"] == "kuka-flobaroid"
        assert log["q"].shape == log["qdd"].shape == (5027, 7)
        assert log["t"][0] == 0.0
        assert log["joint_names"][0] == "lwr_0_joint"
    assert np.abs(a["q"] - b["q"]).max() < 0.05


def test_evaluate_the_identified_urdf_on_kuka_run_2() -> None:
    folder = real_data("kuka-lwr4-flobaroid")
    # The identification's inertias break the triangle inequality: loaded as written, said so.
    with pytest.warns(tg.UrdfWarning, match="triangle inequality"):
        arm = tg.Arm.from_urdf(folder / "kuka_lwr4_identified.urdf", "box", "lwr_7_link")
    run2 = folder / "measurements_2.npz"
    result = tg.evaluate("urdf", run2, arm=arm)
    for key in (
        "torque_rms_nm",
        "nmse",
        "hand_force_rms_n",
        "hand_torque_rms_nm",
        "coverage_1sigma",
        "coverage_2sigma",
        "damping",
        "samples",
        "model_kind",
        "robot",
        "tip_link",
    ):
        assert key in result, key
    assert result["samples"] == 5027
    assert result["damping"] == 1e-3
    assert result["tip_link"] == "lwr_7_link"
    # The data README's identified-URDF RNEA on run 2 (the robot alone is scored with its whole
    # rigid-body torque by default).
    readme = np.array([1.25, 0.52, 0.61, 0.55, 1.30, 0.79, 0.31])
    assert np.all(np.abs(np.array(result["torque_rms_nm"]) - readme) < 0.01), result["torque_rms_nm"]
    # The same from read_log's dict, and the file written with out= holds the same dict.
    again = tg.evaluate("urdf", tg.read_log(run2), arm=arm)
    assert again["torque_rms_nm"] == result["torque_rms_nm"]


def test_evaluate_writes_what_it_returns(tmp_path: Path) -> None:
    arm = tg.Arm.mico()
    t = np.arange(3000) * 1e-3
    q = np.tile([4.8, 2.9, 1.0, 4.2, 1.4, 1.3], (3000, 1)) + 0.3 * np.sin(t)[:, None]
    qd = 0.3 * np.cos(t)[:, None] * np.ones((1, 6))
    tau = np.array([arm.gravity_torques(x) for x in q]) + 0.2 + 0.1 * np.tanh(qd / 0.01)
    data = {"t": t, "q": q, "qd": qd, "tau": tau}
    model = tg.BiasModel.train("model-based", q, qd, tau, t=t, arm=arm, remove_inertia=False)
    result = tg.evaluate(model, data, out=tmp_path / "e", inertia="none")
    written = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    assert written == result
    assert result["model_kind"] == "model-based"
    assert max(result["torque_rms_nm"]) < 1e-3
    # The arm alone leaves the offset and the friction the model learned.
    urdf = tg.evaluate("urdf", data, arm=arm, inertia="none")
    assert min(urdf["torque_rms_nm"]) > 0.2
    # Through the estimator's low-pass (20 Hz by default) a steady error stays (the friction's
    # sign flips are smoothed: within 1 % either way); 0 turns it off.
    assert urdf["low_pass_hz"] == 20.0
    assert urdf["hand_force_low_passed_rms_n"] == pytest.approx(urdf["hand_force_rms_n"], rel=0.01)
    off = tg.evaluate("urdf", data, arm=arm, inertia="none", low_pass_hz=0.0)
    assert off["hand_force_low_passed_rms_n"] == pytest.approx(off["hand_force_rms_n"], rel=1e-12)
    with pytest.raises(tg.InputError, match="low_pass_hz"):
        tg.evaluate("urdf", data, arm=arm, low_pass_hz=float("nan"))


def test_malformed_logs_name_the_file_and_the_field(tmp_path: Path) -> None:
    folder = tmp_path / "franka"
    folder.mkdir()
    (folder / "exciting_traj_time.txt").write_text("0\n0.001\n0.002\n")
    for name in ("positions", "velocity", "torques"):
        (folder / f"exciting_traj_{name}.txt").write_text("0.1\n" * 21)
    assert tg.read_log(folder)["q"].shape == (3, 7)
    (folder / "exciting_traj_velocity.txt").write_text("0.1\n" * 20)
    with pytest.raises(tg.FileFormatError, match="exciting_traj_velocity.txt.*velocities.*20 values, expected 21"):
        tg.read_log(folder)
    (folder / "exciting_traj_torques.txt").unlink()
    (folder / "exciting_traj_velocity.txt").write_text("0.1\n" * 21)
    with pytest.raises(tg.MissingFileError, match="exciting_traj_torques.txt"):
        tg.read_log(folder)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(tg.FileFormatError, match="bad.npz"):
        tg.read_log(bad)
    with pytest.raises(tg.MissingFileError):
        tg.read_log(tmp_path / "absent.npz")
