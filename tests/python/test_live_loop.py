"""tactile_grasp.LiveLoop driven in-process, as the ROS node drives it, without ROS: the
simulation's observation offered as joint states at 100 Hz, one tick per period, the command
stepped into the simulation; and the rules that make a live loop fail safe, each on its own.
grade_live grades the in-process grasp from a truth built the way the simulated driver writes
truth.json."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tactile_grasp as tg

RATE = 100.0
PERIOD = 1.0 / RATE
#: ROS time of the simulation's reset: the stamps are large, as a real clock's are.
RESET = 1_767_000_000.0
CLOSED = math.radians(80.0)
FINGERS = ["m1n6s200_joint_finger_1", "m1n6s200_joint_finger_2"]


@pytest.fixture(scope="module")
def model() -> tg.BiasModel:
    """A residual model trained on 20 s of simulated free motion (about 3 s)."""
    data = tg.Sim.collect_free_motion(20.0, seed=0)
    return tg.BiasModel.train("residual-mlp", data["q"], data["qd"], data["tau"], t=data["t"])


def controller(model: tg.BiasModel) -> tg.TactileController:
    return tg.TactileController(model, "default", rate_hz=RATE)


def message(obs: dict[str, Any], arm: tg.Arm) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """The observation as kinova-ros publishes a joint state: the arm's joints, then the
    fingers' (their closure as an angle)."""
    names = list(arm.joint_names) + FINGERS
    fingers = np.asarray(obs["finger_closure"]) * CLOSED
    position = np.concatenate([obs["q"], fingers])
    velocity = np.concatenate([obs["qd"], [0.0, 0.0]])
    effort = np.concatenate([obs["tau_s"], [0.0, 0.0]])
    return names, position, velocity, effort


def live_grasp(
    model: tg.BiasModel, sim: tg.Sim, tmp_path: Path, max_time: float = 30.0
) -> tuple[tg.LiveLoop, dict[str, Any], list[float]]:
    """Plays a grasp: the node's loop, 1 ms of transport delay, the command 2 ms after the
    tick; and builds the truth as the simulated driver does. Returns the loop, the truth and
    the wall time of each offer + tick."""
    ctrl = controller(model)
    arm = ctrl.arm
    limits = np.asarray(arm.velocity_limits)
    loop = tg.LiveLoop(ctrl, finger_joints=FINGERS, record=tmp_path / "run.mcap", run_info={"object": "soda_can"})
    assert loop.controller is ctrl and loop.period == pytest.approx(PERIOD)
    obs = sim.observation
    trace: dict[str, list[Any]] = {k: [] for k in ("t", "stamp", "wrench_true_hand", "contact_true", "fixture_true", "object_rise")}
    z0 = sim.ground_truth["object_pose"][2, 3]
    costs = []
    while sim.time < max_time and not sim.metrics["success"]:
        stamp = RESET + sim.time
        truth = sim.ground_truth
        trace["t"].append(sim.time)
        trace["stamp"].append(stamp)
        trace["wrench_true_hand"].append(list(truth["contact_wrench_hand"]))
        trace["contact_true"].append(truth["contacts"]["robot_object"])
        trace["fixture_true"].append(truth["contacts"]["robot_fixture"])
        trace["object_rise"].append(truth["object_pose"][2, 3] - z0)
        names, position, velocity, effort = message(obs, arm)
        start = time.perf_counter()
        assert loop.offer_joint_state(stamp, names, position, velocity, effort, arrival=stamp + 0.001) is None
        velocity_cmd, finger = loop.tick(stamp + 0.002)
        costs.append(time.perf_counter() - start)
        loop.mark_sent(stamp + 0.003)
        assert velocity_cmd.shape == (6,) and np.all(np.isfinite(velocity_cmd)) and math.isfinite(finger)
        assert np.all(np.abs(velocity_cmd) <= limits * (1 + 1e-12))
        assert loop.fault is None, loop.fault
        obs = sim.step(velocity_cmd, finger)
    truth_json = {
        "object": "soda_can",
        "seed": sim.seed,
        "mass_true_kg": 0.35,
        "control_rate_hz": 100,
        "stamp_at_reset": RESET,
        "metrics": sim.metrics,
        "trace": trace,
    }
    return loop, truth_json, costs


def test_the_live_loop_grasps_the_can_as_run_grasp_does(model: tg.BiasModel, tmp_path: Path) -> None:
    reference = tg.Sim("soda_can", control_rate_hz=100).run_grasp(controller(model), seed=0, max_time=30.0)
    assert reference["success"] and reference["outcome"]["tactile_success"]

    sim = tg.Sim("soda_can", seed=0, control_rate_hz=100)
    loop, truth, costs = live_grasp(model, sim, tmp_path)
    assert sim.metrics["success"], (loop.status, sim.metrics)
    events = [kind for _, kind, _ in loop.take_events()]
    assert events[:3] == ["contact", "closing", "grasped"] and "lifting" in events, events
    summary = loop.finish()
    assert loop.finish() == summary  # idempotent
    grasp = summary["grasp"]
    assert grasp["object"] == "soda_can" and grasp["success"] is None and grasp["mass_estimate_kg"] is not None
    # The live loop checks the efforts over its first 0.5 s before it moves: its contact comes
    # that much later in its own time (the first stamp is the reset's).
    assert summary["clock"]["t0_stamp"] == RESET
    assert grasp["contact_time_s"] == pytest.approx(reference["outcome"]["detected_contact_time_s"] + 0.5, abs=0.1)
    assert summary["input"] == {"accepted": len(truth["trace"]["t"]), "duplicate": 0, "out_of_order": 0, "stale": 0}
    assert summary["loop"]["latency_ms"]["p50"] == pytest.approx(3.0, abs=0.01)
    assert summary["fault"] is None and summary["stopped"] is None

    outcome = tg.grade_live(truth, summary, tmp_path / "run.mcap")
    assert outcome["success"] and outcome["tactile_success"], outcome
    assert not outcome["false_contact"] and not outcome["unfelt_contact"] and not outcome["closing_on_air"]
    # The settled force of the live run within 10 % of the in-process run's.
    live_fz = outcome["window_estimated"][2]
    assert live_fz == pytest.approx(reference["outcome"]["window_estimated"][2], rel=0.10)
    assert outcome["window_true"][2] == pytest.approx(reference["outcome"]["window_true"][2], rel=0.10)

    rec = tg.read_recording(tmp_path / "run.mcap")
    assert {"/wrench/estimated", "/wrench/filtered", "/loop/timing", "/controller", "/events"} <= set(rec)
    assert len(rec["/loop/timing"]["t"]) == summary["loop"]["ticks"]
    # A 6-joint offer + tick from Python costs well under a millisecond.
    assert float(np.median(costs)) < 1e-3, np.median(costs)


def start(model: tg.BiasModel, **kwargs: Any) -> tuple[tg.LiveLoop, tg.Sim, tg.Arm]:
    ctrl = controller(model)
    return tg.LiveLoop(ctrl, finger_joints=FINGERS, **kwargs), tg.Sim("soda_can", seed=0, control_rate_hz=100), ctrl.arm


def test_stale_duplicate_and_out_of_order_stamps_are_ignored_and_counted(model: tg.BiasModel) -> None:
    loop, sim, arm = start(model)
    names, q, qd, tau = message(sim.observation, arm)
    assert loop.offer_joint_state(RESET, names, q, qd, tau, arrival=RESET) is None
    moved = q.copy()
    moved[0] += 0.1
    assert loop.offer_joint_state(RESET, names, moved, qd, tau, arrival=RESET + 0.001) == "duplicate"
    assert loop.offer_joint_state(RESET - 0.01, names, moved, qd, tau, arrival=RESET + 0.002) == "out_of_order"
    # Arrived 25 ms after its stamp, beyond the 2-period deadline.
    assert loop.offer_joint_state(RESET + 0.01, names, moved, qd, tau, arrival=RESET + 0.035) == "stale"
    assert loop.summary()["input"] == {"accepted": 1, "duplicate": 1, "out_of_order": 1, "stale": 1}
    assert loop.fault is None and loop.status == "checking"


def test_a_nan_position_raises_and_latches_a_fault_with_a_zero_command(model: tg.BiasModel) -> None:
    loop, sim, arm = start(model, effort_check_time=0.0)
    names, q, qd, tau = message(sim.observation, arm)
    loop.offer_joint_state(RESET, names, q, qd, tau, arrival=RESET)
    v, _ = loop.tick(RESET + 0.001)
    assert np.any(v != 0.0) and loop.status == "approaching"
    bad = q.copy()
    bad[2] = math.nan
    with pytest.raises(tg.LiveInputError, match="position of joint m1n6s200_joint_3") as e:
        loop.offer_joint_state(RESET + 0.01, names, bad, qd, tau, arrival=RESET + 0.01)
    assert isinstance(e.value, tg.TactileGraspError) and isinstance(e.value, ValueError)
    assert loop.status == "fault" and loop.done and "m1n6s200_joint_3" in (loop.fault or "")
    # Zero from then on, whatever arrives.
    for k in range(2, 6):
        loop.offer_joint_state(RESET + k * 0.01, names, q, qd, tau, arrival=RESET + k * 0.01)
        v, _ = loop.tick(RESET + k * 0.01 + 0.001)
        assert np.all(v == 0.0)
    assert [kind for _, kind, _ in loop.take_events()] == ["fault"]
    # A missing joint and mismatched lengths are refused the same way.
    other, sim, arm = start(model)
    with pytest.raises(tg.LiveInputError, match="joint m1n6s200_joint_6 is missing"):
        other.offer_joint_state(RESET, names[:5] + FINGERS, np.delete(q, 5), np.delete(qd, 5), np.delete(tau, 5), arrival=RESET)
    third, sim, arm = start(model)
    with pytest.raises(tg.LiveInputError, match="effort has 6 values for 8 names"):
        third.offer_joint_state(RESET, names, q, qd, tau[:6], arrival=RESET)
    assert third.fault is not None
    fourth, sim, arm = start(model)
    with pytest.raises(tg.LiveInputError, match="name must be a sequence of str"):
        fourth.offer_joint_state(RESET, list(range(8)), q, qd, tau, arrival=RESET)
    with pytest.raises(tg.LiveInputError, match="effort must be a sequence of numbers"):
        start(model)[0].offer_joint_state(RESET, names, q, qd, ["x"] * 8, arrival=RESET)
    assert fourth.fault is not None and fourth.status == "fault"


def test_the_watchdog_zeroes_the_first_tick_past_its_deadline(model: tg.BiasModel) -> None:
    loop, sim, arm = start(model, effort_check_time=0.0)
    obs = sim.observation
    for k in range(20):
        stamp = RESET + k * PERIOD
        names, q, qd, tau = message(obs, arm)
        loop.offer_joint_state(stamp, names, q, qd, tau, arrival=stamp + 0.001)
        v, f = loop.tick(stamp + 0.002)
        obs = sim.step(v, f)
    assert np.any(v != 0.0)
    # The samples stop; the ticks go on every 10 ms. The last sample arrived at
    # last_arrival; the first tick more than 20 ms later must send zero.
    last_arrival = RESET + 19 * PERIOD + 0.001
    first_zero = None
    for k in range(1, 6):
        now = RESET + 19 * PERIOD + 0.002 + k * PERIOD
        v, _ = loop.tick(now)
        if first_zero is None and np.all(v == 0.0):
            first_zero = now
        past_deadline = now - last_arrival > 2 * PERIOD + 1e-6
        assert np.all(v == 0.0) == past_deadline, (k, v)
    assert first_zero is not None and loop.status == "fault" and (loop.fault or "").startswith("watchdog")


def test_an_all_zero_effort_is_refused_before_any_motion_with_the_hint(model: tg.BiasModel) -> None:
    hint = "set torque_parameters/publish_torque_with_gravity_compensation or use out/joint_torques"
    loop, sim, arm = start(model, effort_hint=hint)
    obs = sim.observation
    statuses = set()
    for k in range(80):
        stamp = RESET + k * PERIOD
        names, q, qd, _ = message(obs, arm)
        loop.offer_joint_state(stamp, names, q, qd, np.zeros(8), arrival=stamp)
        v, f = loop.tick(stamp + 0.001)
        assert np.all(v == 0.0), (k, loop.status)
        statuses.add(loop.status)
        obs = sim.step(v, f)
    assert statuses == {"checking", "fault"}
    fault = loop.fault or ""
    assert fault.startswith("effort of joint m1n6s200_joint_1 constant at 0 N m over 0.5 s: ") and fault.endswith(hint), fault


def test_stop_is_latched_and_reported(model: tg.BiasModel) -> None:
    loop, sim, arm = start(model, effort_check_time=0.0)
    names, q, qd, tau = message(sim.observation, arm)
    loop.offer_joint_state(RESET, names, q, qd, tau, arrival=RESET)
    assert np.any(loop.tick(RESET + 0.001)[0] != 0.0)
    loop.stop("SIGTERM")
    loop.offer_joint_state(RESET + 0.01, names, q, qd, tau, arrival=RESET + 0.01)
    assert np.all(loop.tick(RESET + 0.011)[0] == 0.0)
    assert loop.status == "stopped" and loop.done and loop.fault is None
    assert ("stopped", "SIGTERM") in [(kind, detail) for _, kind, detail in loop.take_events()]
    assert loop.finish()["stopped"] == "SIGTERM"
