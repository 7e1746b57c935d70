"""The live node through a real ROS 1 master: ``rosmaster``, the simulated kinova-ros driver, the
live node and a probe node (``ros1_probe.py``: receive timestamps of what the node sends, and
its ``~stop``) as separate processes on 127.0.0.1 (tactile_grasp.ros1.harness).

- the demo's can grasped through ROS: a tactile success graded against the driver's truth, the
  settled true force within ±10 % of the same grasp played in-process;
- the velocity stream never faster than 100 Hz (receive timestamps);
- the driver killed mid-approach: a zero velocity within 20 ms of the watchdog's deadline, the
  fault in the recording;
- 10 % of the joint states dropped (a safe stop or a grasp) or delayed (a grasp), at the rate;
- placeholder efforts refused before any motion, naming the topic and the parameter; the
  torques of ``out/joint_torques`` used instead with ``--effort joint_torques``;
  gravity-compensated torques refused by the driver's parameter, a slow status interval by the
  parameter and by the joint states' timing; velocities in deg/s (``convert_joint_velocities``
  false) converted;
- SIGTERM and SIGINT mid-run, the ``~stop`` topic and service: zero velocity at once, the
  recording finished and readable, the summary written.

Every episode starts the driver and the node with the commands of docs/REAL_ARM.md ("Run it
live"), plus the test's options.

Under ``CI=true`` these tests run or fail; elsewhere, without ROS 1, they skip saying what to
install (``scripts/install-ros1.sh``). Every wait is bounded; the harness kills every process.
"""

from __future__ import annotations

import json
import signal
import statistics
import time
import xmlrpc.client
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tactile_grasp as tg
from conftest import documented as documented_command
from ros_fixtures import GRASP_TIMEOUT, STARTUP_TIMEOUT, Trained, mico_model, started
from tactile_grasp.ros1 import live
from tactile_grasp.ros1.harness import Child, RosMaster, require_ros1

#: The demo's scene (crates/app/src/demo.rs, DEMO_OBJECT) and seed.
OBJECT = "soda_can_backstop"
SEED = 0
PERIOD = 0.01
PROBE = Path(__file__).with_name("ros1_probe.py")
#: How long the driver runs on after the node's exit in a graded episode: the arm holds the can
#: at zero velocity with the fingers closed, as a real arm does, and the truth's success (the
#: can 5 cm up for 2 s) sees the end of a hold that began during the lift (as scripts/ros1_scenes.py).
HOLD_AFTER_EXIT = 2.5


@pytest.fixture(scope="module")
def master() -> Iterator[RosMaster]:
    yield from started(require_ros1, RosMaster)


#: The model the node runs (ros_fixtures.mico_model).
Setup = Trained


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> Setup:
    return mico_model(tmp_path_factory.mktemp("live-setup"))


@dataclass
class Episode:
    """One driver + node + probe run under the module's master."""

    name: str
    folder: Path
    driver: Child
    probe: Child
    node: Child | None = None
    code: int | None = None
    records: list[dict[str, Any]] = field(default_factory=list)

    @property
    def out(self) -> Path:
        return self.folder / "out"

    def summary(self) -> dict[str, Any]:
        return json.loads((self.out / "summary.json").read_text())

    def truth(self) -> dict[str, Any]:
        return json.loads((self.folder / "truth.json").read_text())

    def probe_records(self) -> list[dict[str, Any]]:
        path = self.folder / "probe.jsonl"
        if not path.exists():
            return []
        lines = path.read_text().splitlines()
        # The last line may be half-written while the probe runs.
        return [json.loads(line) for line in lines if line.endswith("}")]

    def velocities(self) -> list[tuple[float, list[float]]]:
        return [(r["t"], r["v"]) for r in self.probe_records() if r["topic"] == "velocity"]

    def moving_since(self) -> float | None:
        return next((t for t, v in self.velocities() if any(v)), None)

    def output(self) -> str:
        return "\n".join(c.output() for c in (self.driver, self.node, self.probe) if c is not None)


def documented(marker: str, **placeholders: Any) -> list[str]:
    """The ROS 1 command of docs/REAL_ARM.md after ``<!-- marker -->`` (conftest.documented)."""
    return documented_command(marker, "tactile_grasp.ros1", **placeholders)


def start(
    master: RosMaster,
    setup: Setup,
    tmp_path: Path,
    name: str,
    *,
    driver_args: Sequence[str] = (),
    node_args: Sequence[str] = (),
    probe_args: Sequence[str] = (),
    parameters: Mapping[str, Any] | None = None,
) -> Episode:
    """Start the driver (robot name ``name``), wait until it is up, set ``parameters`` on the
    parameter server (over what the driver set), then start the probe and the node (node name
    ``/live_<name>``)."""
    folder = tmp_path / name
    folder.mkdir()
    driver = master.spawn(
        [
            *documented("ros1-sim-driver", object=OBJECT),
            "--seed",
            str(SEED),
            "--robot-name",
            name,
            "--truth",
            str(folder / "truth.json"),
            "--ready-file",
            str(folder / "driver.ready"),
            *driver_args,
        ],
        name=f"{name}-driver",
    )
    node_name = f"/live_{name}"
    probe = master.spawn(
        [str(PROBE), "--robot-name", name, "--node", node_name, "--out", str(folder / "probe.jsonl"), *probe_args],
        name=f"{name}-probe",
        module=None,
    )
    episode = Episode(name, folder, driver, probe)
    driver.wait_for_file(folder / "driver.ready", timeout=STARTUP_TIMEOUT)
    for key, value in (parameters or {}).items():
        xmlrpc.client.ServerProxy(master.uri).setParam("/test_ros1_live", key, value)
    def probe_ready() -> bool:
        return any(r["topic"] == "ready" for r in episode.probe_records())

    probe.wait_for(probe_ready, "probe ready", STARTUP_TIMEOUT)
    episode.node = master.spawn(
        [
            *documented("ros1-live-node", model=setup.model, out=episode.out),
            "--robot-name",
            name,
            f"__name:={node_name[1:]}",
            *node_args,
        ],
        name=f"{name}-node",
    )
    return episode


def finish(episode: Episode, timeout: float, hold: float = 0.0) -> Episode:
    """Wait for the node's exit, let the driver run ``hold`` s more, then end it (it writes
    truth.json) and the probe."""
    assert episode.node is not None
    episode.code = episode.node.wait(timeout)
    time.sleep(hold)
    for child in (episode.driver, episode.probe):
        child.signal(signal.SIGTERM)
        child.wait(10.0)
    return episode


def run(
    master: RosMaster,
    setup: Setup,
    tmp_path: Path,
    name: str,
    timeout: float = GRASP_TIMEOUT,
    hold: float = 0.0,
    **kwargs: Any,
) -> Episode:
    episode = start(master, setup, tmp_path, name, **kwargs)
    try:
        return finish(episode, timeout, hold)
    finally:
        for child in (episode.node, episode.probe, episode.driver):
            if child is not None:
                child.kill()


def zero_after(episode: Episode, t: float) -> float:
    """Receive time of the first all-zero velocity after ``t``; every later one is zero too."""
    after = [(ts, v) for ts, v in episode.velocities() if ts > t]
    first = next((i for i, (_, v) in enumerate(after) if not any(v)), None)
    assert first is not None, f"no zero velocity after t={t}\n{episode.output()}"
    assert all(not any(v) for _, v in after[first:]), "a non-zero velocity after the zero"
    return after[first][0]


def intervals(episode: Episode) -> list[float]:
    times = [t for t, _ in episode.velocities()]
    return [b - a for a, b in zip(times, times[1:])]


def assert_rate(episode: Episode, at_least: int = 100) -> None:
    """Never faster than 100 Hz: the node's own tick times (its recording's ``/loop/timing``)
    never within 5 ms; at the receiver, 10 ms in the median, no run of commands that comes
    faster (any 10 intervals span 80 ms or more), and intervals under 5 ms only where the
    receiver itself fell behind and read two at once (at most 2 %, or 2). ``at_least``: the
    intervals the run must have (a run that faulted early has few).

    A receiver's own delays compress the interval after them: a probe held off the CPU for a few
    milliseconds reads the next two commands back to back. What would fill the driver's buffer,
    commands faster than it plays them, shows as a short window of many intervals."""
    timing = tg.read_recording(episode.out / "run.mcap", topics=["/loop/timing"])["/loop/timing"]
    periods = timing["period"][~np.isnan(timing["period"])]
    gaps = intervals(episode)
    assert len(periods) >= at_least and len(gaps) >= at_least, episode.output()
    assert periods.min() > 0.005, periods.min()
    assert abs(statistics.median(gaps) - PERIOD) < 0.001
    windows = [sum(gaps[i : i + 10]) for i in range(len(gaps) - 9)]
    assert min(windows, default=0.1) >= 0.080, f"10 intervals in {min(windows) * 1e3:.1f} ms"
    short = sum(g < 0.005 for g in gaps)
    assert short <= max(2, len(gaps) // 50), f"{short} of {len(gaps)} intervals under 5 ms"


# -- the grasp ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def grasp(master: RosMaster, setup: Setup, tmp_path_factory: pytest.TempPathFactory) -> Episode:
    return run(master, setup, tmp_path_factory.mktemp("grasp"), "grasp", hold=HOLD_AFTER_EXIT)


def test_the_demos_can_is_grasped_through_ros(grasp: Episode, setup: Setup) -> None:
    assert grasp.code == live.EXIT_FINAL, grasp.output()
    summary = grasp.summary()
    assert summary["fault"] is None and summary["node"]["end"] == "final"
    outcome = tg.grade_live(grasp.truth(), summary, grasp.out / "run.mcap")
    assert outcome["tactile_success"], outcome
    assert not outcome["false_contact"] and not outcome["closing_on_air"]
    # The driver saw the can lifted: the truth's own record of it.
    assert max(grasp.truth()["trace"]["object_rise"]) > 0.03

    ctrl = tg.TactileController(setup.bias, live.resolve_params("default", "regulated"), rate_hz=100.0)
    in_process = tg.Sim(OBJECT, seed=SEED, control_rate_hz=100).run_grasp(ctrl)["outcome"]
    assert in_process["tactile_success"]
    f_live, f_sim = outcome["window_true"][2], in_process["window_true"][2]
    assert abs(f_live - f_sim) <= 0.1 * abs(f_sim), (f_live, f_sim)


def test_the_velocity_is_streamed_at_100_hz_never_faster(grasp: Episode) -> None:
    assert_rate(grasp)
    loop = grasp.summary()["loop"]
    assert loop["rate_hz"] == 100.0
    assert abs(loop["period_ms"]["p50"] - 10.0) < 1.0
    # Ticks skipped for lateness are counted, and rare.
    node = grasp.summary()["node"]
    assert node["skipped_late"] < 0.05 * node["ticks"]


def test_the_run_is_recorded_with_the_drivers_wrench(grasp: Episode) -> None:
    rec = tg.read_recording(grasp.out / "run.mcap")
    assert {"/joint_states", "/wrench/estimated", "/wrench/driver", "/events"} <= set(rec)
    assert "grasped" in list(rec["/events"]["kind"])
    assert len(rec["/wrench/driver"]["t"]) > 100
    grasp_keys = grasp.summary()["grasp"]
    assert grasp_keys["mass_estimate_kg"] is not None


# -- the driver vanishing, bad joint states -------------------------------------------------------


def test_a_killed_driver_gets_a_zero_within_20_ms_of_the_watchdog(
    master: RosMaster, setup: Setup, tmp_path: Path
) -> None:
    episode = run(master, setup, tmp_path, "die", driver_args=["--die-at", "3.0"], probe_args=["--joint-states"])
    assert episode.code == live.EXIT_FAULT, episode.output()
    records = episode.probe_records()
    last_state = max(r["t"] for r in records if r["topic"] == "joint_state")
    moving = episode.moving_since()
    assert moving is not None and moving < last_state, "the arm was not moving when the driver died"
    # Moving until the driver died...
    assert all(any(v) for t, v in episode.velocities() if moving <= t <= last_state)
    # ...then the watchdog's deadline (two periods of silence) and a zero within 20 ms of it.
    deadline = last_state + 2 * PERIOD
    assert zero_after(episode, last_state) - deadline <= 0.020
    summary = episode.summary()
    assert summary["fault"] is not None
    events = tg.read_recording(episode.out / "run.mcap", topics=["/events"])["/events"]
    assert "fault" in list(events["kind"])


@pytest.mark.parametrize(
    "fault",
    [["--drop", "0.1"], ["--delay-ms", "5", "--delay-fraction", "0.1"]],
    ids=["dropped", "delayed"],
)
def test_dropped_or_delayed_joint_states_grasp_or_stop_safely(
    master: RosMaster, setup: Setup, tmp_path: Path, fault: list[str]
) -> None:
    name = fault[0].strip("-").replace("-", "_")
    episode = run(master, setup, tmp_path, name, hold=HOLD_AFTER_EXIT, driver_args=fault)
    summary = episode.summary()
    assert episode.code in (live.EXIT_FINAL, live.EXIT_FAULT), episode.output()
    if episode.code == live.EXIT_FAULT:
        # One dropped joint state is already two periods without a fresh one, and the machine's
        # own jitter on top passes the watchdog's deadline: the fault, then zeros only. It can
        # come at any tick after the first sample's two periods, so the rate is checked over
        # however many ticks there were.
        assert summary["fault"] is not None
        moved = [t for t, v in episode.velocities() if any(v)]
        zero_after(episode, max(moved) if moved else 0.0)
        assert_rate(episode, at_least=1)
    else:
        assert tg.grade_live(episode.truth(), summary, episode.out / "run.mcap")["tactile_success"]
        assert_rate(episode)
    assert abs(summary["loop"]["period_ms"]["p50"] - 10.0) < 1.0
    assert summary["input"]["accepted"] > 0


# -- refusals before the arm moves ----------------------------------------------------------------


def test_placeholder_efforts_are_refused_before_any_motion(
    master: RosMaster, setup: Setup, tmp_path: Path
) -> None:
    episode = run(master, setup, tmp_path, "placeholder", timeout=30.0, driver_args=["--effort", "placeholder"])
    assert episode.code == live.EXIT_FAULT, episode.output()
    stderr = episode.node.stderr_path.read_text() if episode.node else ""
    assert "/placeholder_driver/out/joint_state" in stderr
    assert "publish_torque_with_gravity_compensation" in stderr and "--effort joint_torques" in stderr
    assert episode.summary()["node"]["nonzero_commands"] == 0
    assert episode.velocities() and not any(any(v) for _, v in episode.velocities())


def test_placeholder_efforts_with_the_torques_topic_move(master: RosMaster, setup: Setup, tmp_path: Path) -> None:
    episode = run(
        master,
        setup,
        tmp_path,
        "torques",
        driver_args=["--effort", "placeholder"],
        node_args=["--effort", "joint_torques", "--max-time", "2.5"],
    )
    assert episode.code == live.EXIT_STOPPED, episode.output()
    summary = episode.summary()
    assert summary["fault"] is None and summary["node"]["nonzero_commands"] > 0
    assert summary["node"]["joint_states_without_torques"] < 10


def test_velocities_in_degrees_are_converted(master: RosMaster, setup: Setup, tmp_path: Path) -> None:
    # convert_joint_velocities false: the driver publishes deg/s, the node converts them.
    episode = run(
        master,
        setup,
        tmp_path,
        "degrees",
        driver_args=["--no-convert-joint-velocities"],
        node_args=["--max-time", "3.0"],
    )
    assert episode.code == live.EXIT_STOPPED, episode.output()
    states = tg.read_recording(episode.out / "run.mcap", topics=["/joint_states"])["/joint_states"]
    t = states["t"]
    ratios = []
    for j in range(6):
        q, qd = states[f"joints[{j}].position"], states[f"joints[{j}].velocity"]
        moving = np.abs(qd[1:]) > 1e-3
        if moving.sum() > 20:
            ratios.append(np.median(qd[1:][moving] / (np.diff(q)[moving] / np.diff(t)[moving])))
    # The recorded velocities are rad/s: the rate of the recorded angles, not 57 times it.
    assert ratios and all(0.7 < r < 1.4 for r in ratios), ratios


def test_a_slow_status_interval_is_refused(master: RosMaster, setup: Setup, tmp_path: Path) -> None:
    # kinova-ros's default: joint states every 0.1 s (the launch file's feedback_publish_rate).
    parameters = {"/slow_driver/status_interval_seconds": 0.1}
    episode = run(master, setup, tmp_path, "slow", timeout=30.0, parameters=parameters)
    assert episode.code == live.EXIT_REFUSED, episode.output()
    detail = episode.summary()["node"]["end_detail"]
    assert "/slow_driver/status_interval_seconds" in detail and "0.1 s" in detail
    assert episode.summary()["node"]["commands"] == 0


def test_joint_states_timed_too_slow_are_refused(master: RosMaster, setup: Setup, tmp_path: Path) -> None:
    # 80 % dropped: a median interval of 30 ms or more, whatever the parameter says.
    episode = run(master, setup, tmp_path, "sparse", timeout=30.0, driver_args=["--drop", "0.8"])
    assert episode.code == live.EXIT_REFUSED, episode.output()
    detail = episode.summary()["node"]["end_detail"]
    assert "joint states arrive every" in detail and "/sparse_driver/status_interval_seconds" in detail
    assert episode.summary()["node"]["commands"] == 0


def test_gravity_compensated_torques_are_refused(master: RosMaster, setup: Setup, tmp_path: Path) -> None:
    gravity = ["--effort", "gravity-compensated"]
    episode = run(master, setup, tmp_path, "gravity", timeout=30.0, driver_args=gravity)
    assert episode.code == live.EXIT_REFUSED, episode.output()
    summary = episode.summary()
    assert "torque_parameters/publish_torque_with_gravity_compensation" in summary["node"]["end_detail"]
    assert summary["node"]["commands"] == 0


# -- stops from outside ---------------------------------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_run_zeroes_the_velocity_and_finishes_the_recording(
    master: RosMaster, setup: Setup, tmp_path: Path, sig: signal.Signals
) -> None:
    name = sig.name.lower()
    episode = start(master, setup, tmp_path, name)
    try:
        assert episode.node is not None
        episode.node.wait_for(lambda: episode.moving_since(), "a non-zero velocity", STARTUP_TIMEOUT)
        # rospy.get_time() is the wall clock (no simulated time): the probe's clock.
        sent = time.time()
        episode.node.signal(sig)
        finish(episode, 20.0)
    finally:
        for child in (episode.node, episode.probe, episode.driver):
            if child is not None:
                child.kill()
    expected = {signal.SIGTERM: live.EXIT_SIGTERM, signal.SIGINT: live.EXIT_SIGINT}[sig]
    assert episode.code == expected, episode.output()
    # The zero follows within a few periods of the signal.
    assert zero_after(episode, sent) - sent < 0.05
    summary = episode.summary()
    assert summary["node"]["end"] == "signal" and summary["stopped"] is not None
    info = tg.recording_info(episode.out / "run.mcap")
    assert info["truncated"] is None
    events = tg.read_recording(episode.out / "run.mcap", topics=["/events"])["/events"]
    assert any(d.startswith("stopped: signal: ") for d in events["detail"]), events


@pytest.mark.parametrize("by", ["topic", "service"])
def test_the_stop_topic_and_service_stop_the_arm(master: RosMaster, setup: Setup, tmp_path: Path, by: str) -> None:
    stop_args = ["--stop-after", "1.0", "--stop-by", by]
    episode = run(master, setup, tmp_path, f"stop_{by}", timeout=30.0, probe_args=stop_args)
    assert episode.code == live.EXIT_STOPPED, episode.output()
    stop = next(r for r in episode.probe_records() if r["topic"] == "stop")
    assert zero_after(episode, stop["t"]) - stop["t"] < 0.05
    summary = episode.summary()
    assert summary["node"]["end"] == "stop" and by in summary["node"]["end_detail"]
