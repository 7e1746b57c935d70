"""The controller node: the tactile grasp closed-loop on an arm driven through ros2_control.

``python -m tactile_grasp.ros2 controller --ros-args -p model:=MODEL -p out:=OUT`` is an rclpy
node, ``tactile_grasp_controller``, that runs the controller's tick in a native
:class:`tactile_grasp.LiveLoop`: the same loop, watchdog and fail-safe rules as the ROS 1 node
(:mod:`tactile_grasp.ros1.live`), with ROS 2 as the transport.

- in: ``joint_state_topic`` (``sensor_msgs/msg/JointState``, what ``joint_state_broadcaster``
  publishes: the arm's joints and the finger joints, rad, rad/s, effort = measured torques N m)
  with rclpy's sensor-data QoS (best effort, volatile, the last 5: the loop acts on the newest
  sample only);
- out, once per tick of the node's own timer (``rate_hz``, absolute deadlines, a late tick
  skipped, never a burst): ``/<velocity_controller>/commands`` (``std_msgs/msg/Float64MultiArray``,
  the arm's joint velocities, rad/s, the joint order of ``joint_names``: a ros2_control
  ``JointGroupVelocityController``), ``/<finger_controller>/commands`` (``Float64MultiArray``,
  the finger joints' target positions, rad: a ``JointGroupPositionController`` over the finger
  joints, which is how ros2_control drives a gripper's joints; the closure target times the
  closed finger's angle), and under ``~``: ``wrench`` (hand frame, low-passed), ``wrench_base``,
  ``wrench_sigma`` (``geometry_msgs/msg/WrenchStamped``), ``events``, ``status``
  (``std_msgs/msg/String``);
- ``~/stop``: a topic (``std_msgs/msg/Empty``) and a service (``std_srvs/srv/Trigger``).

Parameters (ROS 2 parameters, read at start; :data:`DEFAULTS`): ``model`` (a trained bias model,
required), ``out`` (required), ``params`` (a bundled set or a TOML file), ``rule`` (the closing
rule, as the ROS 1 node's ``--rule``), ``rate_hz`` (the control rate, 100 Hz by default),
``robot_name`` (the joint names' prefix), ``joint_state_topic``, ``velocity_controller``,
``finger_controller``, ``watchdog_periods`` (the loop's watchdog, 2 periods), ``max_time`` (s,
0: none), ``thread_priority`` (``SCHED_FIFO`` priority of the loop's threads, 50 as ros2_control's
controller manager; 0: the normal scheduler; without the permission a warning, then the normal
scheduler).

A ``JointGroupVelocityController`` holds its last command until the next one, so every end (the
final state, a fault, a stop, ``max_time``, SIGINT, SIGTERM) streams zero velocities for
:data:`tactile_grasp.ros1.live.ZERO_TAIL` more periods, then the node finishes ``OUT/run.mcap``
and writes ``OUT/summary.json`` (:meth:`LiveLoop.finish` plus the node's settings and counts).
Exit codes: those of the ROS 1 node (:data:`tactile_grasp.ros1.live.EXIT_FINAL` ...).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tactile_grasp._loop_node import LoopNode
from tactile_grasp._realtime import DEFAULT_PRIORITY, configure_sched_fifo, scheduler_name
from tactile_grasp.ros1 import kinova
from tactile_grasp.ros1.live import LATE_TICK, RULES, ZERO_TAIL, _Signals, _sleep_until, resolve_params
from tactile_grasp.ros2._rclpy import NodeRun, fill_wrench, refuse, run_node

#: The node's name (its topics are ``/tactile_grasp_controller/...``).
NODE_NAME = "tactile_grasp_controller"
#: How long the node waits for the first joint state and for the command topics' subscribers, s.
ARM_TIMEOUT = 10.0

#: The node's ROS 2 parameters and their defaults.
DEFAULTS: dict[str, Any] = {
    "model": "",
    "out": "",
    "params": "default",
    "rule": "regulated",
    "rate_hz": 100.0,
    "robot_name": "m1n6s200",
    "joint_state_topic": "/joint_states",
    "velocity_controller": "velocity_controller",
    "finger_controller": "finger_controller",
    "max_time": 0.0,
    "watchdog_periods": 2.0,
    "thread_priority": DEFAULT_PRIORITY,
}


class Refused(Exception):
    """The node refuses to start: the message says what to change."""


def check_settings(settings: dict[str, Any]) -> None:
    """Refuse parameters the loop cannot run with.

    Raises:
        Refused: naming the parameter.
    """
    if not settings["model"]:
        raise Refused("parameter 'model': required (a trained bias model, .safetensors)")
    if not settings["out"]:
        raise Refused("parameter 'out': required (the folder of run.mcap and summary.json)")
    if settings["rule"] not in RULES:
        raise Refused(f"parameter 'rule': {settings['rule']!r} is not one of {', '.join(RULES)}")
    rate = settings["rate_hz"]
    if not (math.isfinite(rate) and 10.0 <= rate <= 1000.0):
        raise Refused(f"parameter 'rate_hz': {rate} Hz is outside 10..1000 Hz")
    if not (math.isfinite(settings["watchdog_periods"]) and 1.0 <= settings["watchdog_periods"] <= 10.0):
        raise Refused(f"parameter 'watchdog_periods': {settings['watchdog_periods']} is outside 1..10 periods")
    if not 0 <= settings["thread_priority"] <= 99:
        raise Refused(f"parameter 'thread_priority': {settings['thread_priority']} is outside 0..99 (0: the normal scheduler)")
    if not (math.isfinite(settings["max_time"]) and settings["max_time"] >= 0.0):
        raise Refused(f"parameter 'max_time': {settings['max_time']} s must be >= 0 (0: no limit)")
    out = Path(settings["out"])
    if out.exists() and not out.is_dir():
        raise Refused(f"parameter 'out': {out} exists and is not a folder")


class ControllerNode(LoopNode):
    """The ROS side around one :class:`tactile_grasp.LiveLoop`: the subscription, the timer
    loop (the main thread) and the publications (the end of the run: :class:`LoopNode`). Every
    call into the loop and its controller holds :attr:`lock` (the executor's thread offers
    samples)."""

    node_name = NODE_NAME

    def __init__(self, node: Any, loop: Any, settings: dict[str, Any], signals: _Signals) -> None:
        from geometry_msgs.msg import WrenchStamped
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Empty, Float64MultiArray, String
        from std_srvs.srv import Trigger

        super().__init__(loop, signals, ("joint_states", "rejected_joint_states"))
        self.node, self.settings = node, settings
        self.names = kinova.DriverNames(settings["robot_name"])
        self.WrenchStamped, self.Float64MultiArray, self.String = WrenchStamped, Float64MultiArray, String
        self.velocity_topic = f"/{settings['velocity_controller']}/commands"
        self.finger_topic = f"/{settings['finger_controller']}/commands"
        self.velocity_pub = node.create_publisher(Float64MultiArray, self.velocity_topic, 10)
        self.finger_pub = node.create_publisher(Float64MultiArray, self.finger_topic, 10)
        self.wrench_pub = node.create_publisher(WrenchStamped, "~/wrench", 10)
        self.wrench_base_pub = node.create_publisher(WrenchStamped, "~/wrench_base", 10)
        self.sigma_pub = node.create_publisher(WrenchStamped, "~/wrench_sigma", 10)
        self.events_pub = node.create_publisher(String, "~/events", 100)
        self.status_pub = node.create_publisher(String, "~/status", 10)
        node.create_subscription(Empty, "~/stop", lambda _m: self.request_stop("stop topic"), 10)
        node.create_service(Trigger, "~/stop", self._on_stop_service)
        node.create_subscription(JointState, settings["joint_state_topic"], self._on_joint_state, qos_profile_sensor_data)
        self._first_state = threading.Event()
        self._newest_ns: int | None = None

    def time_limit(self) -> tuple[float | None, str]:
        max_time = self.settings["max_time"]
        return (max_time if max_time > 0.0 else None), "max_time"

    def log_info(self, text: str) -> None:
        self.node.get_logger().info(text)

    def log_error(self, text: str) -> None:
        self.node.get_logger().error(text)

    def string_msg(self, data: str) -> Any:
        return self.String(data=data)

    def now(self) -> float:
        """ROS time, s: the clock of the joint states' stamps."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    # -- callbacks (the executor's thread) ------------------------------------------------------

    def _on_joint_state(self, msg: Any) -> None:
        arrival = self.now()
        stamp = msg.header.stamp
        with self.lock:
            if self._closed:
                return
            self._last_arrival = arrival
            self._first_state.set()
            self.counts["joint_states"] += 1
            try:
                ignored = self.loop.offer_joint_state(
                    stamp.sec + stamp.nanosec * 1e-9, msg.name, msg.position, msg.velocity, msg.effort, arrival
                )
            except ValueError as e:
                # LiveInputError: the loop has latched the fault and commands zero from now on.
                self.counts["rejected_joint_states"] += 1
                self.node.get_logger().error(f"{self.settings['joint_state_topic']}: {e}")
                return
            if ignored is None:
                self._newest_ns = stamp.sec * 1_000_000_000 + stamp.nanosec

    def _on_stop_service(self, _request: Any, response: Any) -> Any:
        self.request_stop("stop service")
        response.success = True
        response.message = "stopping: zero velocity from the next tick"
        return response

    # -- the run --------------------------------------------------------------------------------

    def wait_for_arm(self) -> None:
        """Wait for the first joint state and for the command topics' subscribers.

        Raises:
            Refused: either missing after :data:`ARM_TIMEOUT` s (or a signal meanwhile).
        """
        deadline = time.monotonic() + ARM_TIMEOUT
        topic = self.settings["joint_state_topic"]
        while not self._first_state.wait(0.05):
            self._check_waiting(deadline, f"no joint state on {topic}")
        for pub, topic in ((self.velocity_pub, self.velocity_topic), (self.finger_pub, self.finger_topic)):
            while pub.get_subscription_count() == 0:
                self._check_waiting(deadline, f"nothing subscribed to {topic}")
                time.sleep(0.02)

    def _check_waiting(self, deadline: float, missing: str) -> None:
        if self.signals.received is not None:
            raise Refused(f"interrupted by {signal.Signals(self.signals.received).name} while waiting: {missing}")
        if time.monotonic() > deadline:
            raise Refused(f"{missing} within {ARM_TIMEOUT:g} s: is the arm's ros2_control running?")

    def run(self) -> None:
        """Wait for the arm, then tick until the end and the zero tail are sent."""
        try:
            self.wait_for_arm()
        except Refused as e:
            self._end("refused", str(e))
            print(f"{NODE_NAME}: refused: {e}", file=sys.stderr)
            return
        self.node.get_logger().info("the arm is there: ticking")
        try:
            self._tick_until_done()
        except BaseException as e:  # noqa: BLE001 - the arm must get its zeros whatever broke
            self._fail_safe(e, lambda: self._stream_zeros(time.monotonic()))

    def _tick_until_done(self) -> None:
        period = self.period
        start = time.monotonic()
        # Phased after the joint states' arrival, as the ROS 1 node.
        deadline = self._phase(start, self.now())
        last_status: str | None = None
        while True:
            _sleep_until(deadline)
            woke = time.monotonic()
            if woke - deadline > LATE_TICK * period:
                self.counts["skipped_late"] += 1
                deadline += period * (math.floor((woke - deadline) / period) + 1)
                continue
            self._apply_requests(woke - start)
            with self.lock:
                velocity, target, done, status, fault, events = self._take_tick(self.now())
            if self._end_of_tick(done, status, fault, events, lambda: self._stream_zeros(deadline)):
                return
            self._send(velocity)
            self._send_fingers(target)
            last_status = self._publish_tick(events, status, last_status)
            deadline += period

    def _send(self, velocity: Sequence[float], *, acted: bool = True) -> None:
        """Publish one joint-velocity command (rad/s); ``acted``: a tick's command, whose send
        time the loop takes for its latency (the zero tail acts on no sample)."""
        values = [float(v) for v in velocity]
        self.velocity_pub.publish(self.Float64MultiArray(data=values))
        self._count_sent(values, self.now(), acted)

    def _send_fingers(self, closure: float) -> None:
        angle = kinova.angle_from_closure(float(closure))
        self.finger_pub.publish(self.Float64MultiArray(data=[angle] * len(self.names.finger_joints)))

    def _stream_zeros(self, deadline: float) -> None:
        """The last tick's zero at once, then :data:`ZERO_TAIL` more, one per period."""
        zeros = [0.0] * self.dof
        self._send(zeros)
        for _ in range(ZERO_TAIL):
            deadline += self.period
            _sleep_until(deadline)
            self._send(zeros, acted=False)

    def _publish_wrenches(self) -> None:
        with self.lock:
            hand, base, sigma = self.controller.wrench_filtered, self.controller.wrench_base, self.controller.wrench_sigma
            ns = self._newest_ns
        ns = ns if ns is not None else self.node.get_clock().now().nanoseconds
        self.wrench_pub.publish(fill_wrench(self.WrenchStamped(), ns, self.hand_frame, hand))
        self.wrench_base_pub.publish(fill_wrench(self.WrenchStamped(), ns, self.base_frame, base))
        self.sigma_pub.publish(fill_wrench(self.WrenchStamped(), ns, self.hand_frame, sigma))



def main(argv: Sequence[str] | None = None) -> int:
    """Run the node; returns the exit code (see the module doc)."""
    # The timer (the main thread) must wake on time although the executor's thread runs Python too.
    return run_node(NODE_NAME, argv, _run, switch_interval=0.0005)


def _run(run: NodeRun) -> int:
    import tactile_grasp as tg

    node = run.node
    settings = {name: node.declare_parameter(name, value).value for name, value in DEFAULTS.items()}
    names = kinova.DriverNames(settings["robot_name"])
    try:
        check_settings(settings)
        params = resolve_params(settings["params"], settings["rule"])
        controller = tg.TactileController(tg.BiasModel.load(settings["model"]), params, rate_hz=settings["rate_hz"])
        out = Path(settings["out"])
        out.mkdir(parents=True, exist_ok=True)
        loop = tg.LiveLoop(
            controller,
            joint_names=names.arm_joints,
            finger_joints=names.finger_joints,
            finger_angle_closed=kinova.FINGER_ANGLE_CLOSED,
            watchdog_periods=settings["watchdog_periods"],
            effort_hint=f"{settings['joint_state_topic']}'s effort must be the measured joint torques",
            record=out / "run.mcap",
            run_info={"node": node.get_fully_qualified_name(), "model": settings["model"],
                      "params": settings["params"], "transport": "ROS 2 (rclpy)"},
        )
    except (Refused, tg.TactileGraspError) as e:
        return refuse(NODE_NAME, e)
    ros = ControllerNode(node, loop, settings, run.signals)
    # The loop's threads (the timer, the executor's, the middleware's) under SCHED_FIFO, as
    # ros2_control's controller manager runs its update loop: the watchdog's two periods
    # then hold on a busy machine.
    refused_rt = configure_sched_fifo(int(settings["thread_priority"]))
    if refused_rt is not None:
        node.get_logger().warning(refused_rt)
    scheduler = scheduler_name() if refused_rt is None else f"{scheduler_name()} ({refused_rt})"
    # Logged before the first tick: rclpy's first log line sets its logging up (tens of ms),
    # which the tick thread must not pay at the first contact.
    node.get_logger().info(
        f"commanding {ros.velocity_topic} and {ros.finger_topic} at {settings['rate_hz']:g} Hz "
        f"from {settings['joint_state_topic']}, model {settings['model']}"
    )
    run.spin_in_thread()
    return ros.run_and_report(out, {"settings": settings}, lambda: {"scheduler": scheduler})
