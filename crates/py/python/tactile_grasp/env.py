"""A Gymnasium environment around the Rust simulation: grasping by touch.

Importing this module registers ``tactile_grasp/Grasp-v0`` (importing ``tactile_grasp`` does
not import gymnasium)::

    import gymnasium as gym
    import tactile_grasp.env  # noqa: F401  (registers the environment)
    env = gym.make("tactile_grasp/Grasp-v0", object="soda_can_backstop")
    # or, without the import: gym.make("tactile_grasp.env:tactile_grasp/Grasp-v0")

Observation (18 float64 values): the joint angles ``q`` (continuous joints wrapped to
[-pi, pi)), the joint velocities ``qd`` and the *estimated* hand wrench
``[f_x, f_y, f_z, tau_x, tau_y, tau_z]`` (hand frame, the reaction on the hand) computed from
the measured joint torques with a bias model, as the tactile controller sees it. No vision and
no ground truth: the same observation is available on the real arm.

Action (7 values in [-1, 1]): the hand twist ``[v; omega]`` in the hand frame, scaled to at most
``max_linear_speed`` m/s and ``max_angular_speed`` rad/s per axis (the controller's safety caps),
and the finger target closure ``(a[6] + 1) / 2`` in [0, 1]. The twist becomes joint velocities
through the damped inverse Jacobian.

Reward, from the simulation's grasp metrics: ``+1`` when a grasp forms (both fingers pressing
the object), ``100 x`` the rise of the object's highest lift (m) at each step, ``+10`` on success
(lifted 5 cm and held 2 s), minus ``0.01 x`` the true contact force above 15 N. The episode
terminates on success or when the object tips over (tilt above 60 degrees); the registered
environment is truncated after 3000 steps (30 s at the default 100 Hz).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from tactile_grasp._native import Arm, BiasModel, Sim

__all__ = ["ENV_ID", "TactileGraspEnv", "default_bias_model"]

ENV_ID = "tactile_grasp/Grasp-v0"

_FORCE_LIMIT = 15.0
_TIP_OVER = math.radians(60.0)
_WRENCH_BOUND = 200.0
_default_bias: BiasModel | None = None


def default_bias_model() -> BiasModel:
    """The bias model the environment uses unless given one: the model-based calibration fitted
    to 20 s of simulated free motion (once per process, about a second)."""
    global _default_bias
    if _default_bias is None:
        data = Sim.collect_free_motion(20.0, seed=0)
        _default_bias = BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
    return _default_bias


class TactileGraspEnv(gym.Env[NDArray[np.float64], NDArray[np.float32]]):
    """Grasp an object by touch with the simulated Kinova Mico (see the module docstring).

    Args:
        object: A bundled object scene (``Sim.object_names()``) or an object TOML file.
        control_rate_hz: Steps per simulated second (100 or 1000; physics runs at 1 kHz).
        bias: The bias model of the wrench estimate (default: :func:`default_bias_model`).
        max_linear_speed: Hand speed at action 1, m/s.
        max_angular_speed: Hand angular speed at action 1, rad/s.
        render_mode: Only None (no rendering).
    """

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 100}

    def __init__(
        self,
        object: str = "soda_can_backstop",
        control_rate_hz: int = 100,
        bias: BiasModel | None = None,
        max_linear_speed: float = 0.02,
        max_angular_speed: float = 0.2,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode must be None, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": control_rate_hz}
        self._sim = Sim(object, seed=0, control_rate_hz=control_rate_hz)
        self._arm = Arm.mico()
        self._bias = bias if bias is not None else default_bias_model()
        self._scale = np.array([max_linear_speed] * 3 + [max_angular_speed] * 3)
        self._continuous = ~np.isfinite(self._arm.lower_limits)
        qd_max = 1.5 * self._arm.velocity_limits
        high = np.concatenate([np.full(6, 2 * np.pi), qd_max, np.full(6, _WRENCH_BOUND)])
        self._obs_high = high
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(7,), dtype=np.float32)
        self._max_lift = 0.0
        self._grasped = False

    def _observe(self, obs: dict[str, Any]) -> NDArray[np.float64]:
        q, qd, tau_s = obs["q"], obs["qd"], obs["tau_s"]
        # External torques: the calibrated bias minus the measured torque (docs/FRAMES.md).
        wrench = self._arm.wrench_from_torques(q, self._bias.predict(q, qd) - tau_s, frame="hand")
        q_obs = np.where(self._continuous, (q + np.pi) % (2 * np.pi) - np.pi, q)
        out: NDArray[np.float64] = np.clip(np.concatenate([q_obs, qd, wrench]), -self._obs_high, self._obs_high)
        return out

    def _info(self) -> dict[str, Any]:
        m = self._sim.metrics
        return {
            "success": m["success"],
            "time_to_first_contact": m["time_to_first_contact"],
            "time_to_grasp": m["time_to_grasp"],
            "max_lift": m["max_lift"],
            "peak_contact_force": m["peak_contact_force"],
            "t": self._sim.time,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Starts an episode; the start pose comes from the environment's seeded RNG."""
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        obs = self._sim.reset(episode_seed)
        self._max_lift = 0.0
        self._grasped = False
        return self._observe(obs), self._info()

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        q = self._sim.observation["q"]
        twist = a[:6] * self._scale
        qd_cmd = self._arm.joint_velocities_from_twist(q, twist, frame="hand")
        obs = self._sim.step(qd_cmd, finger=0.5 * (a[6] + 1.0))
        m = self._sim.metrics
        force = float(np.linalg.norm(self._sim.ground_truth["contact_wrench_hand"][:3]))
        reward = 100.0 * (m["max_lift"] - self._max_lift) - 0.01 * max(0.0, force - _FORCE_LIMIT)
        self._max_lift = m["max_lift"]
        if m["time_to_grasp"] is not None and not self._grasped:
            self._grasped = True
            reward += 1.0
        if m["success"]:
            reward += 10.0
        terminated = bool(m["success"] or m["max_object_tilt"] > _TIP_OVER)
        return self._observe(obs), float(reward), terminated, False, self._info()

    def close(self) -> None:
        """Nothing to release: the simulation is freed with the environment."""


gym.register(id=ENV_ID, entry_point="tactile_grasp.env:TactileGraspEnv", max_episode_steps=3000)
