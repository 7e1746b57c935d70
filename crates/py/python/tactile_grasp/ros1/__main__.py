"""``python -m tactile_grasp.ros1 COMMAND ...``: the ROS 1 commands.

- ``sim-driver``: the simulated kinova-ros driver (:mod:`tactile_grasp.ros1.sim_driver`).
- ``live``: the live node (:mod:`tactile_grasp.ros1.live`).

Each command's module is imported only when it runs (and imports ROS then).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: command -> (module under tactile_grasp.ros1, one-line help).
COMMANDS = {
    "sim-driver": (
        "sim_driver",
        "the simulated kinova-ros driver (tactile_grasp.Sim behind kinova_driver's interface)",
    ),
    "live": ("live", "the live node: the tactile grasp against a kinova-ros driver"),
}


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatches ``argv[0]`` to its module's ``main(argv[1:])``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m tactile_grasp.ros1",
        description="The tactile grasp live on ROS 1 (kinova-ros). COMMAND --help for its options.",
    )
    parser.add_argument(
        "command", choices=sorted(COMMANDS), help=" | ".join(f"{k}: {v[1]}" for k, v in COMMANDS.items())
    )
    parser.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    ns = parser.parse_args(argv[:1])
    module = importlib.import_module(f"tactile_grasp.ros1.{COMMANDS[ns.command][0]}")
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
