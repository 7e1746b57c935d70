"""The simulated arm as a ROS 2 node: ``tactile_grasp.Sim`` behind the topics of a ros2_control
arm, so that the closed loop runs without an arm.

``python -m tactile_grasp.ros2 sim-arm --ros-args -p object:=OBJECT -p truth:=OUT/truth.json``
is an rclpy node, ``tactile_grasp_sim_arm``, that steps the simulation once per period of its
own clock (``rate_hz``, absolute deadlines) and offers what a Mico under ros2_control offers:

- out: ``joint_state_topic`` (``sensor_msgs/msg/JointState``, as ``joint_state_broadcaster``
  publishes it, reliable, depth 10): the arm's joints and the two finger joints, rad, rad/s,
  effort = the simulated torque sensors, N m, stamped with the node's clock at publication;
- in: ``/<velocity_controller>/commands`` (``std_msgs/msg/Float64MultiArray``, one velocity per
  arm joint, rad/s) and ``/<finger_controller>/commands`` (one position per finger joint, rad),
  each held until the next one, as ros2_control's ``JointGroupVelocityController`` and
  ``JointGroupPositionController`` hold theirs. A command of the wrong length or with a
  non-finite value is ignored and counted.

At exit (SIGINT, SIGTERM, ``max_time``) it writes ``truth`` (when set): the ROS 1 simulated
driver's ``truth.json`` (:mod:`tactile_grasp.ros1.sim_driver`, the same trace writer), which
``tactile_grasp.grade_live`` grades a controller's run against.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_grasp._realtime import DEFAULT_PRIORITY, configure_sched_fifo
from tactile_grasp.ros1 import kinova
from tactile_grasp.ros1.live import _Signals, _sleep_until
from tactile_grasp.ros1.sim_driver import TruthTrace, _percentiles, _true_mass, object_start_z, write_json_atomically
from tactile_grasp.ros2._rclpy import NodeRun, refuse, run_node, set_stamp

#: The node's name.
NODE_NAME = "tactile_grasp_sim_arm"
#: Exit codes: a normal end (a signal, ``max_time``); refused at start; the simulation failed.
EXIT_OK = 0
EXIT_REFUSED = 2
EXIT_SIM_ERROR = 1

#: The node's ROS 2 parameters and their defaults.
DEFAULTS: dict[str, Any] = {
    "object": "",
    "seed": 0,
    "rate_hz": 100,
    "robot_name": "m1n6s200",
    "truth": "",
    "max_time": 0.0,
    "joint_state_topic": "/joint_states",
    "velocity_controller": "velocity_controller",
    "finger_controller": "finger_controller",
    "thread_priority": DEFAULT_PRIORITY,
}


class SimArm:
    """One simulated arm behind its topics; :meth:`run` steps it until the end (the main
    thread), the executor's thread takes the commands."""

    def __init__(self, node: Any, settings: dict[str, Any], signals: _Signals) -> None:
        import tactile_grasp as tg
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.node, self.settings, self.signals = node, settings, signals
        self.names = kinova.DriverNames(settings["robot_name"])
        self.rate_hz = int(settings["rate_hz"])
        self.sim = tg.Sim(settings["object"], int(settings["seed"]), control_rate_hz=self.rate_hz)
        self.dof = tg.Arm.mico().dof
        self.JointState = JointState
        self.joint_names = [*self.names.arm_joints, *self.names.finger_joints]
        self.pub = node.create_publisher(JointState, settings["joint_state_topic"], 10)
        node.create_subscription(
            Float64MultiArray, f"/{settings['velocity_controller']}/commands", self._on_velocity, 10
        )
        node.create_subscription(Float64MultiArray, f"/{settings['finger_controller']}/commands", self._on_fingers, 10)
        self.lock = threading.Lock()
        self.velocity = np.zeros(self.dof)
        self.finger = 0.0
        self.fresh_command = False
        self.counts = {"periods": 0, "velocity_commands": 0, "finger_commands": 0, "ignored_commands": 0, "overruns": 0}
        self.trace = TruthTrace() if settings["truth"] else None
        self.mass_true_kg = _true_mass(settings["object"], int(settings["seed"])) if settings["truth"] else None
        self.object_start_z = object_start_z(self.sim)
        self.stamp_at_reset: float | None = None
        self.late: list[float] = []
        self.exit_reason = ""

    def _valid(self, values: Sequence[float], count: int) -> bool:
        ok = len(values) == count and all(math.isfinite(v) for v in values)
        if not ok:
            self.counts["ignored_commands"] += 1
        return ok

    def _on_velocity(self, msg: Any) -> None:
        values = list(msg.data)
        with self.lock:
            if self._valid(values, self.dof):
                self.velocity = np.array(values)
                self.fresh_command = True
                self.counts["velocity_commands"] += 1

    def _on_fingers(self, msg: Any) -> None:
        values = list(msg.data)
        with self.lock:
            if self._valid(values, len(self.names.finger_joints)):
                closure = sum(kinova.closure_from_angle(v) for v in values) / len(values)
                self.finger = min(1.0, max(0.0, closure))
                self.counts["finger_commands"] += 1

    def _period(self) -> None:
        with self.lock:
            velocity, finger, received = self.velocity.copy(), self.finger, self.fresh_command
            self.fresh_command = False
        obs = self.sim.step(velocity, finger)
        ns = self.node.get_clock().now().nanoseconds
        js = self.JointState()
        set_stamp(js.header.stamp, ns)
        js.name = self.joint_names
        fingers = [kinova.angle_from_closure(c) for c in obs["finger_closure"]]
        js.position = [*np.asarray(obs["q"], dtype=float).tolist(), *fingers]
        js.velocity = [*np.asarray(obs["qd"], dtype=float).tolist(), *([0.0] * len(fingers))]
        js.effort = [*np.asarray(obs["tau_s"], dtype=float).tolist(), *([0.0] * len(fingers))]
        self.pub.publish(js)
        stamp = ns * 1e-9
        if self.stamp_at_reset is None:
            self.stamp_at_reset = stamp - float(obs["t"])
        if self.trace is not None:
            self.trace.record(self.sim, obs, stamp, received, self.object_start_z)
        self.counts["periods"] += 1

    def run(self) -> int:
        """Steps the simulation once per period until a signal or ``max_time``; returns the
        exit code."""
        period = 1.0 / self.rate_hz
        max_time = float(self.settings["max_time"])
        start = time.monotonic()
        deadline = start
        code = EXIT_OK
        while True:
            if self.signals.received is not None:
                self.exit_reason = signal.Signals(self.signals.received).name
                break
            if max_time > 0.0 and time.monotonic() - start >= max_time:
                self.exit_reason = f"max_time {max_time:g} s"
                break
            _sleep_until(deadline)
            woke = time.monotonic()
            if self.trace is not None:
                self.late.append(woke - deadline)
            try:
                self._period()
            except Exception as e:  # noqa: BLE001 - the truth so far is written
                self.exit_reason = f"simulation error: {type(e).__name__}: {e}"
                code = EXIT_SIM_ERROR
                break
            deadline += period
            if time.monotonic() > deadline:
                # Behind by more than a period: the simulation's time stays on the clock's
                # by skipping the missed deadlines (counted), never by a burst of steps.
                self.counts["overruns"] += 1
                deadline += period * math.ceil((time.monotonic() - deadline) / period)
        return code

    def truth(self) -> dict[str, Any]:
        """The content of ``truth.json`` (the ROS 1 simulated driver's keys)."""
        return {
            "object": self.settings["object"],
            "seed": int(self.settings["seed"]),
            "mass_true_kg": self.mass_true_kg,
            "control_rate_hz": self.rate_hz,
            "stamp_at_reset": self.stamp_at_reset,
            "metrics": self.sim.metrics,
            "trace": self.trace.to_dict() if self.trace is not None else None,
            "arm": {**self.counts, "wake_late_ms": _percentiles(self.late), "exit": self.exit_reason},
        }


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node; returns the exit code (see the module doc)."""
    return run_node(NODE_NAME, argv, _run, switch_interval=0.0005)


def _run(run: NodeRun) -> int:
    import tactile_grasp as tg

    node = run.node
    settings = {name: node.declare_parameter(name, value).value for name, value in DEFAULTS.items()}
    if not settings["object"]:
        return refuse(NODE_NAME, f"parameter 'object': required (one of {', '.join(tg.Sim.object_names())} or a TOML file)")
    if not (10 <= int(settings["rate_hz"]) <= 1000):
        return refuse(NODE_NAME, f"parameter 'rate_hz': {settings['rate_hz']} is outside 10..1000 Hz")
    try:
        arm = SimArm(node, settings, run.signals)
        # The arm stands in for hardware, whose joint states come on time: its loop gets
        # the real-time priority ros2_control's controller manager takes.
        refused_rt = configure_sched_fifo(int(settings["thread_priority"]))
    except (tg.TactileGraspError, ValueError) as e:
        return refuse(NODE_NAME, e)
    if refused_rt is not None:
        node.get_logger().warning(refused_rt)
    run.spin_in_thread()
    code = EXIT_OK
    try:
        code = arm.run()
    finally:
        if settings["truth"]:
            write_json_atomically(Path(settings["truth"]), arm.truth())
    return code
