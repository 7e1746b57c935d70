"""Property-based test of the stamp checks through Python's reader (issue 34, item 4): header
stamps in any unit (ns, us, ms, s per tick) and any order (sorted, shuffled, one repeated,
partly zero, one negative), read with either clock. Every generated log either raises an
error of the package's tree naming the topic, or gives samples whose times strictly increase
at a plausible rate (10 Hz to 10 kHz).

Derandomized with a fixed example budget, as tests/python/test_hypothesis.py; bags are
written in a temporary directory with the reference ROS 2 MCAP writer (mcap-ros2-support, a
test extra).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap_ros2.writer import Writer

import tactile_grasp as tg
from conftest import JOINT_STATE_DEF, TOPIC

ARM = [f"m1n6s200_joint_{i}" for i in range(1, 7)]
BASE_NS = 1_700_000_000 * 10**9


@st.composite
def stamped_logs(draw: st.DrawFn) -> tuple[list[int], int, str]:
    """Header stamps (signed ns), the log-time interval (ns) and the clock to read with."""
    n = draw(st.integers(2, 80))
    unit = draw(st.sampled_from([1, 1_000, 1_000_000, 1_000_000_000]))
    dt = draw(st.integers(1, 2_000)) * unit
    stamps = [BASE_NS + k * dt for k in range(n)]
    order = draw(st.sampled_from(["sorted", "shuffled", "duplicated", "partly-zero", "negative"]))
    if order == "shuffled":
        stamps = draw(st.permutations(stamps))
    elif order == "duplicated":
        k = draw(st.integers(0, n - 2))
        stamps[k + 1] = stamps[k]
    elif order == "partly-zero":
        zeros = draw(st.sets(st.integers(1, n - 1), min_size=1))
        stamps = [0 if k in zeros else s for k, s in enumerate(stamps)]
    elif order == "negative":
        k = draw(st.integers(0, n - 1))
        stamps[k] = -draw(st.integers(1, 5 * 10**9))
    return stamps, dt, draw(st.sampled_from(["header", "log"]))


def write(path: Path, stamps: list[int], log_dt: int) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for k, ns in enumerate(stamps):
            msg = {
                "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": ""},
                "name": ARM,
                "position": [0.1 * j + 1e-3 * k for j in range(6)],
                "velocity": [0.1] * 6,
                "effort": [0.5 + 0.01 * ((k + j) % 7) for j in range(6)],
            }
            w.write_message(TOPIC, js, msg, log_time=BASE_NS + k * log_dt, sequence=k)
        w.finish()


@settings(
    derandomize=True,
    max_examples=120,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(stamped_logs())
def test_any_stamp_unit_and_order_is_refused_or_plausible(log: tuple[list[int], int, str]) -> None:
    stamps, log_dt, time = log
    with tempfile.TemporaryDirectory() as d:
        bag = Path(d) / "b.mcap"
        write(bag, stamps, log_dt)
        try:
            out = tg.read_joint_states(bag, time=time)
        except tg.TactileGraspError as e:
            assert TOPIC in str(e), str(e)
            return
    t = out["t"]
    assert np.all(np.diff(t) > 0), t
    rate = 1.0 / np.median(np.diff(t))
    assert 10.0 <= rate <= 10_000.0, rate
