"""The simulated ``kinova-ros`` driver: the project's simulation behind the interface of
Kinova's ``kinova_driver`` (names from :class:`tactile_grasp.ros1.kinova.DriverNames`), to run the
live node without an arm, as one would with Gazebo.

``python -m tactile_grasp.ros1 sim-driver --object soda_can`` is the rospy node
``/<robot_name>_driver``. What it reproduces of the real driver (``kinova_driver/src/
kinova_arm.cpp``, ``kinova_comm.cpp``, ``kinova_fingers_action.cpp`` and the README of
``Kinovarobotics/kinova-ros``):

- **The DSP loop.** Every 10 ms of wall time (absolute deadlines on ``time.monotonic``; a late
  period is not made up by a burst, the missed deadlines are skipped and counted) it pops one
  command of ``in/joint_velocity`` from its FIFO and steps ``tactile_grasp.Sim(object, seed,
  control_rate_hz=100)`` once with it, then publishes the sample.
- **The FIFO** holds :data:`~tactile_grasp.ros1.kinova.COMMAND_BUFFER` (2000) commands. The
  README: a publisher faster than 100 Hz "will fill up a buffer (size of 2000) and the robot may
  continue to move a bit even after it stops receiving velocity topics", and "the motion will
  stop once the publish on the topic is finished". So a period with an empty FIFO commands zero
  velocity (the arm stops), and a full FIFO refuses the newest command (the API's FIFO executes
  what it accepted, in order; what it cannot take is lost). Non-finite commands are ignored;
  the simulation clamps a command to the URDF's velocity limits, as the arm limits its speed.
- **``out/joint_state``** (``sensor_msgs/JointState``, stamp ``rospy.Time.now()`` at
  publication): arm joints, fingers, finger tips. Positions in rad, the fingers' as
  ``units * 80/6800`` deg, the tips 0 (the real driver publishes 0: the tips are only in the
  model); velocities in rad/s, deg/s with ``--no-convert-joint-velocities``
  (``convert_joint_velocities:=false``), 0 for the fingers; efforts in N m (``--effort``), 0
  for the fingers.
- **``--effort``**: ``raw`` (the sensed torques, the sensors' bias included), ``placeholder``
  (zeros, as old releases' "currently invalid" effort; ``out/joint_torques`` still carries the
  torques), ``gravity-compensated`` (the sensed torques less the URDF's gravity torques, and the
  parameter ``torque_parameters/publish_torque_with_gravity_compensation`` set to true under the
  driver's namespace; false otherwise).
- **``out/joint_torques``** (``kinova_msgs/JointAngles``, N m): the torques ``effort`` would hold
  (the sensed ones in ``placeholder`` mode).
- **``out/tool_wrench``** (``geometry_msgs/WrenchStamped``, frame ``<robot_name>_link_base``): the
  driver's own estimate, not the truth: the wrench (reaction on the hand, base frame) whose joint
  torques are the URDF's gravity less the sensed torques, so the sensors' bias shows as a few N
  with nothing touching, as users report of the real one (kinova-ros#411). Its torque rows go
  through the same degree conversion as the velocities when ``convert_joint_velocities`` is set
  (``publishToolWrench`` applies ``convertKinDeg`` to them): N m x pi/180, as the real driver
  publishes them.
- **``fingers_action/finger_positions``** (``kinova_msgs/SetFingersPositionAction``, actuator
  units, 0 open to 6800 closed): the goal's mean of ``finger1`` and ``finger2`` becomes the
  simulation's closure target (it has one finger command). Checked at 10 Hz: succeeded when
  every finger (``finger3`` against 0) is within the tolerance of 64 units, aborted when the
  fingers moved less than 1 unit for 0.5 s (a stall, e.g. on the object: the grip is kept),
  preempted by a new goal; aborted at once while the arm is stopped. Stall and preemption erase
  the command FIFO, as the real server's ``stopAPI(); startAPI()`` does.
- **Services** ``in/start``, ``in/stop`` (stop erases the FIFO and ignores velocity commands
  and finger goals until start), ``in/home_arm`` (drives the arm back to the simulation's
  start pose at half its velocity limits and answers when it is there; refused while stopped;
  velocity commands that arrive meanwhile are ignored),
  with ``kinova_msgs``' ``Start``, ``Stop``, ``HomeArm`` types.

For tests: ``--drop F`` drops that fraction of the joint-state publications, ``--delay-ms D``
publishes ``--delay-fraction`` of them (10 % by default) D ms late, with their original stamp
(both seeded by ``--fault-seed``); ``--die-at S`` ends the process abruptly at simulation time
S (``os._exit``, no cleanup), as a killed driver. ``--truth PATH`` writes the simulation's
truth (``truth.json``: the object, seed, true mass, the ROS time of the simulation's t = 0,
``Sim.metrics``, a per-period trace of at most :data:`TRACE_LIMIT` periods, and the driver's
own counters under ``driver``: commands accepted, refused by the full FIFO, ignored, overruns,
the DSP's wake-up lateness and work per period) at exit, atomically. ``--ready-file PATH``
is written once everything is advertised and the first sample published (and
``sim-driver ready`` logged).
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import json
import math
import os
import random
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_grasp.exceptions import TactileGraspError
from tactile_grasp.ros1.kinova import (
    COMMAND_BUFFER,
    COMMAND_PERIOD,
    FINGER_UNITS_CLOSED,
    DriverNames,
    angle_from_closure,
    closure_from_units,
    rad,
)

#: The values of ``--effort``.
EFFORT_MODES = ("raw", "placeholder", "gravity-compensated")
#: The parameter the real driver reads for gravity-compensated efforts.
GRAVITY_PARAMETER = "torque_parameters/publish_torque_with_gravity_compensation"
#: The finger action server's defaults (``kinova_fingers_action.cpp``): tolerance (units),
#: stall threshold (units), stall interval (s), check rate (Hz).
FINGER_TOLERANCE = 6400.0 * 0.01
FINGER_STALL_THRESHOLD = 1.0
FINGER_STALL_INTERVAL = 0.5
FINGER_RATE_HZ = 10.0
#: Homing: fraction of the velocity limits, P gain (1/s), and the angle at which it is home (rad).
HOME_SPEED_FRACTION = 0.5
HOME_GAIN = 2.0
HOME_TOLERANCE = 1e-3
#: Longest wait of the home_arm service, s.
HOME_TIMEOUT = 60.0
#: Periods the truth trace keeps (one hour at 100 Hz, about 60 MB of JSON): memory stays
#: bounded in a long run; later periods are counted, not traced.
TRACE_LIMIT = 360_000


@dataclass(frozen=True)
class DriverOptions:
    """The settings of one driver run (the command line's, see :func:`parse_args`)."""

    object: str
    seed: int = 0
    robot_name: str = "m1n6s200"
    effort: str = "raw"
    convert_joint_velocities: bool = True
    truth: Path | None = None
    ready_file: Path | None = None
    max_time: float | None = None
    drop: float = 0.0
    delay_ms: float = 0.0
    delay_fraction: float = 0.1
    fault_seed: int | None = None
    die_at: float | None = None


def _fraction(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text} is not a fraction in [0, 1]")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number >= 0")
    return value


def _ros_name(text: str) -> str:
    # A ROS graph name's base: a letter, then letters, digits and underscores.
    if not (
        text[:1].isascii() and text[:1].isalpha() and all(c.isascii() and (c.isalnum() or c == "_") for c in text)
    ):
        raise argparse.ArgumentTypeError(f"{text!r} is not a ROS name (a letter, then letters, digits, _)")
    return text


def _seed(text: str) -> int:
    value = int(text)
    if not 0 <= value < 2**64:
        raise argparse.ArgumentTypeError(f"{text} is not a seed in [0, 2^64)")
    return value


def _positive(text: str) -> float:
    value = _non_negative(text)
    if value == 0.0:
        raise argparse.ArgumentTypeError(f"{text} is not > 0")
    return value


def build_parser(prog: str = "python -m tactile_grasp.ros1 sim-driver") -> argparse.ArgumentParser:
    """The ``sim-driver`` command line."""
    p = argparse.ArgumentParser(
        prog=prog,
        description="The simulated kinova-ros driver: tactile_grasp.Sim behind kinova_driver's topics, "
        "finger action and services, at 100 Hz of wall time.",
    )
    p.add_argument("--object", required=True, help="a bundled object name (e.g. soda_can) or an object TOML file")
    p.add_argument("--seed", type=_seed, default=0, help="the simulation's seed (default 0)")
    p.add_argument(
        "--robot-name", type=_ros_name, default="m1n6s200", help="the driver's robot name (default m1n6s200)"
    )
    p.add_argument("--effort", choices=EFFORT_MODES, default="raw", help="what out/joint_state's effort holds")
    p.add_argument(
        "--no-convert-joint-velocities",
        dest="convert_joint_velocities",
        action="store_false",
        help="velocities in deg/s, tool_wrench torques unconverted (convert_joint_velocities:=false)",
    )
    p.add_argument("--truth", type=Path, help="write the simulation's truth.json here at exit")
    p.add_argument("--ready-file", type=Path, help="write this file once the driver is up")
    p.add_argument("--max-time", type=_positive, help="exit after this much simulation time, s")
    p.add_argument("--drop", type=_fraction, default=0.0, help="fraction of joint states not published")
    p.add_argument("--delay-ms", type=_non_negative, default=0.0, help="publish some joint states this late, ms")
    p.add_argument("--delay-fraction", type=_fraction, default=0.1, help="fraction delayed by --delay-ms (0.1)")
    p.add_argument("--fault-seed", type=_seed, help="seed of --drop and --delay (default: --seed)")
    p.add_argument("--die-at", type=_non_negative, help="exit abruptly (no cleanup) at this simulation time, s")
    return p


def parse_args(argv: Sequence[str] | None = None) -> DriverOptions:
    """The options of ``argv`` (exits with argparse's message on bad input)."""
    a = build_parser().parse_args(argv)
    return DriverOptions(
        object=a.object,
        seed=a.seed,
        robot_name=a.robot_name,
        effort=a.effort,
        convert_joint_velocities=a.convert_joint_velocities,
        truth=a.truth,
        ready_file=a.ready_file,
        max_time=a.max_time,
        drop=a.drop,
        delay_ms=a.delay_ms,
        delay_fraction=a.delay_fraction,
        fault_seed=a.fault_seed,
        die_at=a.die_at,
    )


class CommandFifo:
    """The arm's trajectory FIFO of joint-velocity commands (rad/s), bounded at ``capacity``:
    a full FIFO refuses the newest command. Thread-safe (the subscriber pushes, the DSP pops)."""

    def __init__(self, capacity: int = COMMAND_BUFFER) -> None:
        self.capacity = capacity
        self._queue: deque[np.ndarray] = deque()
        self._lock = threading.Lock()
        self.accepted = 0
        self.refused_full = 0

    def push(self, command: np.ndarray) -> bool:
        """Appends ``command``; False (and counted) when the FIFO is full."""
        with self._lock:
            if len(self._queue) >= self.capacity:
                self.refused_full += 1
                return False
            self._queue.append(command)
            self.accepted += 1
            return True

    def pop(self) -> np.ndarray | None:
        """The oldest command, or None when empty."""
        with self._lock:
            return self._queue.popleft() if self._queue else None

    def clear(self) -> int:
        """Erases every queued command (``eraseAllTrajectories``); returns how many."""
        with self._lock:
            n = len(self._queue)
            self._queue.clear()
            return n

    def __len__(self) -> int:
        with self._lock:
            return len(self._queue)


class TruthTrace:
    """The per-period truth that ``truth.json`` holds (see :meth:`SimDriver.truth`)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.stamp: list[float] = []
        self.wrench_true_hand: list[list[float]] = []
        self.contact_true: list[bool] = []
        self.fixture_true: list[bool] = []
        self.object_rise: list[float] = []
        self.command_received: list[bool] = []

    def to_dict(self) -> dict[str, list[Any]]:
        return dict(vars(self))

    def record(self, sim: Any, obs: dict[str, Any], stamp: float, received: bool, object_start_z: float | None) -> bool:
        """One period of ``sim`` (a ``tactile_grasp.Sim`` after its step gave ``obs``),
        published at ``stamp`` (s); ``received``: a command was applied in it. Shared with
        the ROS 2 simulated arm (:mod:`tactile_grasp.ros2.sim_arm`). False, and nothing
        kept, once the trace holds :data:`TRACE_LIMIT` periods: memory stays bounded on a
        day-long run."""
        if len(self.t) >= TRACE_LIMIT:
            return False
        truth = sim.ground_truth
        self.t.append(float(obs["t"]))
        self.stamp.append(stamp)
        self.wrench_true_hand.append(np.asarray(truth["contact_wrench_hand"], dtype=float).tolist())
        self.contact_true.append(bool(truth["contacts"]["robot_object"]))
        self.fixture_true.append(bool(truth["contacts"]["robot_fixture"]))
        pose = truth["object_pose"]
        rise = 0.0 if pose is None or object_start_z is None else float(pose[2][3]) - object_start_z
        self.object_rise.append(rise)
        self.command_received.append(received)
        return True


def object_start_z(sim: Any) -> float | None:
    """The height of ``sim``'s object at its reset, m (None without an object): what the
    trace's ``object_rise`` is measured from."""
    pose = sim.ground_truth["object_pose"]
    return None if pose is None else float(pose[2][3])


def _true_mass(object_spec: str, seed: int) -> float | None:
    """The object's true mass, kg. The native ``Sim`` has no accessor for it; the grade of a
    0.02 s episode on a throwaway simulation carries it (``outcome.mass_true_kg``)."""
    import tactile_grasp as tg

    sim = tg.Sim(object_spec, seed, control_rate_hz=100)
    controller = tg.TactileController(tg.BiasModel.none(), rate_hz=100.0)
    return sim.run_grasp(controller, max_time=0.02)["outcome"].get("mass_true_kg")


def _percentiles(seconds: list[float]) -> dict[str, float] | None:
    """p50, p99 and max of durations in s, in ms (None when empty)."""
    if not seconds:
        return None
    ms = np.asarray(seconds) * 1e3
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}


def write_json_atomically(path: Path, data: Any) -> None:
    """Writes ``data`` as JSON to a temporary file beside ``path``, then renames it over."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class SimDriver:
    """One run of the simulated driver (a rospy node: one per process). :meth:`run` returns
    the process's exit code."""

    def __init__(self, options: DriverOptions) -> None:
        from tactile_grasp.ros1._ros import import_rospy

        import tactile_grasp as tg

        self.options = options
        self.names = DriverNames(options.robot_name)
        # The object first: a wrong name or file is the likelier mistake, and needs no ROS.
        self.sim = tg.Sim(options.object, options.seed, control_rate_hz=100)
        self.rospy = import_rospy()
        self.arm = tg.Arm.mico()
        self.fifo = CommandFifo()
        self.q_home = np.array(self.sim.observation["q"], dtype=float)
        self.object_start_z = object_start_z(self.sim)
        self.mass_true_kg = _true_mass(options.object, options.seed) if options.truth else None
        self.trace = TruthTrace() if options.truth else None
        self.stamp_at_reset: float | None = None
        self._rng = random.Random(options.seed if options.fault_seed is None else options.fault_seed)
        # State shared with the subscriber, action and service threads.
        self._lock = threading.Lock()
        self._stopped = False
        self._finger_target = 0.0
        self._finger_units = np.zeros(3)
        self._homing = threading.Event()
        self._homed = threading.Event()
        self._exit = threading.Event()
        self._exit_reason = ""
        self.ignored_non_finite = 0
        self.ignored_stopped = 0
        self.overruns = 0
        self.untraced = 0
        # Per period (with --truth only, like the trace): how late the DSP woke, and how long
        # its work (step, publication, truth) took, s.
        self._late: list[float] = []
        self._work: list[float] = []
        self._delayed: list[tuple[float, int, Any]] = []
        self._delayed_order = itertools.count()
        self._delayed_ready = threading.Condition()

    # -- inputs (rospy threads) ---------------------------------------------------------------

    def _on_joint_velocity(self, msg: Any) -> None:
        degrees = np.array([msg.joint1, msg.joint2, msg.joint3, msg.joint4, msg.joint5, msg.joint6], dtype=float)
        if not np.all(np.isfinite(degrees)):
            self.ignored_non_finite += 1
            self.rospy.logwarn_throttle(
                1.0, f"{self.names.joint_velocity}: non-finite command ignored ({degrees} deg/s)"
            )
            return
        # Under the lock: a stop between the check and the push would let one command through.
        with self._lock:
            stopped = self._stopped or self._homing.is_set()
            if stopped:
                self.ignored_stopped += 1
            else:
                queued = self.fifo.push(degrees * (math.pi / 180.0))
        if stopped:
            # kinova_comm's setJointVelocities while isStopped(): nothing reaches the arm.
            self.rospy.loginfo_throttle(
                1.0, "The velocities could not be set because the arm is stopped or homing"
            )
        elif not queued:
            self.rospy.logwarn_throttle(
                1.0, f"{self.names.joint_velocity}: command FIFO full ({COMMAND_BUFFER}), command refused"
            )

    def _stop_api(self) -> None:
        with self._lock:
            self._stopped = True
            self.fifo.clear()
            homing = self._homing.is_set()
            self._homing.clear()
        if homing:
            self._homed.set()

    def _start_api(self) -> None:
        with self._lock:
            self._stopped = False

    def _on_stop(self, _request: Any) -> Any:
        # stopAPI(): the FIFO erased, commands and finger goals ignored until start.
        self._stop_api()
        return self.msgs.Stop._response_class(stop_result="Arm stopped")

    def _on_start(self, _request: Any) -> Any:
        self._start_api()
        return self.msgs.Start._response_class(start_result="Arm started")

    def _on_home(self, _request: Any) -> Any:
        response = self.msgs.HomeArm._response_class
        with self._lock:
            if self._stopped:
                return response(homearm_result="Arm is stopped, cannot home")
            self.fifo.clear()
            self._homed.clear()
            self._homing.set()
        if not self._homed.wait(HOME_TIMEOUT):
            self._homing.clear()
            return response(homearm_result=f"homing did not finish within {HOME_TIMEOUT} s")
        with self._lock:
            stopped = self._stopped
        if stopped or self._exit.is_set():
            return response(homearm_result="homing interrupted (stop or exit)")
        return response(homearm_result="KINOVA ARM HAS BEEN RETURNED HOME")

    def _fingers_msg(self, units: np.ndarray) -> Any:
        return self.msgs.FingerPosition(finger1=units[0], finger2=units[1], finger3=units[2])

    def _on_finger_goal(self, goal: Any) -> None:
        """The real server's loop (kinova_fingers_action.cpp), at 10 Hz."""
        server = self.finger_server
        result = self.msgs.SetFingersPositionResult
        wanted = np.array([goal.fingers.finger1, goal.fingers.finger2, goal.fingers.finger3], dtype=float)
        with self._lock:
            stopped, current = self._stopped, self._finger_units.copy()
        if stopped:
            server.set_aborted(result(fingers=self._fingers_msg(current)), "the arm is stopped")
            return
        if not np.all(np.isfinite(wanted)):
            server.set_aborted(result(fingers=self._fingers_msg(current)), f"non-finite finger goal {wanted}")
            return
        if wanted[2] != 0.0:
            # As the real server: the 2-finger hand's finger3 reads 0, so such a goal only ends
            # with the stall rule.
            self.rospy.logwarn("finger3 of the goal is not 0 on a 2-finger hand: the goal cannot be reached")
        # The hand goes no further than its range; the goal is judged as given (a goal past
        # it ends with the stall rule, as on the real hand).
        target = np.clip(wanted, 0.0, FINGER_UNITS_CLOSED)
        with self._lock:
            self._finger_target = closure_from_units(float(np.mean(target[:2])))
        rate = self.rospy.Rate(FINGER_RATE_HZ)
        last_moving_time, last_moving = time.monotonic(), current
        while True:
            with self._lock:
                stopped, current = self._stopped, self._finger_units.copy()
            if stopped:
                server.set_aborted(result(fingers=self._fingers_msg(current)), "the arm was stopped")
                return
            if server.is_preempt_requested() or self.rospy.is_shutdown() or self._exit.is_set():
                self.fifo.clear()
                server.set_preempted(result(fingers=self._fingers_msg(current)))
                return
            now = time.monotonic()
            server.publish_feedback(self.msgs.SetFingersPositionFeedback(fingers=self._fingers_msg(current)))
            if np.all(np.abs(wanted - current) <= FINGER_TOLERANCE):
                server.set_succeeded(result(fingers=self._fingers_msg(current)))
                return
            if not np.all(np.abs(last_moving - current) <= FINGER_STALL_THRESHOLD):
                last_moving_time, last_moving = now, current
            elif now - last_moving_time > FINGER_STALL_INTERVAL:
                self.fifo.clear()
                server.set_aborted(result(fingers=self._fingers_msg(current)), "the fingers stalled")
                return
            rate.sleep()

    # -- the DSP loop ---------------------------------------------------------------------------

    def _home_command(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        error = self.q_home - q
        continuous = ~np.isfinite(self.arm.lower_limits) | ~np.isfinite(self.arm.upper_limits)
        error[continuous] = (error[continuous] + math.pi) % (2 * math.pi) - math.pi
        cap = HOME_SPEED_FRACTION * self.arm.velocity_limits
        return np.clip(HOME_GAIN * error, -cap, cap), bool(np.all(np.abs(error) < HOME_TOLERANCE))

    def _period(self) -> dict[str, Any]:
        """One DSP period: the command (the FIFO's oldest, zero when it is empty, or the homing
        motion), one simulation step, the publication and the truth; the observation."""
        if self._homing.is_set():
            q = np.asarray(self.sim.observation["q"], dtype=float)
            command, home = self._home_command(q)
            received = False
            if home:
                self._homing.clear()
                self._homed.set()
                command = np.zeros_like(command)
        else:
            popped = self.fifo.pop()
            received = popped is not None
            command = popped if popped is not None else np.zeros(self.arm.dof)
        with self._lock:
            finger = self._finger_target
        obs = self.sim.step(command, finger)
        units = [c * FINGER_UNITS_CLOSED for c in obs["finger_closure"]]
        with self._lock:
            # finger3 is 0 on the 2-finger hand (what the real getFingerPositions reports).
            self._finger_units = np.array((units + [0.0, 0.0, 0.0])[:3])
        stamp = self._publish(obs)
        if self.stamp_at_reset is None:
            self.stamp_at_reset = stamp - float(obs["t"])
        self._record(obs, stamp, received)
        return obs

    def _efforts(self, q: np.ndarray, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(``effort`` of joint_state, ``out/joint_torques``), N m."""
        mode = self.options.effort
        if mode == "gravity-compensated":
            compensated = tau_s - self.arm.gravity_torques(q)
            return compensated, compensated
        if mode == "placeholder":
            return np.zeros_like(tau_s), tau_s
        return tau_s, tau_s

    def _publish(self, obs: dict[str, Any]) -> float:
        """Publishes one sample; returns its stamp (s)."""
        rospy = self.rospy
        q, qd, tau_s = obs["q"], obs["qd"], obs["tau_s"]
        closure = obs["finger_closure"]
        effort, torques = self._efforts(q, tau_s)
        fingers = len(closure)
        stamp = rospy.Time.now()

        js = self.JointState()
        js.header.stamp = stamp
        js.name = self.joint_names
        js.position = [*q.tolist(), *(angle_from_closure(c) for c in closure), *([0.0] * fingers)]
        velocity = qd if self.options.convert_joint_velocities else np.degrees(qd)
        js.velocity = [*velocity.tolist(), *([0.0] * (2 * fingers))]
        js.effort = [*effort.tolist(), *([0.0] * (2 * fingers))]
        self._publish_joint_state(js)

        jt = self.msgs.JointAngles(*torques.tolist(), *([0.0] * (7 - len(torques))))
        self.torque_pub.publish(jt)

        wrench = self.arm.wrench_from_torques(q, self.arm.gravity_torques(q) - tau_s, frame="base")
        if self.options.convert_joint_velocities:
            wrench[3:] = rad(1.0) * wrench[3:]
        ws = self.WrenchStamped()
        ws.header.stamp = stamp
        ws.header.frame_id = f"{self.options.robot_name}_link_base"
        ws.wrench.force.x, ws.wrench.force.y, ws.wrench.force.z = wrench[:3].tolist()
        ws.wrench.torque.x, ws.wrench.torque.y, ws.wrench.torque.z = wrench[3:].tolist()
        self.wrench_pub.publish(ws)
        return stamp.to_sec()

    def _publish_joint_state(self, js: Any) -> None:
        o = self.options
        if o.drop > 0.0 and self._rng.random() < o.drop:
            return
        if o.delay_ms > 0.0 and self._rng.random() < o.delay_fraction:
            with self._delayed_ready:
                due = time.monotonic() + o.delay_ms / 1000.0
                heapq.heappush(self._delayed, (due, next(self._delayed_order), js))
                self._delayed_ready.notify()
            return
        self.joint_state_pub.publish(js)

    def _delay_loop(self) -> None:
        """Publishes the delayed joint states when they are due."""
        while not self._exit.is_set():
            with self._delayed_ready:
                if not self._delayed:
                    self._delayed_ready.wait(0.1)
                    continue
                due = self._delayed[0][0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._delayed_ready.wait(wait)
                    continue
                _, _, js = heapq.heappop(self._delayed)
            self.joint_state_pub.publish(js)

    def _record(self, obs: dict[str, Any], stamp: float, received: bool) -> None:
        if self.trace is not None and not self.trace.record(self.sim, obs, stamp, received, self.object_start_z):
            self.untraced += 1

    def truth(self) -> dict[str, Any]:
        """The content of ``truth.json``."""
        return {
            "object": self.options.object,
            "seed": self.options.seed,
            "mass_true_kg": self.mass_true_kg,
            "control_rate_hz": 100,
            "stamp_at_reset": self.stamp_at_reset,
            "metrics": self.sim.metrics,
            "trace": self.trace.to_dict() if self.trace is not None else None,
            "driver": {
                "commands_accepted": self.fifo.accepted,
                "commands_refused_full": self.fifo.refused_full,
                "commands_ignored_non_finite": self.ignored_non_finite,
                "commands_ignored_stopped": self.ignored_stopped,
                "overruns": self.overruns,
                "periods_not_traced": self.untraced,
                "wake_late_ms": _percentiles(self._late),
                "work_ms": _percentiles(self._work),
                "exit": self._exit_reason,
            },
        }

    def request_exit(self, reason: str) -> None:
        """Ends the DSP loop after the current period (signal handlers call it)."""
        if not self._exit.is_set():
            self._exit_reason = reason
            self._exit.set()

    def _setup_ros(self) -> None:
        rospy = self.rospy
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState

        import actionlib

        from tactile_grasp.ros1.kinova_msgs import messages

        self.msgs = messages()
        self.JointState, self.WrenchStamped = JointState, WrenchStamped
        self.joint_names = self.names.joint_state_names
        rospy.init_node(self.names.driver.lstrip("/"), anonymous=False, disable_signals=True)
        rospy.set_param(self.names.parameter(GRAVITY_PARAMETER), self.options.effort == "gravity-compensated")
        rospy.set_param(self.names.parameter("convert_joint_velocities"), self.options.convert_joint_velocities)
        # What a launch file sets for a 100 Hz joint state (the real default is 0.1 s).
        rospy.set_param(self.names.parameter("status_interval_seconds"), COMMAND_PERIOD)
        self.joint_state_pub = rospy.Publisher(self.names.joint_state, JointState, queue_size=10)
        self.torque_pub = rospy.Publisher(self.names.joint_torques, self.msgs.JointAngles, queue_size=10)
        self.wrench_pub = rospy.Publisher(self.names.tool_wrench, WrenchStamped, queue_size=10)
        # queue_size: a burst of commands must reach the FIFO (which is what the 200 Hz case is
        # about), not be thinned by rospy's subscriber queue.
        self.velocity_sub = rospy.Subscriber(
            self.names.joint_velocity,
            self.msgs.JointVelocity,
            self._on_joint_velocity,
            queue_size=COMMAND_BUFFER,
            tcp_nodelay=True,
        )
        self.services = [
            rospy.Service(self.names.service("start"), self.msgs.Start, self._on_start),
            rospy.Service(self.names.service("stop"), self.msgs.Stop, self._on_stop),
            rospy.Service(self.names.service("home_arm"), self.msgs.HomeArm, self._on_home),
        ]
        self.finger_server = actionlib.SimpleActionServer(
            self.names.fingers_action, self.msgs.SetFingersPositionAction, self._on_finger_goal, auto_start=False
        )
        self.finger_server.start()

    def run(self) -> int:
        """Runs until SIGINT/SIGTERM (see :func:`main`), ``--max-time`` or ``--die-at``; writes
        the truth; returns the exit code."""
        o = self.options
        self._setup_ros()
        rospy = self.rospy
        if o.delay_ms > 0.0:
            threading.Thread(target=self._delay_loop, name="delayed-joint-states", daemon=True).start()
        period = COMMAND_PERIOD
        deadline = time.monotonic()
        ready = False
        code = 0
        rospy.loginfo(f"sim-driver: {o.object} seed {o.seed} as {self.names.driver}, effort {o.effort}")
        while not self._exit.is_set() and not rospy.is_shutdown():
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            woke = time.monotonic()
            late = woke - deadline
            try:
                obs = self._period()
            except TactileGraspError as e:
                # The simulation refused a step (it never should): the truth so far is written.
                rospy.logerr(f"sim-driver: the simulation failed: {e}")
                self.request_exit(f"simulation error: {e}")
                code = 1
                break
            if self.trace is not None and len(self._late) < TRACE_LIMIT:
                self._late.append(late)
                self._work.append(time.monotonic() - woke)
            if late > period:
                # Absolute deadlines: the periods this process missed are lost, as a real DSP's
                # would be; never a burst of catch-up steps.
                missed = int(late // period)
                self.overruns += missed
                deadline += missed * period
            if not ready:
                ready = True
                if o.ready_file is not None:
                    o.ready_file.write_text(f"{os.getpid()}\n")
                rospy.loginfo("sim-driver ready")
            t = float(obs["t"])
            if o.die_at is not None and t >= o.die_at:
                sys.stderr.write(f"sim-driver: dying at t = {t:.2f} s (--die-at)\n")
                sys.stderr.flush()
                os._exit(17)
            if o.max_time is not None and t >= o.max_time - 1e-9:
                self.request_exit(f"--max-time {o.max_time} s")
        self._exit.set()
        self._homed.set()
        if o.truth is not None:
            write_json_atomically(o.truth, self.truth())
        rospy.loginfo(f"sim-driver: exit ({self._exit_reason or 'ROS shutdown'}), {self.overruns} overruns")
        rospy.signal_shutdown(self._exit_reason or "exit")
        return code


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_grasp.ros1 sim-driver ...``: runs the driver until SIGINT, SIGTERM or
    ``--max-time``; the exit code."""
    options = parse_args(argv)
    try:
        driver = SimDriver(options)
    except TactileGraspError as e:
        # A wrong object, ROS missing: the reason, not a traceback.
        print(f"sim-driver: error: {e}", file=sys.stderr)
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: driver.request_exit(signal.Signals(signum).name))
    return driver.run()
