"""Imports ROS 1's Python client (rospy, actionlib, genpy and the message packages).

Debian packages ROS 1 for its own ``/usr/bin/python3`` (``scripts/install-ros1.sh``). These
modules are pure Python (``netifaces`` aside, built for the same CPython minor version), so any
CPython 3.11 can import them: when ``rospy`` is not on the interpreter's path, Debian's
``dist-packages`` is appended to ``sys.path``. Appended, not prepended: the interpreter's own
packages (numpy, PyYAML) keep precedence over Debian's copies.
"""

from __future__ import annotations

import os
import sys
from types import ModuleType

from tactile_grasp.exceptions import RosUnavailableError

#: Where Debian installs ``python3-rospy`` and the message packages.
DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"

_INSTALL_HINT = (
    "run scripts/install-ros1.sh as root, or: apt-get install python3-rospy python3-rosmaster "
    "python3-std-srvs python3-sensor-msgs python3-geometry-msgs python3-actionlib"
)


def import_rospy() -> ModuleType:
    """``rospy``, importing it from Debian's packages if need be.

    Raises:
        RosUnavailableError: ROS 1 is not installed (the message says how to install it).
    """
    try:
        import rospy
    except ImportError:
        if os.path.isdir(DEBIAN_DIST_PACKAGES) and DEBIAN_DIST_PACKAGES not in sys.path:
            sys.path.append(DEBIAN_DIST_PACKAGES)
        try:
            import rospy
        except ImportError as e:
            raise RosUnavailableError(
                f"ROS 1's rospy cannot be imported ({e}); {_INSTALL_HINT}"
            ) from e
    # The message and action packages come with it (the same install); a partial install is
    # named by the module that is missing.
    try:
        import actionlib  # noqa: F401
        import genpy  # noqa: F401
        import geometry_msgs.msg  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import std_srvs.srv  # noqa: F401
    except ImportError as e:
        raise RosUnavailableError(f"ROS 1 is partly installed ({e}); {_INSTALL_HINT}") from e
    return rospy
