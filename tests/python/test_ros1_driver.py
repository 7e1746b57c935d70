"""The simulated kinova-ros driver through a real ROS 1 master: a ``rosmaster`` on 127.0.0.1 and
a free port for this module, the driver (``python -m tactile_grasp.ros1 sim-driver``) and a rospy
client (``ros1_client.py``) as separate processes. Under CI=true these tests run or fail; elsewhere,
without ROS 1, they skip naming scripts/install-ros1.sh.

The scenarios run once per module, three at a time, each with its own robot name (so its own
driver node and topics) under the one master; each test asserts on one scenario's recording."""

from __future__ import annotations

import fcntl
import json
import math
import signal
import socket
import struct
import urllib.parse
import xmlrpc.client
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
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
# Bounds of every wait: the driver's start-up and exit, a client's plan beyond its own durations.
STARTUP_TIMEOUT = 30.0
EXIT_TIMEOUT = 15.0
PLAN_MARGIN = 30.0
# actionlib_msgs/GoalStatus.
SUCCEEDED, ABORTED, PREEMPTED = 3, 4, 2
GRAVITY_PARAMETER = "torque_parameters/publish_torque_with_gravity_compensation"
CLOSED = FINGER_UNITS_CLOSED
REACH = 1500.0


@dataclass
class Scenario:
    """A driver (its extra arguments) and the client's plan (None: no client, the driver is
    left to end by itself)."""

    args: list[str]
    steps: list[dict] | None
    robot_name: str = ""
    # How the driver is ended after the plan: as `kill`, or as Ctrl-C.
    end_signal: int = signal.SIGTERM
    # Filled by run(): the client's recording, the driver's truth, exit code and output.
    rec: dict = field(default_factory=dict)
    truth: dict | None = None
    code: int | None = None
    output: str = ""
    truth_path: Path | None = None


def scenarios() -> dict[str, Scenario]:
    stream = lambda deg_s, rate, seconds, joint=6: {  # noqa: E731
        "op": "stream",
        "joint": joint,
        "deg_s": deg_s,
        "rate": rate,
        "seconds": seconds,
    }
    listen = lambda seconds: {"op": "listen", "seconds": seconds}  # noqa: E731
    fingers = lambda units, timeout: {"op": "fingers", "goal": [units, units, 0.0], "timeout": timeout}  # noqa: E731
    return {
        # The default robot name; SIGTERM at the end (the truth test).
        "idle": Scenario([], [listen(2.0)], robot_name="m1n6s200"),
        "velocity": Scenario(
            # Back at 200 Hz: 2 s worth of -10 deg/s, the hand 10 deg short of the start (25 deg
            # either way, a finger touches the table).
            [],
            [listen(0.2), stream(10.0, 100, 1.0), listen(0.5), stream(-10.0, 200, 1.0), listen(1.6)],
        ),
        "velocity_deg": Scenario(
            ["--no-convert-joint-velocities"], [listen(0.2), stream(10.0, 100, 1.0), listen(0.5)]
        ),
        "fingers": Scenario(
            [],
            [
                fingers(REACH, 10.0),
                listen(0.2),
                # Fully closed: the can stands between the fingers at the start pose, so they
                # stop on it and the server reports the stall (aborted, the grip kept).
                fingers(CLOSED, 15.0),
                listen(0.2),
                {
                    "op": "fingers_preempt",
                    "first": [REACH, REACH, 0.0],
                    "second": [0.0, 0.0, 0.0],
                    "after": 0.15,
                    "timeout": 10.0,
                },
            ],
        ),
        "stop": Scenario(
            [],
            [
                stream("nan", 100, 0.3),
                {"op": "service", "name": "stop"},
                stream(10.0, 100, 0.5),
                fingers(REACH, 5.0),
                {"op": "service", "name": "start"},
                stream(10.0, 100, 0.5),
                listen(0.2),
                stream(-20.0, 100, 0.5),
                {"op": "service", "name": "home_arm"},
                listen(0.1),
            ],
        ),
        "placeholder": Scenario(
            ["--effort", "placeholder"],
            [listen(0.5), {"op": "param", "name": GRAVITY_PARAMETER}],
            end_signal=signal.SIGINT,
        ),
        "gravity": Scenario(
            ["--effort", "gravity-compensated"], [listen(0.5), {"op": "param", "name": GRAVITY_PARAMETER}]
        ),
        "raw_param": Scenario([], [{"op": "param", "name": GRAVITY_PARAMETER}]),
        "faults": Scenario(["--drop", "0.1", "--delay-ms", "50", "--delay-fraction", "0.1"], [listen(3.0)]),
        "die": Scenario(["--die-at", "0.3"], None),
        "max_time": Scenario(["--max-time", "0.5"], None),
    }


def run(master: harness.RosMaster, root: Path, key: str, s: Scenario) -> Scenario:
    """Starts the driver, runs the client's plan, ends the driver (SIGTERM) and reads its truth."""
    s.robot_name = s.robot_name or f"sim_{key}"
    tmp = root / key
    tmp.mkdir()
    ready, s.truth_path = tmp / "ready", tmp / "truth.json"
    args = ["sim-driver", "--object", OBJECT, "--robot-name", s.robot_name]
    args += ["--ready-file", str(ready), "--truth", str(s.truth_path), *s.args]
    with master.spawn(args, name=f"driver-{key}") as driver:
        try:
            driver.wait_for_file(ready, STARTUP_TIMEOUT)
            if s.steps is not None:
                plan, out = tmp / "plan.json", tmp / "client.json"
                plan.write_text(json.dumps({"robot_name": s.robot_name, "steps": s.steps}))
                busy = sum(step.get("seconds", 0.0) + step.get("timeout", 0.0) for step in s.steps)
                with master.spawn([str(CLIENT), str(plan), str(out)], name=f"client-{key}", module=None) as client:
                    code = client.wait(busy + PLAN_MARGIN)
                    assert code == 0, client.output()
                s.rec = json.loads(out.read_text())
                driver.signal(s.end_signal)
            s.code = driver.wait(EXIT_TIMEOUT)
        finally:
            s.output = driver.output()
    if s.truth_path.exists():
        s.truth = json.loads(s.truth_path.read_text())
    return s


@pytest.fixture(scope="module")
def master(tmp_path_factory):
    harness.require_ros1()
    with harness.RosMaster(root=tmp_path_factory.mktemp("ros1")) as m:
        yield m


@pytest.fixture(scope="module")
def runs(master, tmp_path_factory) -> dict[str, Scenario | BaseException]:
    root = tmp_path_factory.mktemp("scenarios")
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {key: pool.submit(run, master, root, key, s) for key, s in scenarios().items()}
        done = {}
        for key, f in futures.items():
            try:
                done[key] = f.result()
            except Exception as e:  # noqa: BLE001 - reported by the test that needs it
                done[key] = e
    return done


def scenario(runs, key: str) -> Scenario:
    s = runs[key]
    if isinstance(s, BaseException):
        raise AssertionError(f"scenario {key} failed to run: {s}") from s
    return s


def ended_by_signal(s: Scenario) -> dict:
    assert s.code == 0, s.output
    assert s.truth is not None, s.output
    return s.truth


@pytest.fixture(scope="module")
def sim_start() -> dict:
    """The simulation's first sample: what every driver starts from."""
    return tg.Sim(OBJECT, 0, control_rate_hz=100).reset()


def states(rec: dict, start: float | None = None, end: float | None = None) -> dict[str, np.ndarray]:
    """The joint states received in [start, end) (receive time), as arrays."""
    rows = [r for r in rec["joint_states"] if (start is None or r[0] >= start) and (end is None or r[0] < end)]
    return {
        "recv": np.array([r[0] for r in rows]),
        "stamp": np.array([r[1] for r in rows]),
        "position": np.array([r[2] for r in rows]).reshape(len(rows), -1),
        "velocity": np.array([r[3] for r in rows]).reshape(len(rows), -1),
        "effort": np.array([r[4] for r in rows]).reshape(len(rows), -1),
    }


def at_rows(value, n: int) -> np.ndarray:
    return np.tile(np.asarray(value, dtype=float), (n, 1))


def assert_mostly_at(v: np.ndarray, expected: float) -> None:
    """At the commanded speed, but for the odd period: the client's 100 Hz and the DSP's 100 Hz
    are two clocks, and a command that arrives just after a pop leaves that period's FIFO empty
    (the arm stops for 10 ms, the command runs one period later), as on the real arm."""
    assert len(v) > 40
    assert np.median(v) == pytest.approx(expected, rel=0.01)
    assert np.mean(np.abs(v - expected) < 0.05 * abs(expected)) >= 0.9, v


def interface_addresses() -> list[str]:
    """The IPv4 address of every network interface (Linux's SIOCGIFADDR), loopback included."""
    found = []
    for _, name in socket.if_nameindex():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name[:15].encode()))
            except OSError:  # no IPv4 address on that interface
                continue
        found.append(socket.inet_ntoa(packed[20:24]))
    return found


def test_the_master_and_the_driver_listen_on_loopback_only(master, tmp_path):
    assert master.uri == f"http://127.0.0.1:{master.port}"
    assert master.env["ROS_IP"] == "127.0.0.1" and "ROS_HOSTNAME" not in master.env
    assert master.port != 11311
    assert harness.listening_addresses(master.port) == ["127.0.0.1"]
    ready = tmp_path / "ready"
    names = DriverNames("sim_loopback")
    args = ["sim-driver", "--object", OBJECT, "--robot-name", names.robot_name, "--ready-file", str(ready)]
    with master.spawn(args, name="driver-loopback") as driver:
        driver.wait_for_file(ready, STARTUP_TIMEOUT)
        ros_master = xmlrpc.client.ServerProxy(master.uri)
        code, _, node_uri = ros_master.lookupNode("/tg_test", names.driver)
        assert code == 1, node_uri
        node = urllib.parse.urlsplit(node_uri)
        assert node.hostname == "127.0.0.1"
        assert harness.listening_addresses(node.port) == ["127.0.0.1"]
        # The driver's TCPROS server (what a subscriber of out/joint_state connects to).
        code, _, (_, host, port) = xmlrpc.client.ServerProxy(node_uri).requestTopic(
            "/tg_test", names.joint_state, [["TCPROS"]]
        )
        assert code == 1 and host == "127.0.0.1"
        assert harness.listening_addresses(port) == ["127.0.0.1"]
        # The machine's other addresses do not reach them (a socket on 0.0.0.0 would answer).
        for address in interface_addresses():
            for p in (master.port, node.port, port):
                with socket.socket() as s:
                    s.settimeout(1.0)
                    refused = s.connect_ex((address, p)) != 0
                assert refused == (not address.startswith("127.")), f"{address}:{p}"


def test_joint_state_names_order_units(runs, sim_start):
    s = scenario(runs, "idle")
    rec = s.rec
    assert rec["names"] == DriverNames().joint_state_names
    js = states(rec)
    n = len(js["stamp"])
    assert n >= 100
    arm = tg.Arm.mico()
    # Positions: rad, the simulation's (the arm holds its start without commands).
    np.testing.assert_allclose(js["position"][:, :6], at_rows(sim_start["q"], n), atol=1e-3)
    assert np.all(js["position"][:, :6] >= arm.lower_limits - 1e-6)
    assert np.all(js["position"][:, :6] <= arm.upper_limits + 1e-6)
    # Fingers as units * 80/6800 deg (open: ~0), the tips 0 as the real driver.
    np.testing.assert_allclose(js["position"][:, 6:8], angle_from_closure(0.0), atol=1e-3)
    assert np.all(js["position"][:, 8:] == 0.0)
    # Velocities rad/s (at rest), none for fingers.
    assert np.all(np.abs(js["velocity"][:, :6]) < 1e-2)
    assert np.all(js["velocity"][:, 6:] == 0.0)
    # Efforts (raw): the sensed torques, N m: the simulation's at the start, its gravity load on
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
    assert not any(s.truth["trace"]["contact_true"])


def test_joint_states_at_100_hz(runs):
    js = states(scenario(runs, "idle").rec)
    for clock in ("stamp", "recv"):
        t = js[clock]
        rate = (len(t) - 1) / (t[-1] - t[0])
        assert 90.0 <= rate <= 110.0, f"{clock}: {rate:.1f} Hz"
    assert np.all(np.diff(js["stamp"]) > 0)
    assert abs(np.median(np.diff(js["stamp"])) - COMMAND_PERIOD) < 0.1 * COMMAND_PERIOD


@pytest.mark.parametrize("key", ["velocity", "velocity_deg"], ids=["rad_s", "deg_s"])
def test_velocity_streamed_at_100_hz_moves_at_the_commanded_speed(runs, key):
    s = scenario(runs, key)
    rec = s.rec
    stream = rec["steps"][1]
    first, last = stream["sent"][0], stream["sent"][-1]
    moving = states(rec, first + 0.2, last)
    expected = rad(10.0) if key == "velocity" else 10.0
    assert_mostly_at(moving["velocity"][:, 5], expected)
    assert np.all(np.abs(moving["velocity"][:, :5]) < 0.05 * expected)
    # Position in rad whatever the velocity unit: 10 deg/s for 1 s.
    before, after = states(rec, end=first), states(rec, last + 0.3, rec["steps"][2]["end"])
    turned = after["position"][0, 5] - before["position"][-1, 5]
    assert turned == pytest.approx(rad(10.0) * 1.0, rel=0.1)
    # The stream ended: the FIFO ran dry and the arm stopped.
    assert len(after["stamp"]) > 10
    assert np.all(np.abs(after["velocity"][:, 5]) < 0.02 * expected)
    truth = ended_by_signal(s)
    sent = sum(len(step.get("sent", [])) for step in rec["steps"])
    assert truth["driver"]["commands_accepted"] == sent
    assert sum(truth["trace"]["command_received"]) == sent


def test_commands_at_200_hz_fill_the_buffer_and_the_arm_moves_on(runs):
    """The README's warning: faster than 100 Hz fills the 2000-deep buffer, and the arm keeps
    moving after the publisher stops (each command is one 10 ms DSP period, never faster)."""
    s = scenario(runs, "velocity")
    rec = s.rec
    sent = rec["steps"][3]["sent"]
    first, last = sent[0], sent[-1]
    trace = ended_by_signal(s)["trace"]
    stamps, received = np.array(trace["stamp"]), np.array(trace["command_received"])
    # The commands still queued when the publisher stopped: all those it sent faster than the
    # DSP took them (about half of 200 when the client kept its 200 Hz).
    queued = int(np.sum(received[stamps > last]))
    assert queued == len(sent) - int(np.sum(received[(stamps >= first) & (stamps <= last)]))
    assert queued >= 0.3 * len(sent)
    moving_until = last + queued * COMMAND_PERIOD
    still = states(rec, last + 0.05, moving_until - 0.05)
    assert_mostly_at(still["velocity"][:, 5], rad(-10.0))
    done = states(rec, moving_until + 0.1, rec["steps"][4]["end"])
    assert len(done["stamp"]) > 10
    assert np.all(np.abs(done["velocity"][:, 5]) < 0.01)
    before = states(rec, rec["steps"][2]["start"], first)
    turned = done["position"][0, 5] - before["position"][-1, 5]
    # Every command ran for one period at the commanded speed: 2 s worth, not faster.
    assert turned == pytest.approx(rad(-10.0) * len(sent) * COMMAND_PERIOD, rel=0.1)
    assert not any(trace["fixture_true"]) and not any(trace["contact_true"])


def test_finger_action_closes_the_fingers_and_returns_a_result(runs):
    s = scenario(runs, "fingers")
    rec = s.rec
    reach, stall = rec["steps"][0], rec["steps"][2]
    assert reach["finished"] and reach["state"] == SUCCEEDED
    np.testing.assert_allclose(reach["result"][:2], REACH, atol=64.0)
    js = states(rec, reach["end"], stall["start"])
    np.testing.assert_allclose(js["position"][:, 6:8], angle_from_closure(REACH / CLOSED), atol=0.02)
    assert stall["finished"] and stall["state"] == ABORTED
    assert REACH + 100 < min(stall["result"][:2]) < CLOSED - 1000
    held = states(rec, stall["end"], rec["steps"][3]["end"])
    held_angle = np.array(stall["result"][:2]) * math.radians(80.0) / CLOSED
    np.testing.assert_allclose(held["position"][:, 6:8], at_rows(held_angle, len(held["stamp"])), atol=0.02)
    assert any(ended_by_signal(s)["trace"]["contact_true"])


def test_a_new_finger_goal_preempts_the_current_one(runs):
    step = scenario(runs, "fingers").rec["steps"][4]
    assert (step["first"], step["second"]) == (PREEMPTED, SUCCEEDED)


def test_stop_ignores_velocity_commands_until_start(runs):
    s = scenario(runs, "stop")
    rec = s.rec
    _, stop, stopped, fingers, start, started, _, _, _, _ = rec["steps"]
    assert stop["response"] == {"stop_result": "Arm stopped"}
    assert start["response"] == {"start_result": "Arm started"}
    assert fingers["state"] == ABORTED
    q_stopped = states(rec, stop["end"], start["start"])["position"][:, 5]
    assert len(q_stopped) > 50 and np.ptp(q_stopped) < 1e-3
    q_started = states(rec, started["start"], rec["steps"][6]["end"])["position"][:, 5]
    assert q_started[-1] - q_started[0] == pytest.approx(rad(10.0) * 0.5, rel=0.15)
    assert ended_by_signal(s)["driver"]["commands_ignored_stopped"] == len(stopped["sent"])


def test_home_arm_returns_to_the_start(runs, sim_start):
    rec = scenario(runs, "stop").rec
    home = rec["steps"][8]
    assert home["response"] == {"homearm_result": "KINOVA ARM HAS BEEN RETURNED HOME"}
    # +10 deg/s for 0.5 s, then -20 deg/s for 0.5 s: 5 deg short of the start.
    away = states(rec, end=home["start"])["position"][-1, 5]
    assert away == pytest.approx(sim_start["q"][5] - rad(5.0), abs=rad(1.5))
    back = states(rec, start=home["end"])["position"]
    assert len(back) > 3
    np.testing.assert_allclose(back[:, :6], at_rows(sim_start["q"], len(back)), atol=2e-3)


def test_non_finite_commands_are_ignored(runs):
    s = scenario(runs, "stop")
    nan = s.rec["steps"][0]
    js = states(s.rec, end=nan["end"] + 0.05)
    assert np.all(np.isfinite(js["position"])) and np.ptp(js["position"][:, 5]) < 1e-3
    assert ended_by_signal(s)["driver"]["commands_ignored_non_finite"] == len(nan["sent"])


@pytest.mark.parametrize("key", ["idle", "placeholder", "gravity"])
def test_effort_modes(runs, sim_start, key):
    s = scenario(runs, key)
    js = states(s.rec)
    torques = np.array([r[1:7] for r in s.rec["joint_torques"]])
    gravity = tg.Arm.mico().gravity_torques(sim_start["q"])
    if key == "placeholder":
        # Old releases: effort unfilled; the torques are still on out/joint_torques.
        assert np.all(js["effort"] == 0.0)
        np.testing.assert_allclose(torques.mean(axis=0), sim_start["tau_s"], atol=0.3)
    elif key == "gravity":
        # The URDF's gravity out: what is left is the sensors' bias, well under the raw load.
        np.testing.assert_allclose(js["effort"][:, :6].mean(axis=0), sim_start["tau_s"] - gravity, atol=0.3)
        np.testing.assert_allclose(torques.mean(axis=0), sim_start["tau_s"] - gravity, atol=0.3)
        assert abs(js["effort"][:, 1].mean()) < 2.0
    else:
        np.testing.assert_allclose(js["effort"][:, :6].mean(axis=0), sim_start["tau_s"], atol=0.3)


@pytest.mark.parametrize("key", ["raw_param", "placeholder", "gravity"])
def test_gravity_compensation_parameter(runs, key):
    value = scenario(runs, key).rec["steps"][-1]["value"]
    assert value is (key == "gravity")


def test_dropped_and_delayed_joint_states(runs):
    s = scenario(runs, "faults")
    truth = ended_by_signal(s)
    stamps = states(s.rec)["stamp"]
    published = [t for t in truth["trace"]["stamp"] if stamps[0] <= t <= stamps[-1]]
    missing = 1.0 - len(stamps) / len(published)
    # Dropped: ~10 % of the periods' samples never arrive (the delayed ones arrive late).
    assert 0.04 < missing < 0.17, missing
    # Delayed by 50 ms = 5 periods: they arrive after newer ones, with their own stamp.
    assert int(np.sum(np.diff(stamps) < 0)) >= 5
    assert set(np.round(stamps, 6)) <= set(np.round(truth["trace"]["stamp"], 6))


def test_truth_json_written_on_sigterm(runs):
    s = scenario(runs, "idle")
    truth = ended_by_signal(s)
    assert not list(s.truth_path.parent.glob(".truth.json.*"))
    assert set(truth) >= {
        "object",
        "seed",
        "mass_true_kg",
        "control_rate_hz",
        "stamp_at_reset",
        "metrics",
        "trace",
    }
    assert (truth["object"], truth["seed"], truth["control_rate_hz"]) == (OBJECT, 0, 100)
    assert truth["mass_true_kg"] == pytest.approx(0.35)
    assert truth["driver"]["exit"] == "SIGTERM"
    assert set(truth["metrics"]) >= {"success", "duration", "time_to_first_contact", "max_lift"}
    trace = truth["trace"]
    keys = {"t", "stamp", "wrench_true_hand", "contact_true", "fixture_true", "object_rise", "command_received"}
    assert set(trace) == keys
    n = len(trace["t"])
    assert n >= 200 and all(len(trace[k]) == n for k in keys)
    np.testing.assert_allclose(np.diff(trace["t"]), COMMAND_PERIOD, atol=1e-9)
    assert np.all(np.diff(trace["stamp"]) > 0)
    assert all(len(w) == 6 for w in trace["wrench_true_hand"])
    # The stamps are ROS (wall) time; sim time t = stamp - stamp_at_reset within a few periods.
    lag = np.array(trace["stamp"]) - truth["stamp_at_reset"] - np.array(trace["t"])
    assert abs(lag[0]) < 1e-6 and np.all(np.abs(lag) < 0.05)
    assert truth["metrics"]["duration"] == pytest.approx(trace["t"][-1])
    # The client's samples are the trace's periods.
    assert set(np.round(states(s.rec)["stamp"], 6)) <= set(np.round(trace["stamp"], 6))


def test_truth_json_written_on_sigint(runs):
    truth = ended_by_signal(scenario(runs, "placeholder"))
    assert truth["driver"]["exit"] == "SIGINT"
    assert len(truth["trace"]["t"]) >= 50


def test_die_at_exits_abruptly_without_truth(runs):
    s = scenario(runs, "die")
    assert s.code == 17, s.output
    assert "dying at t = 0.30 s" in s.output
    assert s.truth is None


def test_max_time_ends_the_run_with_the_truth(runs):
    s = scenario(runs, "max_time")
    assert s.code == 0, s.output
    assert s.truth["trace"]["t"][-1] == pytest.approx(0.5)
    assert s.truth["driver"]["exit"] == "--max-time 0.5 s"
