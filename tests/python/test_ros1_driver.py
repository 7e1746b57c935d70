"""The simulated kinova-ros driver through a real ROS 1 master: a ``rosmaster`` on 127.0.0.1 and
a free port for this module, the driver (``python -m tactile_grasp.ros1 sim-driver``) and a rospy
client (``ros1_client.py``) as separate processes. Under CI=true these tests run or fail; elsewhere,
without ROS 1, they skip naming scripts/install-ros1.sh."""

from __future__ import annotations

import json
import math
import signal
import socket
import time
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg
from tactile_grasp.ros1 import harness
from tactile_grasp.ros1.kinova import (
    COMMAND_PERIOD,
    FINGER_UNITS_CLOSED,
    DriverNames,
    angle_from_closure,
    rad,
)

CLIENT = Path(__file__).with_name("ros1_client.py")
OBJECT = "soda_can"
NAMES = DriverNames("m1n6s200")
# Bounds of every wait: the driver's start-up, a client's whole plan beyond its own durations.
STARTUP_TIMEOUT = 30.0
PLAN_MARGIN = 30.0
# action_msgs/GoalStatus.
SUCCEEDED, ABORTED, PREEMPTED = 3, 4, 2


@pytest.fixture(scope="module")
def master(tmp_path_factory):
    harness.require_ros1()
    with harness.RosMaster(root=tmp_path_factory.mktemp("ros1")) as m:
        yield m


@pytest.fixture(scope="module")
def sim_start() -> dict:
    """The simulation's first sample: what the driver starts from."""
    return tg.Sim(OBJECT, 0, control_rate_hz=100).reset()


class Driver:
    """A driver process and its ready file."""

    def __init__(self, master: harness.RosMaster, tmp: Path, *args: str) -> None:
        self.ready = tmp / "driver.ready"
        self.truth = tmp / "truth.json"
        self.child = master.spawn(
            ["sim-driver", "--object", OBJECT, "--ready-file", str(self.ready), "--truth", str(self.truth), *args],
            name=f"driver-{tmp.name}",
        )
        self.child.wait_for_file(self.ready, STARTUP_TIMEOUT)

    def terminate(self) -> dict:
        """SIGTERM; the truth it wrote."""
        self.child.signal(signal.SIGTERM)
        code = self.child.wait(10.0)
        assert code == 0, self.child.output()
        return json.loads(self.truth.read_text())


@pytest.fixture
def driver(master, tmp_path):
    """A factory of drivers (one at a time: they share the node name), killed after the test."""
    started = []

    def start(*args: str) -> Driver:
        d = Driver(master, tmp_path, *args)
        started.append(d)
        return d

    yield start
    for d in started:
        d.child.kill()


def run_plan(master: harness.RosMaster, tmp: Path, steps: list[dict]) -> dict:
    """Runs the client with ``steps``; its recording."""
    plan, out = tmp / "plan.json", tmp / "client.json"
    plan.write_text(json.dumps({"robot_name": NAMES.robot_name, "steps": steps}))
    busy = sum(s.get("seconds", 0.0) + s.get("timeout", 0.0) for s in steps)
    with master.spawn([str(CLIENT), str(plan), str(out)], name=f"client-{tmp.name}", module=None) as client:
        code = client.wait(busy + PLAN_MARGIN)
        assert code == 0, client.output()
    return json.loads(out.read_text())


def states(rec: dict, start: float | None = None, end: float | None = None) -> dict[str, np.ndarray]:
    """The joint states received in [start, end) (receive time), as arrays."""
    rows = [r for r in rec["joint_states"] if (start is None or r[0] >= start) and (end is None or r[0] < end)]
    return {
        "recv": np.array([r[0] for r in rows]),
        "stamp": np.array([r[1] for r in rows]),
        "position": np.array([r[2] for r in rows]),
        "velocity": np.array([r[3] for r in rows]),
        "effort": np.array([r[4] for r in rows]),
    }


def assert_mostly_at(v: np.ndarray, expected: float) -> None:
    """At the commanded speed, but for the odd period: the client's 100 Hz and the DSP's 100 Hz
    are two clocks, and a command that arrives just after a pop leaves that period's FIFO empty
    (the arm stops for 10 ms, the command runs one period later), as on the real arm."""
    assert len(v) > 40
    assert np.median(v) == pytest.approx(expected, rel=0.01)
    assert np.mean(np.abs(v - expected) < 0.05 * abs(expected)) >= 0.9, v


def test_master_listens_on_loopback_only(master):
    assert master.uri == f"http://127.0.0.1:{master.port}"
    assert master.env["ROS_IP"] == "127.0.0.1" and "ROS_HOSTNAME" not in master.env
    assert master.port != 11311
    assert harness.listening_addresses(master.port) == ["127.0.0.1"]
    # The machine's other addresses (if it has any) do not reach it.
    others = {
        info[4][0]
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)
        if not info[4][0].startswith("127.")
    }
    for address in others:
        with socket.socket() as s:
            s.settimeout(1.0)
            assert s.connect_ex((address, master.port)) != 0, f"the master answers on {address}"


def test_joint_state_names_order_units(master, driver, tmp_path, sim_start):
    d = driver()
    rec = run_plan(master, tmp_path, [{"op": "listen", "seconds": 1.0}])
    assert rec["names"] == NAMES.joint_state_names
    js = states(rec)
    assert len(js["stamp"]) >= 50
    arm = tg.Arm.mico()
    # Positions: rad, the simulation's (the arm holds its start without commands).
    np.testing.assert_allclose(js["position"][:, :6], np.tile(sim_start["q"], (len(js["stamp"]), 1)), atol=1e-3)
    assert np.all(js["position"][:, :6] >= arm.lower_limits - 1e-6)
    assert np.all(js["position"][:, :6] <= arm.upper_limits + 1e-6)
    # Fingers as units * 80/6800 deg (open: ~0), the tips 0 as the real driver.
    np.testing.assert_allclose(js["position"][:, 6:8], angle_from_closure(0.0), atol=1e-3)
    assert np.all(js["position"][:, 8:] == 0.0)
    # Velocities rad/s (at rest), none for fingers.
    assert np.all(np.abs(js["velocity"][:, :6]) < 1e-2)
    assert np.all(js["velocity"][:, 6:] == 0.0)
    # Efforts: the sensed torques (N m): the simulation's at the start, its gravity load on
    # joint 2 of several N m; none for fingers.
    np.testing.assert_allclose(js["effort"][:, :6].mean(axis=0), sim_start["tau_s"], atol=0.3)
    assert js["effort"][:, 1].mean() > 5.0
    assert np.all(js["effort"][:, 6:] == 0.0)
    # joint_torques carries the same torques; tool_wrench the driver's estimate, base frame.
    torques = np.array([r[1:] for r in rec["joint_torques"]])
    np.testing.assert_allclose(torques[:, :6].mean(axis=0), sim_start["tau_s"], atol=0.3)
    assert np.all(torques[:, 6] == 0.0)
    assert {w[1] for w in rec["tool_wrench"]} == {"m1n6s200_link_base"}
    force = np.linalg.norm(np.array([w[2][:3] for w in rec["tool_wrench"]]), axis=1)
    # Nothing touches: the truth is 0, the driver's model-based estimate is off by its bias.
    assert 0.2 < force.mean() < 6.0
    d.terminate()


def test_joint_states_at_100_hz(master, driver, tmp_path):
    d = driver()
    rec = run_plan(master, tmp_path, [{"op": "listen", "seconds": 2.0}])
    js = states(rec)
    for clock in ("stamp", "recv"):
        t = js[clock]
        rate = (len(t) - 1) / (t[-1] - t[0])
        assert 90.0 <= rate <= 110.0, f"{clock}: {rate:.1f} Hz"
    assert np.all(np.diff(js["stamp"]) > 0)
    assert abs(np.median(np.diff(js["stamp"])) - COMMAND_PERIOD) < 0.1 * COMMAND_PERIOD
    d.terminate()


@pytest.mark.parametrize("convert", [True, False], ids=["rad_s", "deg_s"])
def test_velocity_streamed_at_100_hz_moves_at_the_commanded_speed(master, driver, tmp_path, convert):
    d = driver(*([] if convert else ["--no-convert-joint-velocities"]))
    rec = run_plan(
        master,
        tmp_path,
        [
            {"op": "listen", "seconds": 0.2},
            {"op": "stream", "joint": 6, "deg_s": 10.0, "rate": 100, "seconds": 1.0},
            {"op": "listen", "seconds": 0.5},
        ],
    )
    stream = rec["steps"][1]
    first, last = stream["sent"][0], stream["sent"][-1]
    moving = states(rec, first + 0.2, last)
    expected = rad(10.0) if convert else 10.0
    assert_mostly_at(moving["velocity"][:, 5], expected)
    assert np.all(np.abs(moving["velocity"][:, :5]) < 0.05 * expected)
    # Position in rad whatever the velocity unit: 10 deg/s for 1 s.
    before, after = states(rec, end=first), states(rec, start=last + 0.3)
    turned = after["position"][0, 5] - before["position"][-1, 5]
    assert turned == pytest.approx(rad(10.0) * 1.0, rel=0.1)
    # The stream ended: the FIFO ran dry and the arm stopped.
    assert np.all(np.abs(after["velocity"][:, 5]) < 0.02 * expected)
    truth = d.terminate()
    assert truth["driver"]["commands_accepted"] == len(stream["sent"])


def test_commands_at_200_hz_fill_the_buffer_and_the_arm_moves_on(master, driver, tmp_path):
    """The README's warning: faster than 100 Hz fills the 2000-deep buffer, and the arm keeps
    moving after the publisher stops (each command is one 10 ms DSP period, never faster)."""
    d = driver()
    rec = run_plan(
        master,
        tmp_path,
        [
            {"op": "listen", "seconds": 0.2},
            {"op": "stream", "joint": 6, "deg_s": 10.0, "rate": 200, "seconds": 1.0},
            {"op": "listen", "seconds": 1.6},
        ],
    )
    sent = rec["steps"][1]["sent"]
    last = sent[-1]
    # 200 commands, ~100 executed while they came: ~1 s of motion after the publisher stopped.
    still = states(rec, last + 0.1, last + 0.7)
    np.testing.assert_allclose(still["velocity"][:, 5], rad(10.0), rtol=0.05)
    assert len(still["stamp"]) > 40
    done = states(rec, start=last + 1.4)
    assert np.all(np.abs(done["velocity"][:, 5]) < 0.01)
    before = states(rec, end=sent[0])
    turned = done["position"][0, 5] - before["position"][-1, 5]
    # Every command ran for one period at the commanded speed: 2 s worth, not faster.
    assert turned == pytest.approx(rad(10.0) * len(sent) * COMMAND_PERIOD, rel=0.1)
    truth = d.terminate()
    assert truth["driver"]["commands_accepted"] == len(sent)
    assert sum(truth["trace"]["command_received"]) == len(sent)


def test_finger_action_closes_the_fingers_and_returns_a_result(master, driver, tmp_path):
    d = driver()
    units = 1500.0
    rec = run_plan(
        master,
        tmp_path,
        [
            {"op": "fingers", "goal": [units, units, 0.0], "timeout": 10.0},
            {"op": "listen", "seconds": 0.2},
            # Fully closed: the can stands between the fingers at the start pose, so they stop
            # on it and the server reports the stall (aborted, the grip kept).
            {"op": "fingers", "goal": [FINGER_UNITS_CLOSED, FINGER_UNITS_CLOSED, 0.0], "timeout": 15.0},
            {"op": "listen", "seconds": 0.2},
        ],
    )
    reach, stall = rec["steps"][0], rec["steps"][2]
    assert reach["finished"] and reach["state"] == SUCCEEDED
    np.testing.assert_allclose(reach["result"][:2], units, atol=64.0)
    js = states(rec, start=reach["end"], end=stall["start"])
    np.testing.assert_allclose(js["position"][:, 6:8], angle_from_closure(units / FINGER_UNITS_CLOSED), atol=0.02)
    assert stall["finished"] and stall["state"] == ABORTED
    assert units + 100 < min(stall["result"][:2]) < FINGER_UNITS_CLOSED - 1000
    held = states(rec, start=stall["end"])
    held_angle = np.array(stall["result"][:2]) * math.radians(80.0) / FINGER_UNITS_CLOSED
    np.testing.assert_allclose(held["position"][:, 6:8], np.tile(held_angle, (len(held["stamp"]), 1)), atol=0.02)
    truth = d.terminate()
    assert any(truth["trace"]["contact_true"])


def test_a_new_finger_goal_preempts_the_current_one(master, driver, tmp_path):
    d = driver()
    rec = run_plan(
        master,
        tmp_path,
        [{"op": "fingers_preempt", "first": [1500.0, 1500.0, 0.0], "second": [0.0, 0.0, 0.0], "after": 0.15, "timeout": 10.0}],
    )
    step = rec["steps"][0]
    assert (step["first"], step["second"]) == (PREEMPTED, SUCCEEDED)
    d.terminate()


def test_stop_ignores_velocity_commands_until_start(master, driver, tmp_path):
    d = driver()
    rec = run_plan(
        master,
        tmp_path,
        [
            {"op": "service", "name": "stop"},
            {"op": "stream", "joint": 6, "deg_s": 10.0, "rate": 100, "seconds": 0.5},
            {"op": "fingers", "goal": [1500.0, 1500.0, 0.0], "timeout": 5.0},
            {"op": "service", "name": "start"},
            {"op": "stream", "joint": 6, "deg_s": 10.0, "rate": 100, "seconds": 0.5},
            {"op": "listen", "seconds": 0.2},
        ],
    )
    stop, stopped, fingers, start, started, _ = rec["steps"]
    assert stop["response"] == {"stop_result": "Arm stopped"}
    assert start["response"] == {"start_result": "Arm started"}
    assert fingers["state"] == ABORTED
    q_stopped = states(rec, stop["end"], start["start"])["position"][:, 5]
    assert np.ptp(q_stopped) < 1e-3
    q_started = states(rec, start=started["start"])["position"][:, 5]
    assert q_started[-1] - q_started[0] == pytest.approx(rad(10.0) * 0.5, rel=0.15)
    truth = d.terminate()
    assert truth["driver"]["commands_ignored_stopped"] == len(stopped["sent"])


def test_home_arm_returns_to_the_start(master, driver, tmp_path, sim_start):
    d = driver()
    rec = run_plan(
        master,
        tmp_path,
        [
            {"op": "stream", "joint": 6, "deg_s": -20.0, "rate": 100, "seconds": 0.5},
            {"op": "service", "name": "home_arm"},
            {"op": "listen", "seconds": 0.1},
        ],
    )
    stream, home, _ = rec["steps"]
    assert home["response"] == {"homearm_result": "KINOVA ARM HAS BEEN RETURNED HOME"}
    away = states(rec, end=home["start"])["position"][-1, 5]
    assert away < sim_start["q"][5] - 0.15
    back = states(rec, start=home["end"])["position"]
    np.testing.assert_allclose(back[:, :6], np.tile(sim_start["q"], (len(back), 1)), atol=2e-3)
    d.terminate()


def test_non_finite_commands_are_ignored(master, driver, tmp_path):
    d = driver()
    rec = run_plan(
        master,
        tmp_path,
        [{"op": "stream", "joint": 6, "deg_s": "nan", "rate": 100, "seconds": 0.3}, {"op": "listen", "seconds": 0.1}],
    )
    js = states(rec)
    assert np.all(np.isfinite(js["position"])) and np.ptp(js["position"][:, 5]) < 1e-3
    truth = d.terminate()
    assert truth["driver"]["commands_ignored_non_finite"] == len(rec["steps"][0]["sent"])
    assert truth["driver"]["commands_accepted"] == 0


@pytest.mark.parametrize("mode", ["raw", "placeholder", "gravity-compensated"])
def test_effort_modes(master, driver, tmp_path, sim_start, mode):
    d = driver("--effort", mode)
    rec = run_plan(
        master,
        tmp_path,
        [{"op": "listen", "seconds": 0.5}, {"op": "param", "name": "torque_parameters/publish_torque_with_gravity_compensation"}],
    )
    js = states(rec)
    torques = np.array([r[1:7] for r in rec["joint_torques"]])
    gravity = tg.Arm.mico().gravity_torques(sim_start["q"])
    assert rec["steps"][1]["value"] is (mode == "gravity-compensated")
    if mode == "placeholder":
        # Old releases: effort unfilled; the torques are still on out/joint_torques.
        assert np.all(js["effort"] == 0.0)
        np.testing.assert_allclose(torques.mean(axis=0), sim_start["tau_s"], atol=0.3)
    elif mode == "gravity-compensated":
        np.testing.assert_allclose(js["effort"][:, :6].mean(axis=0), sim_start["tau_s"] - gravity, atol=0.3)
        np.testing.assert_allclose(torques.mean(axis=0), sim_start["tau_s"] - gravity, atol=0.3)
    else:
        np.testing.assert_allclose(js["effort"][:, :6].mean(axis=0), sim_start["tau_s"], atol=0.3)
    d.terminate()


def test_dropped_and_delayed_joint_states(master, driver, tmp_path):
    d = driver("--drop", "0.1", "--delay-ms", "50", "--delay-fraction", "0.1")
    rec = run_plan(master, tmp_path, [{"op": "listen", "seconds": 3.0}])
    truth = d.terminate()
    stamps = states(rec)["stamp"]
    published = [s for s in truth["trace"]["stamp"] if stamps[0] <= s <= stamps[-1]]
    missing = 1.0 - len(stamps) / len(published)
    # Dropped: ~10 % of the periods' samples never arrive (delayed ones arrive late).
    assert 0.04 < missing < 0.17, missing
    # Delayed by 50 ms = 5 periods: they arrive after newer ones, with their own stamp.
    late = int(np.sum(np.diff(stamps) < 0))
    assert late >= 5
    assert set(np.round(stamps, 6)) <= set(np.round(truth["trace"]["stamp"], 6))


def test_truth_json_written_on_sigterm(master, driver, tmp_path):
    d = driver()
    time.sleep(0.5)
    truth = d.terminate()
    assert not list(tmp_path.glob(".truth.json.*"))
    assert set(truth) >= {"object", "seed", "mass_true_kg", "control_rate_hz", "stamp_at_reset", "metrics", "trace"}
    assert (truth["object"], truth["seed"], truth["control_rate_hz"]) == (OBJECT, 0, 100)
    assert truth["mass_true_kg"] == pytest.approx(0.35)
    assert set(truth["metrics"]) >= {"success", "duration", "time_to_first_contact", "max_lift"}
    trace = truth["trace"]
    keys = {"t", "stamp", "wrench_true_hand", "contact_true", "fixture_true", "object_rise", "command_received"}
    assert set(trace) == keys
    n = len(trace["t"])
    assert n >= 40 and all(len(trace[k]) == n for k in keys)
    np.testing.assert_allclose(np.diff(trace["t"]), COMMAND_PERIOD, atol=1e-9)
    assert np.all(np.diff(trace["stamp"]) > 0)
    assert all(len(w) == 6 for w in trace["wrench_true_hand"])
    # The stamps are ROS (wall) time; sim time t = stamp - stamp_at_reset within a few periods.
    lag = np.array(trace["stamp"]) - truth["stamp_at_reset"] - np.array(trace["t"])
    assert abs(lag[0]) < 1e-6 and np.all(np.abs(lag) < 0.05)
    assert truth["metrics"]["duration"] == pytest.approx(trace["t"][-1])


def test_die_at_exits_abruptly_without_truth(master, driver, tmp_path):
    d = driver("--die-at", "0.3")
    code = d.child.wait(10.0)
    assert code == 17, d.child.output()
    assert "dying at" in d.child.output()
    assert not d.truth.exists()


def test_max_time_ends_the_run_with_the_truth(master, driver, tmp_path):
    d = driver("--max-time", "0.5")
    assert d.child.wait(10.0) == 0, d.child.output()
    truth = json.loads(d.truth.read_text())
    assert truth["trace"]["t"][-1] == pytest.approx(0.5)
