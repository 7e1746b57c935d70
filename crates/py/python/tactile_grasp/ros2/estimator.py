"""The estimator node: the calibrated hand wrench, its σ, the external joint torques and the
contact events of a torque-sensing arm, live.

``python -m tactile_grasp.ros2 estimator --ros-args -p model:=MODEL`` is an rclpy node,
``tactile_grasp_estimator``, around one native :class:`tactile_grasp.LiveEstimator`: the same
bias model, estimator and contact test as ``tactile_grasp.estimate`` (``tactile-grasp
estimate``), so on the same joint states it publishes the offline rows.

The arm is the one the model file stores (the Mico for a model fitted to it, a URDF's chain for
one trained with ``--urdf``), any number of joints.

- in: ``joint_state_topic`` (``sensor_msgs/msg/JointState``: rad, rad/s, effort = measured joint
  torques N m, matched by name to the model's URDF joints), with the sensor-data QoS (best effort,
  volatile; a reliable publisher matches it) and a history of :data:`JOINT_STATE_DEPTH`
  messages: every sample counts for the estimate (its filter and the tare), so a pause of the
  executor up to 0.1 s at 1 kHz drops none (rclpy's sensor-data profile keeps 5);
- out, one of each per accepted joint state, stamped with its stamp, after ros2_control's
  ``force_torque_sensor_broadcaster``: ``~/wrench`` (``geometry_msgs/msg/WrenchStamped``,
  ``frame_id`` the hand link: tared and low-passed, before the contact threshold), ``~/wrench_base``
  (the same solve in the base link's axes, not low-passed), ``~/wrench_sigma`` (the hand
  wrench's standard deviation from the bias model's uncertainty, hand link), ``~/external_torque``
  (``sensor_msgs/msg/JointState``: the per-joint interaction torque in ``effort``, N m, by joint
  name) and ``~/events`` (``std_msgs/msg/String``, JSON ``{"t", "kind", "stamp"}``: ``contact``,
  ``released``).

Parameters (ROS 2 parameters, read at start): ``model`` (a trained bias model, required),
``urdf``, ``base_link``, ``tip_link`` (all three or none: the arm, for a model that stores none;
one that stores another is refused, the robot mismatch naming both),
``params`` (a bundled set name or a TOML file), ``tare_time`` (s; negative: the set's),
``joint_state_topic`` (default ``/joint_states``), ``rate_hz`` (the joint states' nominal rate,
default 1000), ``summary`` (a JSON file written at exit: counts, the arrival-to-publication
latency and the scheduler; empty: none), ``thread_priority`` (``SCHED_FIFO`` priority of the
node's threads, 50; 0: the normal scheduler; see :mod:`tactile_grasp._realtime`).

A message the arm's rules reject (a missing joint, a non-finite or out-of-range value) is logged
and counted; it changes nothing. Exit: 0 after SIGINT or SIGTERM, 2 when refused at start.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_grasp._realtime import DEFAULT_PRIORITY, configure_sched_fifo, scheduler_name
from tactile_grasp.ros1.live import resolve_params
from tactile_grasp.ros2._rclpy import NodeRun, fill_wrench, refuse, run_node, sensor_data_qos, set_stamp

#: The node's name (its topics are ``/tactile_grasp_estimator/...``).
NODE_NAME = "tactile_grasp_estimator"
#: Exit codes: stopped by a signal; refused at start.
EXIT_OK = 0
EXIT_REFUSED = 2
#: The joint-state subscription's history, messages.
JOINT_STATE_DEPTH = 100
#: Latencies kept for the summary: one hour at 1 kHz, 29 MB; later messages are counted only.
MAX_LATENCIES = 3_600_000


class Latencies:
    """Arrival → last publication of each message, s, in a preallocated array (bounded)."""

    def __init__(self, capacity: int = MAX_LATENCIES) -> None:
        self.values = np.empty(capacity)
        self.count = 0

    def add(self, seconds: float) -> None:
        if self.count < len(self.values):
            self.values[self.count] = seconds
        self.count += 1

    def summary_ms(self) -> dict[str, float] | None:
        """p50, p99 and max in ms (None before any message)."""
        kept = self.values[: min(self.count, len(self.values))] * 1e3
        if not len(kept):
            return None
        return {"p50": float(np.percentile(kept, 50)), "p99": float(np.percentile(kept, 99)), "max": float(kept.max())}


def _declare(node: Any) -> dict[str, Any]:
    defaults: dict[str, Any] = {
        "model": "",
        "urdf": "",
        "base_link": "",
        "tip_link": "",
        "params": "default",
        "tare_time": -1.0,
        "joint_state_topic": "/joint_states",
        "rate_hz": 1000.0,
        "summary": "",
        "thread_priority": DEFAULT_PRIORITY,
    }
    return {name: node.declare_parameter(name, value).value for name, value in defaults.items()}


def build_estimator(settings: dict[str, Any]) -> Any:
    """The native estimator of the node's parameters.

    Raises:
        tactile_grasp.TactileGraspError: no or a bad model, bad parameters or rate (named).
    """
    import tactile_grasp as tg

    if not settings["model"]:
        raise tg.InputError("parameter 'model': required (a trained bias model, .safetensors)")
    params = resolve_params(settings["params"], "params")
    if settings["tare_time"] >= 0.0:
        params = params.replace({"estimator.tare_time": float(settings["tare_time"])})
    return tg.LiveEstimator(settings["model"], rate_hz=float(settings["rate_hz"]), params=params, arm=arm_of(settings))


def arm_of(settings: dict[str, Any]) -> Any:
    """The arm of the ``urdf``, ``base_link`` and ``tip_link`` parameters (None when all three
    are empty: the model's own).

    Raises:
        tactile_grasp.InputError: some of the three are set and some not (the missing named).
        tactile_grasp.TactileGraspError: the URDF cannot be read or has no such chain.
    """
    import tactile_grasp as tg

    given = {name: str(settings[name]) for name in ("urdf", "base_link", "tip_link")}
    if not any(given.values()):
        return None
    missing = [name for name, value in given.items() if not value]
    if missing:
        raise tg.InputError(
            f"parameter '{missing[0]}': required with {', '.join(repr(n) for n, v in given.items() if v)} "
            "(the arm is a URDF file and the chain's base and tip links, or none: the model's own)"
        )
    return tg.Arm.from_urdf(given["urdf"], given["base_link"], given["tip_link"])


class EstimatorNode:
    """The ROS side around one :class:`tactile_grasp.LiveEstimator` (single-threaded: the
    executor calls :meth:`on_joint_state` for each message, in order)."""

    def __init__(self, node: Any, estimator: Any, settings: dict[str, Any]) -> None:
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        self.node = node
        self.est = estimator
        #: The scheduler the node's threads run under (set by :func:`main`).
        self.scheduler = "unknown"
        self.settings = settings
        self.hand, self.base = estimator.hand_link, estimator.base_link
        self.joint_names = list(estimator.joint_names)
        self.WrenchStamped, self.JointState, self.String = WrenchStamped, JointState, String
        out_depth = 10
        self.wrench_pub = node.create_publisher(WrenchStamped, "~/wrench", out_depth)
        self.wrench_base_pub = node.create_publisher(WrenchStamped, "~/wrench_base", out_depth)
        self.sigma_pub = node.create_publisher(WrenchStamped, "~/wrench_sigma", out_depth)
        self.torque_pub = node.create_publisher(JointState, "~/external_torque", out_depth)
        self.events_pub = node.create_publisher(String, "~/events", out_depth)
        self.latencies = Latencies()
        self.counts = {"received": 0, "published": 0, "ignored": 0, "rejected": 0}
        self.subscription = node.create_subscription(
            JointState, settings["joint_state_topic"], self.on_joint_state, sensor_data_qos(JOINT_STATE_DEPTH)
        )

    def on_joint_state(self, msg: Any) -> None:
        arrival = time.perf_counter()
        self.counts["received"] += 1
        stamp = msg.header.stamp
        try:
            r = self.est.update(stamp.sec, stamp.nanosec, list(msg.name), msg.position, msg.velocity, msg.effort)
        except ValueError as e:
            self.counts["rejected"] += 1
            self.node.get_logger().error(f"{self.settings['joint_state_topic']}: {e}")
            return
        if isinstance(r, str):
            self.counts["ignored"] += 1
            return
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        self.wrench_pub.publish(fill_wrench(self.WrenchStamped(), ns, self.hand, r["wrench_filtered"]))
        self.wrench_base_pub.publish(fill_wrench(self.WrenchStamped(), ns, self.base, r["wrench_base"]))
        self.sigma_pub.publish(fill_wrench(self.WrenchStamped(), ns, self.hand, r["sigma_hand"]))
        torque = self.JointState()
        set_stamp(torque.header.stamp, ns)
        torque.header.frame_id = self.base
        torque.name = self.joint_names
        torque.effort = r["tau_int"].tolist()
        self.torque_pub.publish(torque)
        if r["event"] is not None:
            event = {"t": r["t"], "kind": r["event"], "stamp": ns * 1e-9}
            self.events_pub.publish(self.String(data=json.dumps(event)))
        self.counts["published"] += 1
        self.latencies.add(time.perf_counter() - arrival)

    def summary(self) -> dict[str, Any]:
        """The counts, the arm's input counts and the latency (what ``summary`` holds)."""
        return {
            "node": NODE_NAME,
            "settings": self.settings,
            "scheduler": self.scheduler,
            "counts": self.counts,
            "input": self.est.counts(),
            "latency_ms": self.latencies.summary_ms(),
            "latency_kept": min(self.latencies.count, len(self.latencies.values)),
        }


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; returns the exit code (see the module doc)."""
    return run_node(NODE_NAME, argv, _run)


def _run(run: NodeRun) -> int:
    import tactile_grasp as tg

    node = run.node
    settings = _declare(node)
    try:
        estimator = build_estimator(settings)
        if not 0 <= int(settings["thread_priority"]) <= 99:
            raise tg.InputError(f"parameter 'thread_priority': {settings['thread_priority']} is outside 0..99 (0: the normal scheduler)")
    except tg.TactileGraspError as e:
        return refuse(NODE_NAME, e)
    ros = EstimatorNode(node, estimator, settings)
    # ros2_control's force_torque_sensor_broadcaster runs in the controller manager's
    # SCHED_FIFO loop; this node's threads get the same, so 1 kHz holds on a busy machine.
    refused_rt = configure_sched_fifo(int(settings["thread_priority"]))
    if refused_rt is not None:
        node.get_logger().warning(refused_rt)
    ros.scheduler = scheduler_name() if refused_rt is None else f"{scheduler_name()} ({refused_rt})"
    node.get_logger().info(
        f"estimating from {settings['joint_state_topic']} at {settings['rate_hz']:g} Hz, model {settings['model']}, "
        f"{len(estimator.joint_names)} joints from {estimator.base_link} to {estimator.hand_link}"
    )
    run.executor.add_node(node)
    while run.signals.received is None:
        run.executor.spin_once(timeout_sec=0.1)
    if settings["summary"]:
        path = Path(settings["summary"])
        path.write_text(json.dumps(ros.summary(), indent=2) + "\n")
    return EXIT_OK
