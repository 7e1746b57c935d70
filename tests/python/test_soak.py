"""Bounded memory in long runs (issue 34): the controller stepped for minutes of control ticks
without a reset holds constant memory, the simulation's replay log stops at its bound, and
the short version of `scripts/soak.py` (the hour's soak, 200,000 ticks) passes its 10 % check.
Each is bounded in ticks and time.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg

ROOT = Path(__file__).resolve().parents[2]
# Sim's replay log bound (crates/py/src/driven.rs, MAX_REPLAY_COMMANDS).
REPLAY_BOUND = 120_000


def rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


pytestmark = pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs /proc (Linux) for RSS")


def test_a_controller_stepped_200000_ticks_without_reset_holds_its_memory(arm: tg.Arm, home: np.ndarray) -> None:
    # Before: 160 bytes a tick of replay log, 32 MB over these ticks.
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=np.full(6, 0.05)), "default", rate_hz=1000.0)
    g, qd, out = arm.gravity_torques(home), np.zeros(6), np.zeros(6)
    start = time.monotonic()
    for _ in range(20_000):
        ctrl.step_into(home, qd, g, out)
    before = rss()
    for _ in range(180_000):
        ctrl.step_into(home, qd, g, out)
    grown = rss() - before
    assert grown < 2 * 2**20, f"RSS grew {grown} bytes over 180,000 ticks"
    assert len(pickle.dumps(ctrl)) < 8000
    assert time.monotonic() - start < 60


def test_a_sim_past_its_replay_bound_drops_the_log_and_refuses_pickling() -> None:
    sim = tg.Sim(None, start=np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3]))
    still = np.zeros(6)
    start = time.monotonic()
    for _ in range(REPLAY_BOUND):
        sim.step(still)
    assert len(pickle.dumps(sim)) > REPLAY_BOUND * 56  # still picklable at the bound
    before = rss()
    for _ in range(20_000):
        sim.step(still)
    # The log (6.7 MB) is given back, not grown by another 1.1 MB.
    assert rss() - before < 1 * 2**20
    with pytest.raises(tg.SimulationError, match=r"stepped 140000 control periods since its reset.*at most 120000"):
        pickle.dumps(sim)
    sim.reset()
    sim.step(still)
    clone = pickle.loads(pickle.dumps(sim))
    np.testing.assert_array_equal(clone.observation["q"], sim.observation["q"])
    assert time.monotonic() - start < 60


def test_the_short_soak_passes() -> None:
    start = time.monotonic()
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "soak.py"), "--ticks", "200000", "--warmup", "50000", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    import json

    r = json.loads(run.stdout)
    assert r["failures"] == [] and len(r["controller_pickle_bytes"]) == 1
    assert r["max_growth"] <= 0.10 and r["episodes"] >= 3
    assert time.monotonic() - start < 120
