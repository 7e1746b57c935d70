"""Shared fixtures of the Python test suite (run by scripts/test-python.sh on the installed
package: these tests never import from the source tree)."""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tactile_grasp as tg

# The SRDF "Home" pose of the Mico (kinova-ros, kinova_moveit m1n6s200_moveit_config/config/
# m1n6s200.srdf, pull request 418).
HOME = np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233])


@pytest.fixture
def arm() -> tg.Arm:
    return tg.Arm.mico()


@pytest.fixture
def home() -> np.ndarray:
    return HOME.copy()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def random_q(arm: tg.Arm, rng: np.random.Generator) -> np.ndarray:
    """A random configuration inside the joint limits (continuous joints over one turn)."""
    lo = np.where(np.isfinite(arm.lower_limits), arm.lower_limits, 0.0)
    hi = np.where(np.isfinite(arm.upper_limits), arm.upper_limits, 2 * np.pi)
    return rng.uniform(lo, hi)


def free_motion(arm: tg.Arm, n: int = 4000, seed: int = 0, inertia: bool = True) -> dict[str, np.ndarray]:
    """Synthetic free motion of the Mico at 1 kHz: sinusoids around the home pose, with sensors
    that read 1.1 x gravity, an offset and 0.3 N m of Coulomb friction (no contact), plus the
    arm's inertial torque (unless ``inertia`` is False)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    phase = rng.uniform(0, 2 * np.pi, 6)
    freq = rng.uniform(0.3, 0.8, 6)
    q = HOME + 0.6 * np.sin(2 * np.pi * freq * t[:, None] + phase)
    qd = 0.6 * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None] + phase)
    qdd = -0.6 * (2 * np.pi * freq) ** 2 * np.sin(2 * np.pi * freq * t[:, None] + phase)
    g = np.array([arm.gravity_torques(x) for x in q])
    # What a torque sensor reads in free motion includes the arm's inertial torque M(q) qdd,
    # which training takes out again (remove_inertia).
    tau = 1.1 * g + 0.05 + 0.3 * np.tanh(qd / 0.01)
    if inertia:
        tau = tau + np.array([arm.inverse_dynamics(a, b, c) - arm.inverse_dynamics(a, b, 0 * c) for a, b, c in zip(q, qd, qdd)])
    return {"t": t, "q": q, "qd": qd, "tau": tau}


# The bags the reader tests write: kinova-ros's joint-state topic and the ROS 2 message
# definition of sensor_msgs/msg/JointState, as mcap_ros2's writer takes it.
TOPIC = "/m1n6s200_driver/out/joint_state"
JOINT_STATE_DEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


#: The page whose commands the ROS tests run as a user would.
REAL_ARM = Path(__file__).resolve().parents[2] / "docs" / "REAL_ARM.md"


def documented(marker: str, module: str, **placeholders: Any) -> list[str]:
    """The command of docs/REAL_ARM.md after ``<!-- marker -->`` with its ``{object}``,
    ``{model}``, ``{out}`` filled in: the arguments after ``python -m MODULE``. The tests run
    what the page tells a user to run."""
    found = re.search(rf"<!-- {marker} -->\n```\w*\n(.+)\n```", REAL_ARM.read_text())
    assert found, f"no command after <!-- {marker} --> in {REAL_ARM}"
    argv = shlex.split(found.group(1))
    assert argv[:3] == ["python", "-m", module], argv
    return [arg.format(**placeholders) for arg in argv[3:]]


# The real arms' logs (never copied into the repository): `TG_REAL_DATA` when set, else the first
# `shared/data/real` in an ancestor of the repository root, as crates/test-support's real_data.
REPO = Path(__file__).resolve().parents[2]


def real_data_root() -> Path:
    """The real logs' folder: ``$TG_REAL_DATA``, else the first existing ``shared/data/real``
    in the repository root or one of its ancestors (else the parent's, missing)."""
    given = os.environ.get("TG_REAL_DATA")
    if given:
        return Path(given)
    for ancestor in (REPO, *REPO.parents):
        candidate = ancestor / "shared" / "data" / "real"
        if candidate.is_dir():
            return candidate
    return REPO.parent / "shared" / "data" / "real"


def real_data(relative: str) -> Path:
    """``relative`` in the real logs' folder; when missing, a failure under ``CI=true`` and a
    loud skip otherwise."""
    path = real_data_root() / relative
    if path.exists():
        return path
    message = (
        f"the real-data file {path} is missing (set TG_REAL_DATA to the folder holding "
        "franka-panda-gaz2019/ and kuka-lwr4-flobaroid/)"
    )
    if os.environ.get("CI") == "true":
        pytest.fail(f"{message}; under CI=true this is a failure, not a skip")
    print(f"\n*** SKIPPED: {message} ***\n")
    pytest.skip(f"*** SKIPPED: {message} ***")
