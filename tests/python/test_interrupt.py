"""Ctrl-C stops a long call promptly and cleanly: the Rust loop polls the interpreter's signals
(the GIL released meanwhile), ends at its next control period or epoch, and the call raises
KeyboardInterrupt. Each test interrupts a call that would otherwise run far longer, and checks
the object still works afterwards."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg


@pytest.fixture(autouse=True)
def _python_handles_sigint():
    # Python installs its KeyboardInterrupt handler only when it inherits SIGINT at its default;
    # a shell starts background jobs (`cmd &`) with SIGINT ignored, and then these tests would
    # test nothing but that. Ctrl-C in a terminal is what they are about, so they install it.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _sigint_after(seconds: float) -> threading.Timer:
    # A real SIGINT to this process, as the terminal sends on Ctrl-C; Python's handler runs on the
    # main thread, which is inside the native call.
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_ctrl_c_stops_run_grasp_and_finishes_its_recording(tmp_path: Path) -> None:
    sim = tg.Sim("soda_can_backstop", seed=1)
    ctrl = tg.TactileController(tg.BiasModel.none(6), "default", rate_hz=1000.0)
    # A short run measures this machine's pace: the interrupted run must end long before an
    # uninterrupted one of its length would.
    start = time.perf_counter()
    sim.run_grasp(ctrl, max_time=1.0)
    per_sim_second = time.perf_counter() - start
    timer = _sigint_after(0.3)
    start = time.perf_counter()
    path = tmp_path / "cut.mcap"
    with pytest.raises(KeyboardInterrupt):
        sim.run_grasp(ctrl, max_time=600.0, record=path)
    elapsed = time.perf_counter() - start
    timer.join()
    assert elapsed < 0.1 * 600.0 * per_sim_second, (elapsed, per_sim_second)
    # The recording was finished (summary and index written), so it reads back.
    info = tg.recording_info(path)
    assert info["truncated"] is None and info["topics"]["/wrench/estimated"]["count"] > 0
    # The simulation and the controller are usable again.
    assert sim.run_grasp(ctrl, max_time=0.2)["trace"]["t"].shape[0] > 0


def test_ctrl_c_stops_training_without_a_progress_callback() -> None:
    rng = np.random.default_rng(0)
    n = 20_000
    q = rng.uniform(-1.0, 1.0, (n, 6))
    qd = rng.uniform(-0.5, 0.5, (n, 6))
    tau = 0.1 * np.tanh(qd / 0.01) + 0.01 * q
    start = time.perf_counter()
    tg.BiasModel.train("full-state-mlp", q, qd, tau, epochs=2, batch_size=64)
    per_epoch = (time.perf_counter() - start) / 2
    timer = _sigint_after(0.5)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        tg.BiasModel.train("full-state-mlp", q, qd, tau, epochs=5000, batch_size=64)
    elapsed = time.perf_counter() - start
    timer.join()
    # Stopped within a few epochs of the signal, not after 5000.
    assert elapsed < 0.5 + 0.02 * 5000 * per_epoch, (elapsed, per_epoch)


def test_ctrl_c_stops_a_free_motion_collection() -> None:
    # A short collection measures this machine's pace, as above.
    start = time.perf_counter()
    short = tg.Sim.collect_free_motion(duration=1.0)
    per_sim_second = time.perf_counter() - start
    timer = _sigint_after(0.3)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        tg.Sim.collect_free_motion(duration=1800.0)
    elapsed = time.perf_counter() - start
    timer.join()
    assert elapsed < 0.05 * 1800.0 * per_sim_second, (elapsed, per_sim_second)
    # Nothing is left running or half-set: the next collection is the same as before.
    again = tg.Sim.collect_free_motion(duration=1.0)
    np.testing.assert_array_equal(again["tau"], short["tau"])
