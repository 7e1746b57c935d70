"""What the ROS 1 live node and the ROS 2 controller node share: the end of a run around one
native :class:`tactile_grasp.LiveLoop` (how it ended, the stop requests, the exit code, the
fail-safe after a broken tick, ``summary.json``), whatever the transport.

:class:`LoopNode` is their base class (:class:`tactile_grasp.ros1.live.LiveNode`,
:class:`tactile_grasp.ros2.controller.ControllerNode`); the transport's parts (publishers,
subscriptions, the timer) stay in the subclasses. Importing this module imports no ROS module.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

#: The controller reached its final state (grasped, or failed: ``summary.json`` says which).
EXIT_FINAL = 0
#: The loop latched a fault: the watchdog, bad joint states, constant efforts, the driver gone.
EXIT_FAULT = 1
#: Refused before the arm moved: bad settings, the driver's parameters or rate, no driver.
EXIT_REFUSED = 2
#: Stopped from outside: the ``~stop`` topic or service, or the time limit.
EXIT_STOPPED = 3
#: Interrupted by SIGINT (128 + 2, the shell's convention).
EXIT_SIGINT = 130
#: Terminated by SIGTERM (128 + 15).
EXIT_SIGTERM = 143

#: The timer's phase: its first deadline falls this long after a joint state's arrival, so each
#: tick acts on a sample about this old rather than one of a random age up to a period. Set
#: once: the driver's clock and the node's both tick at the period, and a slow drift of the
#: phase changes the latency only, never the rate.
TICK_PHASE = 0.002

#: The counts every loop node keeps; a node adds its own after them.
COUNTS = ("ticks", "skipped_late", "commands", "nonzero_commands")


class LoopNode:
    """The transport-free part of a node around one :class:`tactile_grasp.LiveLoop`.

    Every call into the loop and its controller holds :attr:`lock` (the transport's threads
    offer samples, the timer ticks; the native objects refuse a second thread's call rather
    than wait), and what never changes is read once, here. A subclass gives :attr:`signals`
    (an object whose ``received`` is the first SIGINT or SIGTERM, or None), the time limit
    (:meth:`time_limit`), the log (:meth:`log_info`, :meth:`log_error`), the ``std_msgs``
    String constructor (:meth:`string_msg`) and the ``events_pub`` and ``status_pub``
    publishers.
    """

    #: The node's name, for the messages on stderr.
    node_name = "tactile_grasp"

    def __init__(self, loop: Any, signals: Any, counts: Sequence[str]) -> None:
        self.loop = loop
        self.signals = signals
        self.period = loop.period
        self.controller = loop.controller
        self.dof = self.controller.dof
        self.hand_frame = self.controller.arm.tip_link
        self.base_frame = self.controller.arm.base_link
        self.lock = threading.Lock()
        self._stop_request: str | None = None
        self._closed = False
        self._last_arrival: float | None = None
        self.counts = {name: 0 for name in (*COUNTS, *counts)}
        #: The stamp of the first non-zero command (None before one).
        self.first_nonzero_at: float | None = None
        #: How the run ended: "final", "fault", "refused", "stop", "signal" (None while it runs).
        self.end: str | None = None
        #: What ended it: the controller's status, the stop's or the refusal's reason, the signal.
        self.end_detail: str | None = None
        self.signum: int | None = None
        self.error: str | None = None
        #: The loop's latched fault, once :meth:`close` has run.
        self.fault: str | None = None

    # -- the transport's part -------------------------------------------------------------------

    def time_limit(self) -> tuple[float | None, str]:
        """The run's time limit, s (None: none), and how the settings name it."""
        raise NotImplementedError

    def log_info(self, text: str) -> None:
        raise NotImplementedError

    def log_error(self, text: str) -> None:
        raise NotImplementedError

    def string_msg(self, data: str) -> Any:
        """A ``std_msgs`` String holding ``data``."""
        raise NotImplementedError

    events_pub: Any
    status_pub: Any

    # -- the run --------------------------------------------------------------------------------

    def request_stop(self, reason: str) -> None:
        """Stop the arm at the next tick (any thread)."""
        if self._stop_request is None:
            self._stop_request = reason

    def _end(self, end: str, detail: str, signum: int | None = None) -> None:
        """Record how the run ended (the first call wins) and stop the loop unless it is final."""
        if self.end is not None:
            return
        self.end, self.end_detail, self.signum = end, detail, signum
        if end in ("refused", "stop", "signal"):
            with self.lock:
                self.loop.stop(f"{end}: {detail}")

    def _apply_requests(self, elapsed: float) -> None:
        """A signal, a stop request or the time limit stop the loop before this tick."""
        limit, name = self.time_limit()
        if self.signals.received is not None:
            self._end("signal", signal.Signals(self.signals.received).name, signum=self.signals.received)
        elif self._stop_request is not None:
            self._end("stop", self._stop_request)
        elif limit is not None and elapsed >= limit:
            self._end("stop", f"{name} {limit:g} s")

    def _phase(self, start: float, now: float) -> float:
        """The first tick's deadline after ``start`` (monotonic clock): :data:`TICK_PHASE`
        after the last joint state's arrival (``now`` and the arrival on the stamps' clock);
        ``start`` when none has arrived."""
        with self.lock:
            last_arrival = self._last_arrival
        if last_arrival is None:
            return start
        return start + (TICK_PHASE - (now - last_arrival)) % self.period

    def _fail_safe(self, e: BaseException, stream_zeros: Callable[[], None]) -> None:
        """After a tick that raised: record the error as the end, stop the loop, send the zeros."""
        self.error = f"{type(e).__name__}: {e}"
        self.log_error(f"the tick failed, stopping the arm: {self.error}")
        self.end, self.end_detail = "fault", self.error
        try:
            with self.lock:
                self.loop.stop(f"node error: {self.error}")
        finally:
            stream_zeros()

    def _count_sent(self, values: Sequence[float], sent: float, acted: bool) -> None:
        """Count one command sent at ``sent`` (the loop's clock); ``acted``: a tick's command,
        whose send time the loop takes for its latency (the zero tail acts on no sample)."""
        if acted:
            with self.lock:
                self.loop.mark_sent(sent)
        self.counts["commands"] += 1
        if any(v != 0.0 for v in values):
            self.counts["nonzero_commands"] += 1
            if self.first_nonzero_at is None:
                self.first_nonzero_at = sent

    def _take_tick(self, now: float) -> tuple[Any, float, bool, str, str | None, list[tuple[float, str, str]]]:
        """The loop's tick at ``now`` (ROS time; call holding :attr:`lock`): the velocity
        command, the finger target, whether the loop is done, its status, fault and events."""
        velocity, target = self.loop.tick(now)
        return velocity, target, self.loop.done, self.loop.status, self.loop.fault, self.loop.take_events()

    def _end_of_tick(
        self, done: bool, status: str, fault: str | None, events: Sequence[tuple[float, str, str]], stream_zeros: Callable[[], None]
    ) -> bool:
        """Count the tick; when the loop is done, record the end, send the zero tail, publish
        the events and the status and return True."""
        self.counts["ticks"] += 1
        if not done:
            return False
        if self.end is None:
            self._end("fault" if status == "fault" else "final", fault or status)
        stream_zeros()
        self._publish_events(events)
        self._publish_status(status)
        return True

    def _publish_wrenches(self) -> None:
        raise NotImplementedError

    def _publish_tick(self, events: Sequence[tuple[float, str, str]], status: str, last_status: str | None) -> str:
        """A running tick's wrenches, events and (when it changed) status; returns the status."""
        self._publish_wrenches()
        self._publish_events(events)
        if status != last_status:
            self._publish_status(status)
        return status

    def _publish_events(self, events: Sequence[tuple[float, str, str]]) -> None:
        for t, kind, detail in events:
            self.log_info(f"t={t:.3f} s {kind}: {detail}")
            self.events_pub.publish(self.string_msg(json.dumps({"t": t, "kind": kind, "detail": detail})))

    def _publish_status(self, status: str) -> None:
        self.status_pub.publish(self.string_msg(status))

    def close(self) -> dict[str, Any]:
        """Finish the recording and return the loop's summary; later joint states are dropped."""
        with self.lock:
            self._closed = True
            summary: dict[str, Any] = self.loop.finish()
        self.fault = summary["fault"]
        return summary

    def exit_code(self) -> int:
        """The process's exit code for how the run ended, after :meth:`close`."""
        if self.end == "signal":
            return EXIT_SIGINT if self.signum == signal.SIGINT else EXIT_SIGTERM
        if self.end == "refused":
            return EXIT_REFUSED
        if self.end == "fault" or self.fault is not None or self.error is not None:
            return EXIT_FAULT
        if self.end == "stop":
            return EXIT_STOPPED
        return EXIT_FINAL

    def run(self) -> None:
        raise NotImplementedError

    def run_and_report(self, out: Path, head: Mapping[str, Any], tail: Callable[[], Mapping[str, Any]]) -> int:
        """:meth:`run`, then (whatever happened) :meth:`close` and ``out/summary.json``: the
        loop's summary and ``node``: ``head``, how the run ended, the exit code, ``tail()`` and
        the counts. Returns the exit code."""
        try:
            self.run()
        finally:
            summary = self.close()
            code = self.exit_code()
            summary["node"] = {
                **head,
                "end": self.end,
                "end_detail": self.end_detail,
                "error": self.error,
                "exit_code": code,
                **tail(),
                **self.counts,
            }
            write_summary(out, _finite(summary))
            if self.fault is not None:
                print(f"{self.node_name}: fault: {self.fault}", file=sys.stderr)
        return code


def write_summary(out: Path, summary: dict[str, Any]) -> Path:
    """``OUT/summary.json``, written then renamed so that a reader never sees half of it."""
    path = out / "summary.json"
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)
    return path


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value
