"""Real-time scheduling for the processes of a control loop, as ros2_control's controller
manager does it (its ``thread_priority`` parameter, default 50, and
``realtime_tools::configure_sched_fifo``): the loop's threads under ``SCHED_FIFO`` when the
system permits, a warning and the normal scheduler when it does not.

A 100 Hz loop whose watchdog allows 20 ms cannot share two cores with a compiler at the normal
priority: the compiler's threads delay its wake-ups by more than a period now and then. A real
arm's controller computer gives the loop the priority instead; so do these nodes.
"""

from __future__ import annotations

import os

#: ros2_control's default ``thread_priority``.
DEFAULT_PRIORITY = 50


def configure_sched_fifo(priority: int) -> str | None:
    """Put every thread of this process under ``SCHED_FIFO`` at ``priority`` (1..99); threads
    started afterwards inherit it. ``priority`` 0 leaves the scheduler as it is.

    Returns:
        None when done (or with ``priority`` 0), else why not: the warning a node logs before
        running on the normal scheduler (no permission: run as root, or grant ``CAP_SYS_NICE``
        or an ``rtprio`` limit in ``/etc/security/limits.conf``, as for ros2_control).

    Raises:
        ValueError: ``priority`` outside 0..99.
    """
    if not 0 <= priority <= 99:
        raise ValueError(f"thread priority {priority} is outside 0..99 (0: the normal scheduler)")
    if priority == 0:
        return None
    if not hasattr(os, "SCHED_FIFO"):
        return "this system has no SCHED_FIFO; running on the normal scheduler"
    try:
        _set_every_thread(os.SCHED_FIFO, priority)
    except OSError as e:
        return (
            f"could not enable SCHED_FIFO at priority {priority} ({e.strerror}); running on the "
            "normal scheduler, where other processes can delay the loop past its watchdog. "
            "Grant CAP_SYS_NICE or an rtprio limit (as for ros2_control), or set thread_priority:=0"
        )
    return None


def scheduler_name() -> str:
    """The calling thread's policy and priority, e.g. ``"SCHED_FIFO 50"`` or ``"SCHED_OTHER"``:
    what a run's summary records, so a late tick can be told from a loop that had no priority."""
    if not hasattr(os, "sched_getscheduler"):
        return "unknown"
    policy = os.sched_getscheduler(0)
    names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE") if hasattr(os, n)}
    name = names.get(policy, f"policy {policy}")
    if policy in (getattr(os, "SCHED_FIFO", None), getattr(os, "SCHED_RR", None)):
        return f"{name} {os.sched_getparam(0).sched_priority}"
    return name


def restore_normal_scheduler() -> None:
    """Every thread of this process back on the normal scheduler (``SCHED_OTHER``), as a node
    starts to shut down: the middleware's threads may poll while they wind down, which under
    ``SCHED_FIFO`` (no time slices) can hold a core and the thread they wait for. Does nothing
    where there is no ``SCHED_OTHER``; never raises."""
    if hasattr(os, "SCHED_OTHER"):
        try:
            _set_every_thread(os.SCHED_OTHER, 0)
        except OSError:
            pass


def _set_every_thread(policy: int, priority: int) -> None:
    try:
        threads = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        threads = [0]
    param = os.sched_param(priority)
    for tid in threads:
        try:
            os.sched_setscheduler(tid, policy, param)
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
