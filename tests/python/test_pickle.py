"""Pickling of Sim, SimBatch, TactileController and the Gymnasium environment: a copy made
mid-episode continues bit-identically (the same floats as the original from then on)."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tactile_grasp as tg

RNG_SEED = 11


def commands(n: int, seed: int = RNG_SEED) -> list[tuple[np.ndarray, float]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-0.3, 0.3, 6), float(rng.uniform(0, 1))) for _ in range(n)]


def same(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


@pytest.mark.parametrize("scene", ["soda_can", None])
def test_sim_round_trip_mid_episode_continues_bit_identically(scene: str | None) -> None:
    sim = tg.Sim(scene, seed=3, control_rate_hz=100)
    sim.reset(5)  # an explicit reset with another seed: the copy must start from it too
    cmds = commands(60)
    for v, f in cmds[:30]:
        sim.step(v, f)
    clone = pickle.loads(pickle.dumps(sim))
    assert repr(clone) == repr(sim) and clone.time == sim.time
    same(clone.observation, sim.observation)
    for v, f in cmds[30:]:
        same(clone.step(v, f), sim.step(v, f))
    same(clone.ground_truth["contacts"], sim.ground_truth["contacts"])
    np.testing.assert_array_equal(clone.ground_truth["hand_pose"], sim.ground_truth["hand_pose"])
    assert clone.metrics == sim.metrics
    # and the round trip changes nothing against a run that never pickled
    fresh = tg.Sim(scene, seed=3, control_rate_hz=100)
    fresh.reset(5)
    for v, f in cmds:
        last = fresh.step(v, f)
    same(last, sim.observation)


def test_sim_copy_of_a_file_scene_needs_no_file(tmp_path: Path) -> None:
    text = (Path(__file__).parents[2] / "crates" / "sim" / "data" / "objects" / "soda_can.toml").read_text()
    path = tmp_path / "can.toml"
    path.write_text(text)
    sim = tg.Sim(str(path), seed=2, control_rate_hz=100)
    sim.step(np.zeros(6), 0.2)
    data = pickle.dumps(sim)
    path.unlink()
    clone = pickle.loads(data)
    same(clone.step(np.full(6, 0.1)), sim.step(np.full(6, 0.1)))


def test_sim_copy_and_deepcopy_are_independent() -> None:
    sim = tg.Sim("soda_can", seed=1, control_rate_hz=100)
    sim.step(np.full(6, 0.2))
    for clone in (copy.copy(sim), copy.deepcopy(sim)):
        assert clone is not sim
        clone.step(np.full(6, -0.2))
        assert clone.time > sim.time


def test_start_pose_and_reset_clear_the_log() -> None:
    start = np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3])
    sim = tg.Sim(None, start=start, control_rate_hz=100)
    for v, f in commands(10):
        sim.step(v, f)
    sim.reset()
    small = len(pickle.dumps(sim))
    clone = pickle.loads(pickle.dumps(sim))
    same(clone.observation, sim.observation)
    for v, f in commands(10):
        sim.step(v, f)
    # 56 bytes per logged step (plus a few of pickle's length framing)
    assert 10 * 56 <= len(pickle.dumps(sim)) - small <= 10 * 56 + 8


def test_corrupt_state_raises_input_error() -> None:
    sim = tg.Sim("soda_can", control_rate_hz=100)
    ctor, args = sim.__reduce__()
    with pytest.raises(tg.InputError, match="commands"):
        ctor(*args[:-1], b"\x00" * 13)
    with pytest.raises(tg.InputError, match="unknown bundled object"):
        ctor("no_such_scene", *args[1:])


def test_controller_round_trip_mid_episode(arm: tg.Arm, home: np.ndarray) -> None:
    model = tg.BiasModel.none(residual_std=np.full(6, 0.05))
    ctrl = tg.TactileController(model, "default", rate_hz=100.0)
    rng = np.random.default_rng(0)
    g = arm.gravity_torques(home)

    def sample() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        push = np.array([0, 0, -3.0 * rng.uniform(), 0, 0, 0])
        return home, rng.normal(0, 0.01, 6), g - arm.jacobian(home, frame="hand").T @ push, float(rng.uniform())

    samples = [sample() for _ in range(80)]
    for q, qd, tau, fc in samples[:40]:
        ctrl.step(q, qd, tau, finger_closure=fc)
    clone = pickle.loads(pickle.dumps(ctrl))
    assert clone.status == ctrl.status and clone.t == ctrl.t
    for q, qd, tau, fc in samples[40:]:
        a, b = clone.step(q, qd, tau, finger_closure=fc), ctrl.step(q, qd, tau, finger_closure=fc)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
    assert repr(clone.state_dict) == repr(ctrl.state_dict)
    ctrl.reset()
    assert pickle.loads(pickle.dumps(ctrl)).status == "approaching"


def test_controller_with_a_trained_model_and_params_round_trips() -> None:
    data = tg.Sim.collect_free_motion(4.0, seed=1)
    model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
    params = tg.ControllerParams.named("default").replace({"laws.v_dz": 0.01})
    ctrl = tg.TactileController(model, params, rate_hz=1000.0)
    for k in range(20):
        ctrl.step(data["q"][k], data["qd"][k], data["tau"][k])
    clone = pickle.loads(pickle.dumps(ctrl))
    assert clone.params == params and clone.bias.kind == "model-based"
    np.testing.assert_array_equal(clone.tau_bias, ctrl.tau_bias)
    np.testing.assert_array_equal(clone.wrench_filtered, ctrl.wrench_filtered)


def test_a_trained_model_keeps_its_training_report() -> None:
    # Issue 34: pickling went through the model file's bytes alone and lost the report.
    data = tg.Sim.collect_free_motion(4.0, seed=2)
    model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
    report = model.training_report
    assert report is not None and report["kind"] == "model-based"
    for clone in (pickle.loads(pickle.dumps(model)), copy.deepcopy(model), copy.copy(model)):
        assert clone.training_report == report
        np.testing.assert_array_equal(clone.predict(data["q"][:20], data["qd"][:20]), model.predict(data["q"][:20], data["qd"][:20]))
    # A model without one (loaded from a file) stays without.
    loaded = tg.BiasModel.from_bytes(model.to_bytes())
    assert pickle.loads(pickle.dumps(loaded)).training_report is None
    # A corrupt pickled report is an error of the package's tree, not a foreign exception.
    with pytest.raises(tg.InputError, match="pickled training report"):
        tg.BiasModel._from_pickle(model.to_bytes(), "{not json")


def test_sim_batch_round_trip() -> None:
    batch = tg.SimBatch(3, "soda_can", seed=4, control_rate_hz=100)
    rng = np.random.default_rng(1)
    for _ in range(10):
        batch.step(rng.uniform(-0.2, 0.2, (3, 6)), rng.uniform(0, 1, 3))
    batch.reset(1, seed=99)
    batch.step(rng.uniform(-0.2, 0.2, (3, 6)))
    clone = pickle.loads(pickle.dumps(batch))
    assert repr(clone) == repr(batch)
    for _ in range(10):
        v, f = rng.uniform(-0.2, 0.2, (3, 6)), rng.uniform(0, 1, 3)
        same(clone.step(v, f), batch.step(v, f))
    assert clone.metrics() == batch.metrics()


def test_env_round_trip() -> None:
    gym = pytest.importorskip("gymnasium")
    import tactile_grasp.env as tg_env

    env = gym.make(tg_env.ENV_ID, bias=tg_env.default_bias_model())
    obs, _ = env.reset(seed=3)
    actions = np.random.default_rng(2).uniform(-1, 1, (40, 7)).astype(np.float32)
    for a in actions[:20]:
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in actions[20:]:
        x, y = clone.step(a), env.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]
    # the environment's RNG travels too: the next resets agree
    np.testing.assert_array_equal(clone.reset()[0], env.reset()[0])


def test_async_vector_env() -> None:
    gym = pytest.importorskip("gymnasium")
    import tactile_grasp.env as tg_env

    def make() -> Any:
        return gym.make(tg_env.ENV_ID, bias=tg.BiasModel.none())

    actions = np.random.default_rng(5).uniform(-1, 1, (15, 2, 7)).astype(np.float32)
    runs = []
    # spawn, not fork: a forked child of a process with Rust threads (rayon) may hang.
    for envs in (gym.vector.SyncVectorEnv([make, make]), gym.vector.AsyncVectorEnv([make, make], context="spawn")):
        try:
            obs, _ = envs.reset(seed=[1, 2])
            trace = [obs]
            for a in actions:
                trace.append(envs.step(a)[0])
        finally:
            envs.close()
        runs.append(np.array(trace))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_controller_pickle_size_does_not_grow_with_the_steps_run(arm: tg.Arm, home: np.ndarray) -> None:
    # The controller pickles its state, not the samples since the reset (which cost 160 bytes
    # a tick: 96 MB after 600,000 ticks), and the copy still continues bit-identically.
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=np.full(6, 0.05)), "default", rate_hz=1000.0)
    g = arm.gravity_torques(home)
    sizes = []
    for k in range(5000):
        ctrl.step(home, np.zeros(6), g)
        if k in (0, 99, 4999):
            sizes.append(len(pickle.dumps(ctrl)))
    assert sizes[0] == sizes[1] == sizes[2], sizes
    assert sizes[0] < 8000
    clone = pickle.loads(pickle.dumps(ctrl))
    for _ in range(50):
        a, b = clone.step(home, np.zeros(6), g), ctrl.step(home, np.zeros(6), g)
        np.testing.assert_array_equal(a[0], b[0])
    assert repr(clone.state_dict) == repr(ctrl.state_dict)


def test_controller_pickle_continues_the_default_time() -> None:
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=np.full(6, 0.05)), "default", rate_hz=100.0)
    q = np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3])
    for _ in range(3):
        ctrl.step(q, np.zeros(6), np.zeros(6))
    clone = pickle.loads(pickle.dumps(ctrl))
    clone.step(q, np.zeros(6), np.zeros(6))
    ctrl.step(q, np.zeros(6), np.zeros(6))
    assert clone.t == ctrl.t == pytest.approx(0.03)
    assert clone.status == ctrl.status != "fault"


def test_controller_state_of_another_version_or_an_old_pickle_is_refused() -> None:
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=np.full(6, 0.05)), "default", rate_hz=100.0)
    ctor, args = ctrl.__reduce__()
    state = args[4]
    assert isinstance(state, bytes) and state[:8] == b"tgctrlst"
    future = state[:8] + (99).to_bytes(4, "little") + state[12:]
    with pytest.raises(tg.InputError, match="snapshot version 99, this build reads version 1"):
        ctor(*args[:4], future, *args[5:])
    # What an older version pickled: the samples since the reset (8-byte floats).
    with pytest.raises(tg.InputError, match="not a controller snapshot"):
        ctor(*args[:4], np.zeros(20).tobytes())
    with pytest.raises(tg.InputError, match="ends early"):
        ctor(*args[:4], state[:-8], *args[5:])
