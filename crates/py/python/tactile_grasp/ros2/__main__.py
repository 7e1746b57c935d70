"""``python -m tactile_grasp.ros2 COMMAND [--ros-args -p NAME:=VALUE ...]``: the ROS 2 nodes.

- ``estimator``: the hand wrench, its σ, the external torques and the contact events
  (:mod:`tactile_grasp.ros2.estimator`).
- ``controller``: the tactile grasp on a ros2_control arm (:mod:`tactile_grasp.ros2.controller`).
- ``sim-arm``: the simulated arm (:mod:`tactile_grasp.ros2.sim_arm`).

Each command's module is imported only when it runs (and imports rclpy then). The rest of the
command line goes to rclpy (``--ros-args``: parameters, remappings, ``__node:=``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: command -> (module under tactile_grasp.ros2, one-line help).
COMMANDS = {
    "estimator": ("estimator", "the calibrated hand wrench, its sigma, the external torques and the contacts, live"),
    "controller": ("controller", "the tactile grasp on a ros2_control arm (JointGroupVelocityController)"),
    "sim-arm": ("sim_arm", "the simulated arm behind joint_states and the controllers' command topics"),
}


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatches ``argv[0]`` to its module's ``main``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m tactile_grasp.ros2",
        description="The tactile grasp's ROS 2 nodes (rclpy). Parameters: --ros-args -p NAME:=VALUE.",
    )
    parser.add_argument("command", choices=sorted(COMMANDS), help=" | ".join(f"{k}: {v[1]}" for k, v in COMMANDS.items()))
    parser.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    ns = parser.parse_args(argv[:1])
    module = importlib.import_module(f"tactile_grasp.ros2.{COMMANDS[ns.command][0]}")
    return int(module.main([f"tactile_grasp.ros2 {ns.command}", *argv[1:]]) or 0)


if __name__ == "__main__":
    sys.exit(main())
