"""Sim and SimBatch: observations against the kinematics, determinism, the batch against single
simulations, free-motion collection, grasp episodes (GIL released) and recordings."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg

OBJ_KEYS = {"t", "q", "qd", "tau_s", "finger_closure"}


@pytest.fixture(scope="module")
def bias() -> tg.BiasModel:
    data = tg.Sim.collect_free_motion(20.0, seed=0)
    return tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])


def test_objects_and_repr() -> None:
    names = tg.Sim.object_names()
    assert {"soda_can", "soda_can_backstop", "soda_can_heavy"} <= set(names)
    assert "bench" not in names  # a set file, not an object scene
    sim = tg.Sim("soda_can", seed=3, control_rate_hz=100)
    assert repr(sim) == "Sim(object='soda_can', seed=3, control_rate_hz=100)"
    assert (sim.object, sim.seed, sim.control_rate_hz) == ("soda_can", 3, 100)


def test_observation_against_the_kinematics() -> None:
    arm = tg.Arm.mico()
    sim = tg.Sim("soda_can", seed=1, control_rate_hz=100)
    obs = sim.observation
    assert set(obs) == OBJ_KEYS and obs["t"] == 0.0
    for key in ("q", "qd", "tau_s"):
        assert obs[key].shape == (6,) and obs[key].dtype == np.float64
    assert obs["finger_closure"].shape == (2,)
    truth = sim.ground_truth
    # At rest the true transmitted torque is the gravity torque of the same URDF (docs/FRAMES.md),
    # and the measured torque is the truth plus the sensor bias.
    np.testing.assert_allclose(truth["tau_true"], arm.gravity_torques(obs["q"]), atol=1e-9)
    np.testing.assert_allclose(obs["tau_s"], truth["tau_true"] + truth["sensor_bias"], atol=1e-12)
    np.testing.assert_allclose(truth["hand_pose"], arm.forward(obs["q"]), atol=1e-6)
    assert truth["object_pose"].shape == (4, 4)
    np.testing.assert_array_equal(truth["contact_wrench_hand"], np.zeros(6))
    obs = sim.step(np.zeros(6), finger=0.0)
    assert obs["t"] == pytest.approx(0.01)
    assert sim.time == pytest.approx(0.01)


def test_joint_velocity_commands_move_the_arm() -> None:
    start = np.array([1.415, 2.2, 4.3, 0.86, 1.8, 2.1])
    sim = tg.Sim(None, start=start)
    assert sim.object is None
    np.testing.assert_allclose(sim.observation["q"], start)
    for _ in range(100):
        obs = sim.step(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert obs["q"][0] == pytest.approx(start[0] + 0.01, abs=2e-3)
    assert obs["qd"][0] == pytest.approx(0.1, abs=0.02)


def test_reset_is_deterministic() -> None:
    a, b = tg.Sim("soda_can", seed=7, control_rate_hz=100), tg.Sim("soda_can", seed=0, control_rate_hz=100)
    b.reset(7)
    cmd = np.array([0.05, -0.02, 0.03, 0.0, 0.1, -0.1])
    for _ in range(30):
        oa, ob = a.step(cmd, 0.2), b.step(cmd, 0.2)
    for k in ("q", "qd", "tau_s", "finger_closure"):
        np.testing.assert_array_equal(oa[k], ob[k])
    first = a.reset()
    assert a.seed == 7 and first["t"] == 0.0
    other = tg.Sim("soda_can", seed=8, control_rate_hz=100).observation
    assert not np.array_equal(first["q"], other["q"])


def test_bad_sim_input(tmp_path: Path) -> None:
    sim = tg.Sim("soda_can", control_rate_hz=100)
    with pytest.raises(tg.InputError, match="argument 'joint_velocity' has length 5, expected 6"):
        sim.step(np.zeros(5))
    with pytest.raises(tg.InputError, match="argument 'joint_velocity' must be a float64 array"):
        sim.step(np.zeros(6, np.float32))
    with pytest.raises(tg.InputError, match="argument 'finger' must be finite"):
        sim.step(np.zeros(6), finger=float("nan"))
    with pytest.raises(tg.InputError, match=r"unknown object 'sofa' \(bundled: .*soda_can"):
        tg.Sim("sofa")
    with pytest.raises(tg.MissingFileError):
        tg.Sim(str(tmp_path / "nope.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[object]\nshape = "cylinder"\nradius = -1.0\n')
    with pytest.raises(tg.FileFormatError, match="bad.toml"):
        tg.Sim(bad)
    with pytest.raises(tg.InputError, match="control_rate_hz"):
        tg.Sim("soda_can", control_rate_hz=300)
    with pytest.raises(tg.InputError, match="argument 'start' is for free space"):
        tg.Sim("soda_can", start=np.zeros(6))


def test_collect_free_motion() -> None:
    d = tg.Sim.collect_free_motion(2.0, seed=1, control_rate_hz=100)
    n = len(d["t"])
    assert n == 200 and d["rate_hz"] == 100 and d["contact_rows"] == 0
    for k in ("q", "qd", "tau", "tau_true"):
        assert d[k].shape == (n, 6) and d[k].dtype == np.float64
    np.testing.assert_allclose(np.diff(d["t"]), 0.01)
    assert np.abs(d["qd"]).max() > 0.01  # it moves
    with pytest.raises(tg.InputError, match="excitation.duration"):
        tg.Sim.collect_free_motion(-1.0)


def test_batch_equals_single_simulations() -> None:
    n = 3
    batch = tg.SimBatch(n, "soda_can", seed=10, control_rate_hz=100)
    singles = [tg.Sim("soda_can", seed=10 + i, control_rate_hz=100) for i in range(n)]
    rng = np.random.default_rng(0)
    for _ in range(10):
        cmd = rng.uniform(-0.05, 0.05, (n, 6))
        finger = rng.uniform(0, 1, n)
        out = batch.step(cmd, finger)
        for i, s in enumerate(singles):
            o = s.step(cmd[i].copy(), float(finger[i]))
            for k in ("q", "qd", "tau_s", "finger_closure"):
                np.testing.assert_array_equal(out[k][i], o[k])
            np.testing.assert_array_equal(out["contact_wrench_hand"][i], s.ground_truth["contact_wrench_hand"])
    assert out["q"].shape == (n, 6) and out["t"].shape == (n,)
    assert len(batch.metrics()) == n and batch.num_envs == n
    again = batch.reset(index=1, seed=99)
    np.testing.assert_array_equal(again["q"][1], tg.Sim("soda_can", seed=99, control_rate_hz=100).observation["q"])
    assert again["t"][0] > 0.0 and again["t"][1] == 0.0
    assert repr(batch) == "SimBatch(3, object='soda_can', seed=10, control_rate_hz=100)"
    with pytest.raises(tg.InputError, match="argument 'joint_velocity' has 2 rows, there are 3 environments"):
        batch.step(np.zeros((2, 6)))
    with pytest.raises(tg.InputError, match="argument 'finger' has length 2"):
        batch.step(np.zeros((3, 6)), np.zeros(2))
    with pytest.raises(tg.InputError, match="argument 'index' is 3"):
        batch.reset(index=3)


def test_run_grasp_and_recording(bias: tg.BiasModel, tmp_path: Path) -> None:
    sim = tg.Sim("soda_can_backstop", seed=1, control_rate_hz=100)
    ctrl = tg.TactileController(bias, "default", rate_hz=100.0)
    path = tmp_path / "grasp.mcap"
    run = sim.run_grasp(ctrl, max_time=4.0, record=path)
    assert isinstance(run["success"], bool) and run["object"] == "soda_can_backstop" and run["seed"] == 1
    trace = run["trace"]
    n = run["control_steps"]
    assert len(trace["t"]) == n == len(trace["status"]) and trace["wrench_estimated"].shape == (n, 6)
    assert trace["wrench_true"].shape == (n, 6) and trace["wrench_sigma"].shape == (n, 6)
    assert run["metrics"]["duration"] == pytest.approx(trace["t"][-1] + 0.01, abs=1e-9)
    # The simulation and the controller given are untouched.
    assert sim.time == 0.0 and ctrl.status == "approaching" and ctrl.t == 0.0
    assert run["recording"]["path"] == str(path) and run["recording"]["messages"] > 0

    rec = tg.read_recording(path)
    assert {"/joint_states", "/wrench/estimated", "/wrench/true", "/controller", "/events"} <= set(rec)
    w = rec["/wrench/estimated"]
    assert len(w["t"]) == n and w["t"].dtype == np.float64
    np.testing.assert_allclose(w["force.z"], trace["wrench_estimated"][:, 2], atol=1e-9)
    np.testing.assert_allclose(rec["/wrench/true"]["force.z"], trace["wrench_true"][:, 2], atol=1e-9)
    info = tg.recording_info(path)
    assert info["truncated"] is None and info["metadata"]["run_info"]["seed"] == "1"
    assert info["topics"]["/wrench/estimated"]["count"] == n

    # A file cut short by a crash reads up to the damaged part.
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    partial = tg.read_recording(cut)
    assert 0 < len(partial["/joint_states"]["t"]) < n
    assert tg.recording_info(cut)["truncated"] is not None
    with pytest.raises(tg.MissingFileError):
        tg.read_recording(tmp_path / "none.mcap")
    (tmp_path / "junk.mcap").write_bytes(b"junk")
    with pytest.raises(tg.FileFormatError):
        tg.read_recording(tmp_path / "junk.mcap")


def test_run_grasp_on_tick_sees_the_ticks_the_trace_records(bias: tg.BiasModel) -> None:
    sim = tg.Sim("soda_can_backstop", seed=1, control_rate_hz=100)
    ctrl = tg.TactileController(bias, "default", rate_hz=100.0)
    ticks: list[dict[str, object]] = []
    run = sim.run_grasp(ctrl, max_time=2.0, on_tick=ticks.append)
    trace = run["trace"]
    assert len(ticks) == run["control_steps"] == len(trace["t"]) > 100
    first = ticks[0]
    assert {"t", "q", "qd", "tau_s", "joint_velocity", "finger", "status", "wrench_hand"} <= set(first)
    assert first["q"].shape == (6,) and first["contact_wrench_hand"].shape == (6,)
    np.testing.assert_array_equal([t["t"] for t in ticks], trace["t"])
    np.testing.assert_array_equal(np.array([t["wrench_hand"] for t in ticks]), trace["wrench_estimated"])
    np.testing.assert_array_equal(np.array([t["contact_wrench_hand"] for t in ticks]), trace["wrench_true"])
    assert [t["status"] for t in ticks] == list(trace["status"])
    # The same episode without the callback: the callback observes, it changes nothing.
    plain = sim.run_grasp(ctrl, max_time=2.0)
    np.testing.assert_array_equal(plain["trace"]["wrench_estimated"], trace["wrench_estimated"])

    # A truthy return ends the episode after that tick; an exception ends it and is raised.
    stopped = sim.run_grasp(ctrl, max_time=2.0, on_tick=lambda tick: tick["t"] >= 0.495)
    assert stopped["control_steps"] == 51

    def fail(tick: dict[str, object]) -> None:
        raise ValueError("from the callback")

    with pytest.raises(ValueError, match="from the callback"):
        sim.run_grasp(ctrl, max_time=2.0, on_tick=fail)


def test_run_grasp_releases_the_gil(bias: tg.BiasModel) -> None:
    sim = tg.Sim("soda_can_backstop", seed=2, control_rate_hz=100)
    ctrl = tg.TactileController(bias, rate_hz=100.0)
    done = threading.Event()
    result: list[dict[str, object]] = []

    def work() -> None:
        result.append(sim.run_grasp(ctrl, max_time=3.0))
        done.set()

    worker = threading.Thread(target=work)
    worker.start()
    spins = 0
    while not done.is_set():
        spins += 1  # only runs while the episode runs if the GIL is free
    worker.join()
    assert result and spins > 1000


def test_run_grasp_argument_checks(bias: tg.BiasModel) -> None:
    with pytest.raises(tg.InputError, match="free space"):
        tg.Sim(None).run_grasp(tg.TactileController(bias))
    with pytest.raises(tg.InputError, match="the controller runs at 1000 Hz, the simulation at 100 Hz"):
        tg.Sim("soda_can", control_rate_hz=100).run_grasp(tg.TactileController(bias))


@pytest.mark.parametrize(
    ("joint", "value"),
    [(0, 1e308), (1, -1e308), (1, 0.0), (2, 7.0), (5, -7.0)],
)
def test_a_free_space_start_outside_the_joint_ranges_is_refused(joint: int, value: float) -> None:
    # 1e308 gave NaN torques and a start past a limit -1703 N m on the first step.
    start = np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3])
    start[joint] = value
    arm = tg.Arm.mico()
    with pytest.raises(tg.InputError, match=r"`start`: joint '.*' starts at .* rad, outside its range \[") as info:
        tg.Sim(None, start=start)
    assert arm.joint_names[joint] in str(info.value)


def test_a_free_space_start_inside_the_ranges_gives_finite_small_torques() -> None:
    sim = tg.Sim(None, start=np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3]))
    obs = sim.step(np.zeros(6))
    assert np.all(np.isfinite(obs["tau_s"])) and np.max(np.abs(obs["tau_s"])) < 50.0


@pytest.mark.parametrize("max_time", [-1.0, 0.0])
def test_run_grasp_refuses_a_time_limit_that_is_not_positive(max_time: float) -> None:
    sim = tg.Sim("soda_can", control_rate_hz=100)
    ctrl = tg.TactileController(tg.BiasModel.none(), "default", rate_hz=100.0)
    with pytest.raises(tg.InputError, match=r"max_time must be finite and > 0 s, got"):
        sim.run_grasp(ctrl, max_time=max_time)
