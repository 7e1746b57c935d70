"""The live node: the tactile grasp closed-loop on a Kinova arm through ``kinova-ros``.

``python -m tactile_grasp.ros1 live --model MODEL --out OUT`` is a rospy node,
``tactile_grasp_live``, that runs the controller's tick in a native
:class:`tactile_grasp.LiveLoop` against the driver's topics (:class:`kinova.DriverNames`):

- in: ``out/joint_state`` (rad, rad/s, N m; the effort from ``out/joint_torques`` with
  ``--effort joint_torques``), ``out/tool_wrench`` (recorded beside the estimate);
- out: ``in/joint_velocity`` (``kinova_msgs/JointVelocity``, deg/s) once per tick of its own
  100 Hz timer, the finger closure through ``fingers_action/finger_positions`` (goals in
  actuator units, rate-limited), and its own topics under ``~``: ``wrench`` (hand frame),
  ``wrench_base``, ``wrench_sigma`` (``geometry_msgs/WrenchStamped``), ``events`` and
  ``status`` (``std_msgs/String``);
- ``~stop``: a topic (``std_msgs/Empty``) and a service (``std_srvs/Trigger``) that stop the arm.

The timer ticks on absolute ``time.monotonic()`` deadlines, one command per period: a tick that
would start more than :data:`LATE_TICK` periods past its deadline is skipped, never caught up
with a burst (the driver queues every command it gets and plays one per 10 ms, so a burst would
leave the arm moving on old commands). Each tick computes the command from the newest joint state and
publishes it at once; ``tick`` and the stamps use ROS time (``rospy.get_time()``), the clock of
the driver's stamps.

At the end (the controller's final state, a fault, a stop, ``--max-time``, SIGINT, SIGTERM) the
node streams zero velocities for :data:`ZERO_TAIL` more periods so that the driver's buffer ends
at zero, finishes the recording ``OUT/run.mcap`` and writes ``OUT/summary.json``
(:meth:`LiveLoop.finish` plus the node's settings and counts). Exit codes: :data:`EXIT_FINAL`,
:data:`EXIT_FAULT`, :data:`EXIT_REFUSED`, :data:`EXIT_STOPPED`, :data:`EXIT_SIGINT`,
:data:`EXIT_SIGTERM`.
"""

from __future__ import annotations

import argparse
import math
import re
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import FrameType
from typing import Any

# The node's exit codes (the module doc) are the loop nodes' (shared with ROS 2's controller).
from tactile_grasp._loop_node import (  # noqa: F401 - the exit codes are re-exported
    EXIT_FAULT,
    EXIT_FINAL,
    EXIT_REFUSED,
    EXIT_SIGINT,
    EXIT_SIGTERM,
    EXIT_STOPPED,
    LoopNode,
)
from tactile_grasp.ros1 import kinova
from tactile_grasp.ros1._ros import import_rospy


#: The node's name (its topics are ``/tactile_grasp_live/...``; ``__name:=`` renames it).
NODE_NAME = "tactile_grasp_live"

#: The one command rate kinova-ros accepts, Hz.
RATE_HZ = 1.0 / kinova.COMMAND_PERIOD
#: A tick that would start later than this fraction of a period past its deadline is skipped:
#: sent, its command would reach the driver close behind the one before (a burst) and queue.
LATE_TICK = 0.4
#: Zero commands streamed after the end, at the loop's rate: 50 ms of them, so that whatever the
#: driver still had queued is followed by zeros.
ZERO_TAIL = 5
#: Finger goals: at most one per this many seconds...
FINGER_GOAL_INTERVAL = 0.1
#: ...and only when the target moved by more than this many actuator units (of 6800).
FINGER_GOAL_STEP = 50.0
#: Joint states timed before the first motion, to check the driver's rate.
RATE_CHECK_SAMPLES = 20
#: The median joint-state interval may exceed the period by this factor (drops and jitter).
RATE_TOLERANCE = 1.5
#: How long the node waits for the driver (its action server, its first joint states), s.
DRIVER_TIMEOUT = 10.0

_EFFORT_SOURCES = ("joint_state", "joint_torques")
#: The values of ``--rule``, as the demo's.
RULES = ("regulated", "latched", "params")
_GRAVITY_PARAMETER = "torque_parameters/publish_torque_with_gravity_compensation"
_INTERVAL_PARAMETER = "status_interval_seconds"
_CONVERT_PARAMETER = "convert_joint_velocities"


class Refused(Exception):
    """The node refuses to start: the message says what to change."""


class _Interrupted(Exception):
    """SIGINT or SIGTERM while the node waited for the driver."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name} before the first tick")
        self.signum = signum


@dataclass(frozen=True)
class Settings:
    """The node's settings, as the command line gives them (kept in ``summary.json``)."""

    model: str
    out: str
    robot_name: str = "m1n6s200"
    params: str = "default"
    rule: str = "regulated"
    rate_hz: float = RATE_HZ
    effort: str = "joint_state"
    max_time: float | None = None


def parse_args(argv: Sequence[str]) -> Settings:
    """The settings from the command line (without ROS remappings such as ``__name:=``)."""
    parser = argparse.ArgumentParser(
        prog="python -m tactile_grasp.ros1 live",
        description="Run the tactile grasp live on a Kinova arm through kinova-ros.",
    )
    parser.add_argument("--model", required=True, help="a trained bias model (.safetensors)")
    parser.add_argument("--out", required=True, help="output folder: run.mcap and summary.json")
    parser.add_argument("--robot-name", default="m1n6s200", help="kinova-ros's robot name (topic prefix)")
    parser.add_argument("--params", default="default", help="controller parameters: a bundled name or a TOML file")
    parser.add_argument(
        "--rule",
        choices=RULES,
        default="regulated",
        help="the closing rule: regulated (the demo's, default), latched, or params (the set's own)",
    )
    parser.add_argument("--rate", type=float, default=RATE_HZ, help="the control rate, Hz (kinova-ros: 100 only)")
    parser.add_argument(
        "--effort",
        choices=_EFFORT_SOURCES,
        default="joint_state",
        help="where the joint torques come from: out/joint_state's effort, or out/joint_torques",
    )
    parser.add_argument("--max-time", type=float, default=None, help="stop after this many seconds of ticks")
    args = parser.parse_args(list(argv))
    return Settings(
        model=args.model,
        out=args.out,
        robot_name=args.robot_name,
        params=args.params,
        rule=args.rule,
        rate_hz=args.rate,
        effort=args.effort,
        max_time=args.max_time,
    )


def check_settings(settings: Settings) -> None:
    """Refuse settings the arm cannot run with.

    Raises:
        Refused: the rate is not kinova-ros's 100 Hz, the robot name is not a ROS name,
            ``--max-time`` is not positive, or the output folder holds files of something else.
    """
    if settings.rate_hz != RATE_HZ:
        raise Refused(
            f"--rate {settings.rate_hz:g}: kinova-ros takes joint velocities at {RATE_HZ:g} Hz only "
            "(its README: the DSP inside the robot loops each 10 ms; faster commands fill the "
            f"{kinova.COMMAND_BUFFER}-deep buffer and the arm keeps moving after the publisher stops, "
            "slower ones and the arm does not reach the requested speed)"
        )
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", settings.robot_name):
        raise Refused(
            f"--robot-name {settings.robot_name!r}: a ROS name (a letter, then letters, digits, _), "
            "as kinova-ros's robot_name"
        )
    if settings.max_time is not None and not (math.isfinite(settings.max_time) and settings.max_time > 0):
        raise Refused(f"--max-time {settings.max_time}: must be a positive number of seconds")
    out = Path(settings.out)
    if out.exists() and not out.is_dir():
        raise Refused(f"--out {out}: exists and is not a folder")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if p.name not in _OUTPUTS)
        if foreign:
            raise Refused(
                f"--out {out}: the folder holds files of something else ({', '.join(foreign[:3])}); "
                "use a new or empty folder, or one an earlier live run wrote"
            )


_OUTPUTS = ("run.mcap", "summary.json", "summary.json.tmp")


def resolve_params(params: str, rule: str) -> Any:
    """The controller parameters of ``--params`` (a bundled name or a TOML file, resolved as every
    ``params`` argument of the package is) with ``--rule``'s closing rule (``params``: the set's)."""
    import tactile_grasp as tg

    resolved = tg.TactileController(tg.BiasModel.none(), params).params
    return resolved if rule == "params" else resolved.replace({"closing.rule": rule})


def effort_hint(names: kinova.DriverNames, effort: str) -> str:
    """What the loop's effort refusal adds: the driver parameter and the topic to use."""
    if effort == "joint_torques":
        return (
            f"{names.joint_torques} carries no measured torques: set the driver's "
            f"{names.parameter(_GRAVITY_PARAMETER)} to false and use a driver release that reads "
            "the torque sensors"
        )
    return (
        f"{names.joint_state}'s effort is not the measured joint torques (old kinova-ros releases "
        "publish a placeholder): use a driver release that fills it, with "
        f"{names.parameter(_GRAVITY_PARAMETER)} false, or run with --effort joint_torques to read "
        f"{names.joint_torques}"
    )


class _Signals:
    """SIGINT and SIGTERM recorded for the node to act on (the handler only sets a flag: the
    tick thread stops the loop, so no lock is taken inside a handler)."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def install(self) -> None:
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._handle)

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.received is None:
            self.received = signum


class LiveNode(LoopNode):
    """The node's ROS side around one :class:`tactile_grasp.LiveLoop`: the subscriptions, the
    timer thread and the publications (the end of the run: :class:`LoopNode`).

    The subscribers' threads offer samples, the timer thread ticks, each holding :attr:`lock`.
    """

    node_name = NODE_NAME

    def __init__(self, settings: Settings, loop: Any, rospy: Any, signals: _Signals) -> None:
        super().__init__(loop, signals, ("finger_goals", "joint_states", "rejected_joint_states", "joint_states_without_torques"))
        self.settings = settings
        self.rospy = rospy
        self.names = kinova.DriverNames(settings.robot_name)
        self.ended = threading.Event()
        self._velocity_scale = 1.0
        self._tool_torque_scale = 180.0 / math.pi
        self._rate_samples: list[float] = []
        self._rate_ready = threading.Event()
        self._live = False
        self._torques: tuple[float, list[float]] | None = None
        self._newest_stamp: float | None = None
        self._arm_index = {n: i for i, n in enumerate(self.names.arm_joints)}

    def time_limit(self) -> tuple[float | None, str]:
        return self.settings.max_time, "--max-time"

    def log_info(self, text: str) -> None:
        self.rospy.loginfo(text)

    def log_error(self, text: str) -> None:
        self.rospy.logerr(text)

    def string_msg(self, data: str) -> Any:
        return self._string_msg(data)

    # -- set-up -------------------------------------------------------------------------------

    def check_driver_parameters(self) -> None:
        """Refuse the driver's settings that the estimator or the loop cannot work with.

        Raises:
            Refused: gravity-compensated torques, or a status interval longer than the period.
        """
        rospy, names = self.rospy, self.names
        if rospy.get_param(names.parameter(_GRAVITY_PARAMETER), False) is True:
            raise Refused(
                f"the driver publishes gravity-compensated torques ({names.parameter(_GRAVITY_PARAMETER)} "
                "is true): the estimator needs the raw joint torques; set it to false"
            )
        interval = rospy.get_param(names.parameter(_INTERVAL_PARAMETER), None)
        if isinstance(interval, (int, float)) and interval > self.period * (1 + 1e-9):
            raise Refused(
                f"the driver publishes joint states every {interval:g} s "
                f"({names.parameter(_INTERVAL_PARAMETER)}; kinova-ros's default is 0.1 s): the loop "
                f"needs one every {self.period:g} s; set it to {self.period:g}"
            )
        # convert_joint_velocities (true by default) converts the API's deg/s to rad/s, and
        # also scales tool_wrench's torque rows by pi/180 as if they were degrees
        # (publishToolWrench): undone here, so the recorded torques are N m. When false,
        # the velocities stay in deg/s and the torques as the API gives them.
        if rospy.get_param(names.parameter(_CONVERT_PARAMETER), True) is False:
            self._velocity_scale = math.pi / 180.0
            self._tool_torque_scale = 1.0

    def connect(self) -> None:
        """Advertise, subscribe and wait for the driver.

        Raises:
            Refused: the driver's action server or velocity subscriber did not appear in time,
                or a signal arrived while waiting.
        """
        import actionlib
        import geometry_msgs.msg as geometry_msgs
        import sensor_msgs.msg as sensor_msgs
        import std_msgs.msg as std_msgs
        import std_srvs.srv as std_srvs

        from tactile_grasp.ros1.kinova_msgs import messages

        rospy, names = self.rospy, self.names
        self.msgs = messages()
        # queue_size=1: publish never blocks the tick, and a command the publisher thread has not
        # sent yet when the next one is made is dropped, never sent late.
        self.velocity_pub = rospy.Publisher(
            names.joint_velocity, self.msgs.JointVelocity, queue_size=1, tcp_nodelay=True
        )
        self.wrench_pub = rospy.Publisher("~wrench", geometry_msgs.WrenchStamped, queue_size=10)
        self.wrench_base_pub = rospy.Publisher("~wrench_base", geometry_msgs.WrenchStamped, queue_size=10)
        self.sigma_pub = rospy.Publisher("~wrench_sigma", geometry_msgs.WrenchStamped, queue_size=10)
        self.events_pub = rospy.Publisher("~events", std_msgs.String, queue_size=100, latch=True)
        self.status_pub = rospy.Publisher("~status", std_msgs.String, queue_size=10, latch=True)
        self._wrench_msg = geometry_msgs.WrenchStamped
        self._string_msg = std_msgs.String
        rospy.Subscriber("~stop", std_msgs.Empty, lambda _m: self.request_stop("stop topic"), queue_size=10)
        rospy.Service("~stop", std_srvs.Trigger, self._on_stop_service)
        rospy.Subscriber(
            names.joint_state, sensor_msgs.JointState, self._on_joint_state, queue_size=10, tcp_nodelay=True
        )
        if self.settings.effort == "joint_torques":
            rospy.Subscriber(
                names.joint_torques, self.msgs.JointAngles, self._on_joint_torques, queue_size=10, tcp_nodelay=True
            )
        rospy.Subscriber(names.tool_wrench, geometry_msgs.WrenchStamped, self._on_tool_wrench, queue_size=10)

        self.fingers = actionlib.SimpleActionClient(names.fingers_action, self.msgs.SetFingersPositionAction)
        deadline = time.monotonic() + DRIVER_TIMEOUT
        while not self.fingers.wait_for_server(rospy.Duration(0.1)):
            self._check_waiting(deadline, f"no finger action server {names.fingers_action}")
        while self.velocity_pub.get_num_connections() == 0:
            self._check_waiting(deadline, f"nothing subscribed to {names.joint_velocity}")
            time.sleep(0.02)

    def _check_waiting(self, deadline: float, missing: str) -> None:
        if self.signals.received is not None:
            raise _Interrupted(self.signals.received)
        if time.monotonic() > deadline:
            raise Refused(f"{missing} within {DRIVER_TIMEOUT:g} s: is {self.names.driver} running?")

    def check_rate(self) -> None:
        """Time the first joint states and refuse a driver that publishes them too slowly.

        Raises:
            Refused: none in time, or the median interval longer than the loop needs.
        """
        deadline = time.monotonic() + DRIVER_TIMEOUT
        while not self._rate_ready.wait(0.05):
            missing = f"fewer than {RATE_CHECK_SAMPLES} joint states on {self.names.joint_state}"
            self._check_waiting(deadline, missing)
        with self.lock:
            stamps = sorted(set(self._rate_samples))
            self._live = True
        intervals = sorted(b - a for a, b in zip(stamps, stamps[1:]))
        median = intervals[len(intervals) // 2] if intervals else math.inf
        if median > self.period * RATE_TOLERANCE:
            raise Refused(
                f"joint states arrive every {median * 1e3:.0f} ms on {self.names.joint_state}: the loop "
                f"needs one every {self.period * 1e3:.0f} ms; set the driver's "
                f"{self.names.parameter(_INTERVAL_PARAMETER)} to {self.period:g} "
                "(kinova-ros's default is 0.1 s)"
            )

    # -- callbacks (rospy's threads) ------------------------------------------------------------

    def _on_joint_state(self, msg: Any) -> None:
        arrival = self.rospy.get_time()
        stamp = msg.header.stamp.to_sec()
        with self.lock:
            if self._closed:
                return
            self._last_arrival = arrival
            if not self._live:
                if len(self._rate_samples) < RATE_CHECK_SAMPLES:
                    self._rate_samples.append(stamp)
                    if len(self._rate_samples) == RATE_CHECK_SAMPLES:
                        self._rate_ready.set()
                return
            self.counts["joint_states"] += 1
            velocity = msg.velocity
            if self._velocity_scale != 1.0:
                velocity = [v * self._velocity_scale for v in velocity]
            effort = msg.effort
            if self.settings.effort == "joint_torques":
                effort = self._effort_from_torques(msg.name, arrival)
                if effort is None:
                    self.counts["joint_states_without_torques"] += 1
                    return
            try:
                ignored = self.loop.offer_joint_state(stamp, msg.name, msg.position, velocity, effort, arrival)
            except ValueError as e:
                # LiveInputError: the loop has latched the fault and commands zero from now on.
                self.counts["rejected_joint_states"] += 1
                self.rospy.logerr(f"{self.names.joint_state}: {e}")
                return
            if ignored is None:
                self._newest_stamp = stamp

    def _effort_from_torques(self, joint_names: Sequence[str], arrival: float) -> list[float] | None:
        """The newest ``out/joint_torques`` as the efforts of a joint state's names; None when
        none arrived within two periods (the watchdog then sees no fresh sample)."""
        if self._torques is None or arrival - self._torques[0] > 2.0 * self.period:
            return None
        torques = self._torques[1]
        return [torques[self._arm_index[n]] if n in self._arm_index else 0.0 for n in joint_names]

    def _on_joint_torques(self, msg: Any) -> None:
        arrival = self.rospy.get_time()
        values = [getattr(msg, f"joint{i}") for i in range(1, 8)]
        with self.lock:
            self._torques = (arrival, values)

    def _on_tool_wrench(self, msg: Any) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        k = self._tool_torque_scale
        wrench = [f.x, f.y, f.z, k * t.x, k * t.y, k * t.z]
        with self.lock:
            if self._live and not self._closed:
                self.loop.offer_driver_wrench(msg.header.stamp.to_sec(), wrench)

    def _on_stop_service(self, _request: Any) -> Any:
        import std_srvs.srv as std_srvs

        self.request_stop("stop service")
        return std_srvs.TriggerResponse(success=True, message="stopping: zero velocity from the next tick")

    def run(self) -> None:
        """Check the driver, then tick until the end (the main thread; returns when the zero
        tail is sent, or at once after a refusal)."""
        try:
            self.check_driver_parameters()
            self.connect()
            self.check_rate()
        except Refused as e:
            self._end("refused", str(e))
            print(f"tactile_grasp_live: refused: {e}", file=sys.stderr)
            return
        except _Interrupted as e:
            self._end("signal", signal.Signals(e.signum).name, signum=e.signum)
            return
        ticker = threading.Thread(target=self.run_ticks, name="tactile_grasp_live tick", daemon=True)
        ticker.start()
        # Waiting in slices keeps the main thread where Python runs the signal handlers.
        while not self.ended.wait(0.1):
            pass
        ticker.join()
        if self.end in ("fault", "stop", "signal"):
            self.cancel_fingers()

    # -- the timer thread -----------------------------------------------------------------------

    def run_ticks(self) -> None:
        """Tick at the loop's rate until the end and the zero tail are sent (the timer thread)."""
        start = time.monotonic()
        schedule = _Schedule(self.period, self._phase(start, self.rospy.get_time()))
        try:
            self._tick_until_done(schedule, start)
        except BaseException as e:  # noqa: BLE001 - the arm must get its zeros whatever broke
            self._fail_safe(e, lambda: self._stream_zeros(_Schedule(self.period, time.monotonic() + self.period)))
        finally:
            self.counts["skipped_late"] = schedule.skipped
            self.ended.set()

    def _tick_until_done(self, schedule: _Schedule, start: float) -> None:
        last_status: str | None = None
        finger = _FingerGoals(self)
        while True:
            schedule.wait()
            self._apply_requests(time.monotonic() - start)
            with self.lock:
                # Checked once the lock is held: waiting for it (a subscriber's offer) is part
                # of being late.
                if not schedule.keep():
                    continue
                velocity, target, done, status, fault, events = self._take_tick(self.rospy.get_time())
            if self._end_of_tick(done, status, fault, events, lambda: self._stream_zeros(schedule)):
                return
            self._send(velocity)
            finger.update(target, status)
            last_status = self._publish_tick(events, status, last_status)

    def _send(self, velocity: Sequence[float], *, acted: bool = True) -> None:
        """Publish one command (rad/s in, the driver's deg/s out); ``acted``: a tick's command,
        whose send time the loop takes for its latency (the zero tail acts on no sample)."""
        joints = [kinova.deg(float(v)) for v in velocity][:7]
        joints += [0.0] * (7 - len(joints))
        self.velocity_pub.publish(self.msgs.JointVelocity(*joints))
        self._count_sent(joints, self.rospy.get_time(), acted)

    def _stream_zeros(self, schedule: _Schedule) -> None:
        """The last tick's zero at once, then :data:`ZERO_TAIL` more on the tick's schedule."""
        zeros = [0.0] * self.dof
        self._send(zeros)
        sent = 0
        while sent < ZERO_TAIL:
            schedule.wait()
            if schedule.keep():
                self._send(zeros, acted=False)
                sent += 1

    def _publish_wrenches(self) -> None:
        ctrl = self.controller
        with self.lock:
            hand, base, sigma = ctrl.wrench_filtered, ctrl.wrench_base, ctrl.wrench_sigma
        stamp = self.rospy.Time.from_sec(self._newest_stamp) if self._newest_stamp else self.rospy.Time.now()
        for pub, w, frame in (
            (self.wrench_pub, hand, self.hand_frame),
            (self.wrench_base_pub, base, self.base_frame),
            (self.sigma_pub, sigma, self.hand_frame),
        ):
            msg = self._wrench_msg()
            msg.header.stamp = stamp
            msg.header.frame_id = frame
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(x) for x in w[:3])
            msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(x) for x in w[3:])
            pub.publish(msg)

    def cancel_fingers(self) -> None:
        """Stop the fingers where they are (after a fault or a stop, not after a grasp)."""
        self.fingers.cancel_all_goals()


class _FingerGoals:
    """The finger target through the action: goals in actuator units, at most one per
    :data:`FINGER_GOAL_INTERVAL` and only for a move of more than :data:`FINGER_GOAL_STEP`."""

    def __init__(self, node: LiveNode) -> None:
        self.node = node
        self.sent_units: float | None = None
        self.sent_at = -math.inf

    def update(self, target: float, status: str) -> None:
        units = kinova.finger_units(target)
        if self.sent_units is None or status in ("waiting", "checking"):
            # Nothing moves before the loop has checked the driver: the target held meanwhile
            # is the reference the goals move from.
            self.sent_units = units
            return
        now = time.monotonic()
        if abs(units - self.sent_units) <= FINGER_GOAL_STEP or now - self.sent_at < FINGER_GOAL_INTERVAL:
            return
        msgs = self.node.msgs
        # The Mico's two fingers; finger3 stays 0, as the driver's action server expects of a
        # 2-finger hand (it checks every finger against its goal).
        goal = msgs.SetFingersPositionGoal(fingers=msgs.FingerPosition(finger1=units, finger2=units, finger3=0.0))
        self.node.fingers.send_goal(goal)
        self.sent_units, self.sent_at = units, now
        self.node.counts["finger_goals"] += 1


class _Schedule:
    """Absolute ``time.monotonic()`` deadlines one period apart. A deadline that is more than
    :data:`LATE_TICK` periods behind when its tick would start is skipped with any others
    already passed (counted in :attr:`skipped`), never made up: two ticks never start closer
    than (1 - LATE_TICK) periods."""

    def __init__(self, period: float, first: float) -> None:
        self.period = period
        self.deadline = first
        self.skipped = 0

    def wait(self) -> None:
        """Sleep until the current deadline."""
        _sleep_until(self.deadline)

    def keep(self) -> bool:
        """Whether the current deadline can still be kept, now (the next one is then set up);
        if not, it is skipped and the next is the first still ahead."""
        late = time.monotonic() - self.deadline
        if late <= LATE_TICK * self.period:
            self.deadline += self.period
            return True
        missed = math.floor(late / self.period) + 1
        self.skipped += missed
        self.deadline += missed * self.period
        return False


def _sleep_until(deadline: float) -> None:
    delay = deadline - time.monotonic()
    if delay > 0:
        time.sleep(delay)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node; returns the exit code (see the module doc)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # ROS remappings (__name:=, __ns:=, topic:=) go to rospy, the rest to argparse.
    remaps = [a for a in argv if ":=" in a]
    settings = parse_args([a for a in argv if ":=" not in a])
    import tactile_grasp as tg

    try:
        check_settings(settings)
        model = tg.BiasModel.load(settings.model)
        params = resolve_params(settings.params, settings.rule)
        controller = tg.TactileController(model, params, rate_hz=settings.rate_hz)
        rospy = import_rospy()
    except (Refused, tg.TactileGraspError) as e:
        print(f"tactile_grasp_live: refused: {e}", file=sys.stderr)
        return EXIT_REFUSED

    # The timer thread must wake on time although rospy's threads run Python too: a waking
    # thread waits for the GIL up to the switch interval (5 ms by default, half a period).
    sys.setswitchinterval(0.0005)
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    names = kinova.DriverNames(settings.robot_name)
    signals = _Signals()
    signals.install()
    try:
        rospy.init_node(NODE_NAME, argv=[sys.argv[0], *remaps], disable_signals=True)
        try:
            loop = tg.LiveLoop(
                controller,
                joint_names=names.arm_joints,
                finger_joints=names.finger_joints,
                finger_angle_closed=kinova.FINGER_ANGLE_CLOSED,
                effort_hint=effort_hint(names, settings.effort),
                record=out / "run.mcap",
                run_info={
                    "node": rospy.get_name(),
                    "driver": names.driver,
                    "model": str(settings.model),
                    "params": settings.params,
                    "effort": settings.effort,
                },
            )
        except tg.TactileGraspError as e:
            print(f"tactile_grasp_live: refused: {e}", file=sys.stderr)
            return EXIT_REFUSED
        node = LiveNode(settings, loop, rospy, signals)
        return node.run_and_report(
            out,
            {"settings": asdict(settings), "driver": names.driver},
            lambda: {"first_nonzero_command_stamp": node.first_nonzero_at},
        )
    finally:
        rospy.signal_shutdown("tactile_grasp_live: done")
        signals.restore()
