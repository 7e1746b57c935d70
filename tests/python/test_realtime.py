"""The loop's real-time scheduling (``tactile_grasp._realtime``), in a child process so that
the test runner's own threads keep their scheduler."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tactile_grasp._realtime import configure_sched_fifo

CHILD = """
import os, threading, sys
from tactile_grasp._realtime import configure_sched_fifo, restore_normal_scheduler, scheduler_name
before = threading.Thread(target=lambda: threading.Event().wait(1.0)); before.start()
err = configure_sched_fifo(int(sys.argv[1]))
if len(sys.argv) > 2:
    restore_normal_scheduler()
after_policy = []
t = threading.Thread(target=lambda: after_policy.append(os.sched_getscheduler(0))); t.start(); t.join()
# A joined thread's task may linger in /proc for a moment after join() returns.
policies = {}
for tid in (int(t) for t in os.listdir("/proc/self/task")):
    try:
        policies[tid] = os.sched_getscheduler(tid)
    except ProcessLookupError:
        pass
print(repr((err, scheduler_name(), sorted(set(policies.values())), after_policy[0])))
before.join()
"""


def run_child(priority: int, *, restore: bool = False) -> tuple[object, ...]:
    argv = [sys.executable, "-c", CHILD, str(priority), *(["restore"] if restore else [])]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=30, check=True)
    return eval(out.stdout.strip())  # noqa: S307 - our own child's repr


def test_every_thread_and_every_later_one_runs_fifo() -> None:
    err, name, policies, later = run_child(7)
    if os.geteuid() != 0 and err is not None:
        # Without the permission: the warning says what to grant, nothing changed.
        assert "CAP_SYS_NICE" in str(err) and policies == [os.SCHED_OTHER]
        return
    assert err is None and name == "SCHED_FIFO 7"
    assert policies == [os.SCHED_FIFO] and later == os.SCHED_FIFO


def test_a_node_shutting_down_returns_every_thread_to_the_normal_scheduler() -> None:
    err, name, policies, later = run_child(7, restore=True)
    assert err is None or os.geteuid() != 0
    assert name == "SCHED_OTHER" and policies == [os.SCHED_OTHER] and later == os.SCHED_OTHER


def test_priority_zero_leaves_the_scheduler() -> None:
    err, name, policies, later = run_child(0)
    assert err is None and name == "SCHED_OTHER" and policies == [os.SCHED_OTHER] and later == os.SCHED_OTHER


@pytest.mark.parametrize("priority", [-1, 100])
def test_a_priority_outside_0_to_99_is_refused(priority: int) -> None:
    with pytest.raises(ValueError, match="outside 0..99"):
        configure_sched_fifo(priority)
