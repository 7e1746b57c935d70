"""The Gymnasium environment: check_env with warnings as errors, registration on import of
tactile_grasp.env only, seeding, time-limit truncation, the action mapping."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tactile_grasp as tg
import tactile_grasp.env as tg_env


@pytest.fixture(scope="module")
def bias() -> tg.BiasModel:
    return tg_env.default_bias_model()


def test_check_env_passes_with_warnings_as_errors(bias: tg.BiasModel) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(tg_env.ENV_ID, bias=bias).unwrapped)
        check_env(tg_env.TactileGraspEnv(bias=bias), skip_render_check=True)


def test_importing_the_package_does_not_import_gymnasium() -> None:
    code = "import sys, tactile_grasp; print('gymnasium' in sys.modules, 'tactile_grasp/Grasp-v0' in str(sys.modules.get('gymnasium')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split()[0] == "False"
    code = "import gymnasium as gym; env = gym.make('tactile_grasp.env:tactile_grasp/Grasp-v0'); print(env.spec.id)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "tactile_grasp/Grasp-v0"


def test_spaces_and_seeding(bias: tg.BiasModel) -> None:
    env = gym.make(tg_env.ENV_ID, bias=bias)
    assert env.observation_space.shape == (18,) and env.action_space.shape == (7,)
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset(seed=5)
    o3, _ = env.reset(seed=6)
    np.testing.assert_array_equal(o1, o2)
    assert not np.array_equal(o1, o3)
    assert env.observation_space.contains(o1)
    a = np.array([0, 0, 1, 0, 0, 0, -1], dtype=np.float32)
    env.reset(seed=5)
    r1 = [env.step(a) for _ in range(3)]
    env.reset(seed=5)
    r2 = [env.step(a) for _ in range(3)]
    for (oa, ra, *_), (ob, rb, *_) in zip(r1, r2):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb


def test_observation_is_the_estimated_wrench(bias: tg.BiasModel) -> None:
    env = tg_env.TactileGraspEnv(bias=bias)
    obs, info = env.reset(seed=1)
    sim_obs = env._sim.observation
    arm = tg.Arm.mico()
    expected = arm.wrench_from_torques(sim_obs["q"], bias.predict(sim_obs["q"], sim_obs["qd"]) - sim_obs["tau_s"])
    np.testing.assert_allclose(obs[12:], np.clip(expected, -200, 200))
    np.testing.assert_allclose(obs[6:12], sim_obs["qd"])
    assert info["t"] == 0.0 and info["success"] is False


def test_action_moves_the_hand_along_its_z(bias: tg.BiasModel) -> None:
    env = tg_env.TactileGraspEnv(bias=bias, max_linear_speed=0.02)
    env.reset(seed=1)
    z0 = env._sim.ground_truth["hand_pose"][:3, 3]
    axis = env._sim.ground_truth["hand_pose"][:3, 2]
    for _ in range(20):
        env.step(np.array([0, 0, 1, 0, 0, 0, -1], dtype=np.float32))
    moved = env._sim.ground_truth["hand_pose"][:3, 3] - z0
    # 0.2 s at up to 0.02 m/s along hand +z (the servo lags, and the arm sags a little
    # under gravity at the start).
    along = moved @ axis
    assert 0.001 < along <= 0.0041
    assert np.linalg.norm(moved - along * axis) < 0.5 * along


def test_time_limit_truncates(bias: tg.BiasModel) -> None:
    env = gym.make(tg_env.ENV_ID, bias=bias, max_episode_steps=4)
    env.reset(seed=0)
    flags = [env.step(np.zeros(7, dtype=np.float32))[3] for _ in range(4)]
    assert flags == [False, False, False, True]
