"""The simulated driver's parts that need no ROS: its command line's refusals, the command FIFO's
rules and the ``python -m tactile_grasp.ros1`` dispatcher."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_grasp.ros1 import __main__ as dispatcher
from tactile_grasp.ros1 import sim_driver
from tactile_grasp.ros1.kinova import COMMAND_BUFFER


def test_an_unknown_object_is_an_error_naming_it(capsys):
    assert sim_driver.main(["--object", "no_such_object"]) == 2
    err = capsys.readouterr().err
    assert "sim-driver: error: unknown object 'no_such_object'" in err and "soda_can" in err


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--robot-name", "1arm"], "--robot-name"),
        (["--robot-name", "m1n6s200/x"], "--robot-name"),
        (["--seed", "-1"], "--seed"),
        (["--drop", "nan"], "--drop"),
        (["--drop", "1.5"], "--drop"),
        (["--delay-ms", "inf"], "--delay-ms"),
        (["--max-time", "0"], "--max-time"),
        (["--die-at", "-1"], "--die-at"),
        (["--effort", "zeros"], "--effort"),
    ],
)
def test_bad_options_are_refused_naming_the_option(args, named, capsys):
    with pytest.raises(SystemExit) as e:
        sim_driver.parse_args(["--object", "soda_can", *args])
    assert e.value.code == 2
    assert f"argument {named}" in capsys.readouterr().err


def test_the_defaults_are_the_real_drivers():
    o = sim_driver.parse_args(["--object", "soda_can"])
    assert (o.robot_name, o.effort, o.convert_joint_velocities, o.seed) == ("m1n6s200", "raw", True, 0)
    assert (o.drop, o.delay_ms, o.die_at, o.max_time, o.truth) == (0.0, 0.0, None, None, None)


def test_the_fifo_keeps_the_oldest_and_refuses_the_newest_when_full():
    fifo = sim_driver.CommandFifo()
    assert fifo.capacity == COMMAND_BUFFER == 2000
    for i in range(COMMAND_BUFFER + 5):
        assert fifo.push(np.full(6, float(i))) == (i < COMMAND_BUFFER)
    assert (len(fifo), fifo.accepted, fifo.refused_full) == (COMMAND_BUFFER, COMMAND_BUFFER, 5)
    assert fifo.pop()[0] == 0.0 and fifo.pop()[0] == 1.0
    assert fifo.clear() == COMMAND_BUFFER - 2
    assert fifo.pop() is None


def test_the_dispatcher_runs_a_commands_main(monkeypatch):
    seen = []
    monkeypatch.setattr(sim_driver, "main", lambda argv: seen.append(argv) or 5)
    assert dispatcher.main(["sim-driver", "--object", "x"]) == 5
    assert seen == [["--object", "x"]]
    with pytest.raises(SystemExit) as e:
        dispatcher.main(["no-such-command"])
    assert e.value.code == 2
    assert dispatcher.main([]) == 2


def test_the_truth_trace_is_bounded(monkeypatch):
    import tactile_grasp as tg

    monkeypatch.setattr(sim_driver, "TRACE_LIMIT", 3)
    # The recording part alone (no ROS): a driver's state without its node.
    d = object.__new__(sim_driver.SimDriver)
    d.sim = tg.Sim("soda_can", 0, control_rate_hz=100)
    d.trace, d.untraced = sim_driver.TruthTrace(), 0
    d.object_start_z = float(d.sim.ground_truth["object_pose"][2][3])
    for i in range(5):
        d._record(d.sim.step(np.zeros(6), 0.0), stamp=100.0 + 0.01 * i, received=i % 2 == 0)
    trace = d.trace.to_dict()
    assert trace["stamp"] == [100.0, 100.01, 100.02] and trace["command_received"] == [True, False, True]
    assert all(len(v) == 3 for v in trace.values())
    assert d.untraced == 2
