"""Imports ROS 1's Python client (rospy, actionlib, genpy and the message packages).

Debian packages ROS 1 for its own ``/usr/bin/python3`` (``scripts/install-ros1.sh``). These
modules are pure Python (``netifaces`` aside, built for the same CPython minor version), so any
CPython 3.11 can import them: when ``rospy`` is not on the interpreter's path, Debian's
``dist-packages`` is appended to ``sys.path``. Appended, not prepended: the interpreter's own
packages (numpy, PyYAML) keep precedence over Debian's copies, except for the message packages
(``*_msgs``, ``*_srvs``): the ROS 2 wheels of the ``ros2`` extra install packages of the same
names (``std_msgs``, ``sensor_msgs``, ``rosgraph_msgs``...) into the interpreter's own
``site-packages``, so those are loaded from Debian's folder by name.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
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


def _load_debian_message_packages() -> None:
    """Imports every message package of Debian's folder (``*_msgs``, ``*_srvs``) from there,
    before any ROS 2 package of the same name on the interpreter's path can be found first.

    Raises:
        RosUnavailableError: a ROS 2 package of that name is already imported in this process
            (ROS 1 and ROS 2 nodes run in separate processes).
    """
    if not os.path.isdir(DEBIAN_DIST_PACKAGES):
        return
    for name in sorted(os.listdir(DEBIAN_DIST_PACKAGES)):
        if not name.endswith(("_msgs", "_srvs")):
            continue
        loaded = sys.modules.get(name)
        if loaded is not None:
            origin = getattr(loaded, "__file__", None) or ""
            if not origin.startswith(DEBIAN_DIST_PACKAGES):
                raise RosUnavailableError(
                    f"ROS 1 cannot be imported: this process has already imported ROS 2's {name} "
                    f"({origin}); run ROS 1 and ROS 2 nodes in separate processes"
                )
            continue
        spec = importlib.machinery.PathFinder.find_spec(name, [DEBIAN_DIST_PACKAGES])
        if spec is None or spec.loader is None:
            continue
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)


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
        _load_debian_message_packages()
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
