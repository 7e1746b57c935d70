"""Imports ROS 2's Python client, ``rclpy``, and the message packages the nodes use.

They come from PyPI (``pip install "tactile-grasp[ros2]"``: the ``ros-rclpy`` wheels with Fast
DDS as the middleware and the ``ros-*-msgs`` wheels), so no ROS installation is needed. ROS 1's
message packages have the same names (``std_msgs``, ``sensor_msgs``...): a process runs either
ROS 1 or ROS 2 nodes, never both.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

from tactile_grasp._loop_node import EXIT_REFUSED
from tactile_grasp._realtime import restore_normal_scheduler
from tactile_grasp.exceptions import RosUnavailableError

#: What a machine without the ROS 2 wheels needs.
INSTALL_HINT = 'install the ros2 extra: pip install "tactile-grasp[ros2]" (rclpy and the message wheels from PyPI)'

#: The ROS 1 folder whose message packages would shadow ROS 2's of the same names.
_DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"


def import_rclpy() -> ModuleType:
    """``rclpy``, with ``sensor_msgs``, ``geometry_msgs``, ``std_msgs`` and ``std_srvs``
    checked importable.

    Raises:
        RosUnavailableError: the wheels are missing (the message says how to install them), or
            this process has already imported ROS 1's message packages.
    """
    for name in ("std_msgs", "sensor_msgs", "geometry_msgs", "std_srvs"):
        loaded = sys.modules.get(name)
        origin = getattr(loaded, "__file__", None) or ""
        if loaded is not None and origin.startswith(_DEBIAN_DIST_PACKAGES):
            raise RosUnavailableError(
                f"ROS 2 cannot be imported: this process has already imported ROS 1's {name} "
                f"({origin}); run ROS 1 and ROS 2 nodes in separate processes"
            )
    try:
        import rclpy
        import geometry_msgs.msg  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import std_srvs.srv  # noqa: F401
    except ImportError as e:
        raise RosUnavailableError(f"ROS 2 cannot be imported ({e}); {INSTALL_HINT}") from e
    return rclpy


def sensor_data_qos(depth: int) -> object:
    """rclpy's sensor-data QoS (best effort, volatile, keep last) with a history of ``depth``
    messages: what the nodes subscribe to joint states with. A reliable publisher (ros2_control's
    ``joint_state_broadcaster``) matches it."""
    from rclpy.qos import qos_profile_sensor_data

    profile = qos_profile_sensor_data
    return type(profile)(
        history=profile.history, depth=depth, reliability=profile.reliability, durability=profile.durability
    )


def set_stamp(stamp: object, ns: int) -> None:
    """Writes integer nanoseconds into a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    stamp.sec, stamp.nanosec = sec, nanosec  # type: ignore[attr-defined]


def fill_wrench(msg: object, ns: int, frame: str, w: object) -> object:
    """``msg`` (a ``geometry_msgs/WrenchStamped``) stamped ``ns`` in ``frame`` with the wrench
    ``w`` = [force (N); torque (N m)]."""
    set_stamp(msg.header.stamp, ns)  # type: ignore[attr-defined]
    msg.header.frame_id = frame  # type: ignore[attr-defined]
    f, t = msg.wrench.force, msg.wrench.torque  # type: ignore[attr-defined]
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in w)  # type: ignore[union-attr]
    return msg


class NodeRun:
    """What :func:`run_node` gives a node's body: ``rclpy``, the node, a single-threaded
    executor and the signals (``signals.received``: the first SIGINT or SIGTERM, or None)."""

    def __init__(self, rclpy: Any, name: str, signals: Any) -> None:
        self.rclpy, self.name, self.signals = rclpy, name, signals
        self.node = rclpy.create_node(name)
        self.executor = rclpy.executors.SingleThreadedExecutor()
        self.spinner: threading.Thread | None = None

    def spin_in_thread(self) -> None:
        """Spin the executor on the node in a daemon thread (joined when the run ends)."""
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(
            target=self.executor.spin, name=f"{self.name} executor", daemon=True
        )
        self.spinner.start()


def refuse(node_name: str, reason: object) -> int:
    """``NODE: refused: REASON`` on stderr; returns the exit code of a refusal."""
    print(f"{node_name}: refused: {reason}", file=sys.stderr)
    return EXIT_REFUSED


def run_node(
    node_name: str,
    argv: Sequence[str] | None,
    body: Callable[[NodeRun], int],
    *,
    switch_interval: float | None = None,
) -> int:
    """Start rclpy with ``argv`` (``sys.argv`` when None; rclpy's signal handlers off, ours on:
    SIGINT and SIGTERM are recorded for the body to act on), create the node ``node_name``, run
    ``body`` and return its exit code; then, whatever happened, the normal scheduler again, the
    executor shut down (its thread joined) before the node is destroyed, rclpy shut down and
    the signal handlers restored. ``switch_interval`` (s): the interpreter's thread switch
    interval, for a timer that must wake on time while another thread runs Python (a waking
    thread waits for the GIL up to it, 5 ms by default). Without rclpy: refused (exit 2).
    """
    from tactile_grasp.ros1.live import _Signals

    argv = list(sys.argv if argv is None else argv)
    try:
        rclpy = import_rclpy()
    except RosUnavailableError as e:
        return refuse(node_name, e)
    rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    if switch_interval is not None:
        sys.setswitchinterval(switch_interval)
    signals = _Signals()
    signals.install()
    run = NodeRun(rclpy, node_name, signals)
    try:
        return body(run)
    finally:
        restore_normal_scheduler()
        run.executor.shutdown(timeout_sec=1.0)
        if run.spinner is not None:
            run.spinner.join(timeout=2.0)
        run.node.destroy_node()
        rclpy.try_shutdown()
        signals.restore()
