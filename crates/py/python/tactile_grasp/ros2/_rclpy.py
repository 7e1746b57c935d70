"""Imports ROS 2's Python client, ``rclpy``, and the message packages the nodes use.

They come from PyPI (``pip install "tactile-grasp[ros2]"``: the ``ros-rclpy`` wheels with Fast
DDS as the middleware and the ``ros-*-msgs`` wheels), so no ROS installation is needed. ROS 1's
message packages have the same names (``std_msgs``, ``sensor_msgs``...): a process runs either
ROS 1 or ROS 2 nodes, never both.
"""

from __future__ import annotations

import sys
from types import ModuleType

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
