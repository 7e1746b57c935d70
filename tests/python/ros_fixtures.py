"""What the ROS 1 and ROS 2 tests share: the start of their ROS host (a master, a private
network) and the physics-baseline model their nodes run."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import tactile_grasp as tg
from tactile_grasp.ros1.harness import ChildHost

_Host = TypeVar("_Host", bound=ChildHost)

#: Bounds of one episode, s: start-up (three Python processes on a loaded 2-core machine), a grasp.
STARTUP_TIMEOUT = 30.0
GRASP_TIMEOUT = 60.0


def started(require: Callable[[], None], host: Callable[[], _Host]) -> Iterator[_Host]:
    """For a module fixture: ``require()`` (the test's skip or failure when ROS is missing),
    then ``host()`` started for the module's tests and stopped after them."""
    require()
    with host() as h:
        yield h


@dataclass(frozen=True)
class Trained:
    """A saved model and the model itself."""

    model: Path
    bias: tg.BiasModel


def mico_model(folder: Path) -> Trained:
    """A physics-baseline model of the Mico from 20 s of simulated free motion, saved as
    ``folder/model.safetensors`` (the nodes run it with their defaults: the bundled parameters
    and the demo's regulated closing rule)."""
    data = tg.Sim.collect_free_motion(20.0, seed=0)
    bias = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
    path = folder / "model.safetensors"
    bias.save(path)
    return Trained(path, bias)
