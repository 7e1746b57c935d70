#!/usr/bin/env python3
"""Soak: the Python `Sim` and `TactileController` stepped for an hour of control ticks at 1 kHz
(3,600,000 ticks by default), checking that memory stays constant.

Each tick is `TactileController.step` on the simulation's observation, then `Sim.step` with the
command, as a user's loop does. An episode is re-armed (the scene reset with the next seed, the
controller reset) when the attempt fails, or after `--episode` seconds of simulated time (a
lifted object is held until then). Every `--pickle-every` ticks the controller is pickled and unpickled: the
pickled size must not change. RSS (resident set size, from /proc/self/statm, or
resource.getrusage's peak where there is no /proc) is sampled every `--sample-every` ticks.

Reports RSS at the start (after `--warmup` ticks), at the end, its maximum and the growth, the
pickled sizes, the episodes and the tick rate; exits 1 if RSS grew more than `--limit` (10 %)
above the start at any sample after the warm-up, or if the pickled size changed.

    python scripts/soak.py                      # the hour: 3,600,000 ticks
    python scripts/soak.py --ticks 200000       # the short check of tests/python/test_soak.py

Writes nothing (no file, no directory).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time

import numpy as np

import tactile_grasp as tg


def rss_bytes() -> int:
    """The process's resident set size now, bytes."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        # The peak, not the current size (kilobytes on Linux, bytes on macOS): a growth still
        # shows, a shrink does not.
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak if sys.platform == "darwin" else peak * 1024


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=3_600_000, help="control ticks in all")
    p.add_argument("--warmup", type=int, default=100_000, help="ticks before the start RSS")
    p.add_argument("--sample-every", type=int, default=10_000, help="ticks between RSS samples")
    p.add_argument("--pickle-every", type=int, default=100_000, help="ticks between pickles")
    p.add_argument("--episode", type=float, default=30.0, help="longest episode, s simulated")
    p.add_argument("--limit", type=float, default=0.10, help="allowed RSS growth (0.10 = 10 %%)")
    p.add_argument("--scene", default="soda_can", help="bundled object scene")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = p.parse_args(argv)
    if not (args.ticks > args.warmup >= 0 and args.sample_every > 0 and args.pickle_every > 0):
        p.error("need --ticks > --warmup >= 0 and positive --sample-every, --pickle-every")
    if not (args.episode > 0 and args.limit > 0):
        p.error("--episode and --limit must be > 0")
    return args


def soak(args: argparse.Namespace) -> dict:
    rate = 1000
    # A calibrated bias model, as a user's loop would have (a few seconds of free motion).
    data = tg.Sim.collect_free_motion(60.0, seed=1, control_rate_hz=rate)
    model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
    del data
    sim = tg.Sim(args.scene, seed=1, control_rate_hz=rate)
    ctrl = tg.TactileController(model, "default", rate_hz=float(rate))
    seed, episodes, outcomes = 1, 1, {}
    obs = sim.observation
    start_rss = max_rss = end_rss = 0
    samples: list[tuple[int, int]] = []
    pickle_sizes: set[int] = set()
    next_print = args.ticks // 10
    t0 = time.perf_counter()
    for k in range(args.ticks):
        closure = 0.5 * (obs["finger_closure"][0] + obs["finger_closure"][1])
        qd_cmd, finger = ctrl.step(obs["q"], obs["qd"], obs["tau_s"], t=obs["t"], finger_closure=closure)
        obs = sim.step(qd_cmd, finger)
        # A lifted object is held until the episode's end; a failure re-arms at once.
        if (ctrl.is_final and not ctrl.is_holding) or obs["t"] >= args.episode:
            outcomes[ctrl.status] = outcomes.get(ctrl.status, 0) + 1
            while True:
                seed += 1
                try:
                    obs = sim.reset(seed)
                    break
                except tg.SimulationError:
                    continue  # a seed whose start pose is unreachable: the next one
            ctrl.reset()
            episodes += 1
        if (k + 1) % args.pickle_every == 0:
            data = pickle.dumps(ctrl)
            pickle_sizes.add(len(data))
            clone = pickle.loads(data)
            assert clone.t == ctrl.t and clone.status == ctrl.status
            del clone, data
        if (k + 1) % args.sample_every == 0:
            rss = rss_bytes()
            samples.append((k + 1, rss))
            if k + 1 == args.warmup or (args.warmup == 0 and start_rss == 0):
                start_rss = rss
            if k + 1 >= args.warmup:
                max_rss = max(max_rss, rss)
                end_rss = rss
            if k + 1 >= next_print and not args.json:
                next_print += max(args.ticks // 10, 1)
                print(f"  tick {k + 1:>9}: RSS {rss / 2**20:7.1f} MiB, {episodes} episodes", flush=True)
    wall = time.perf_counter() - t0
    if start_rss == 0:  # --warmup not a multiple of --sample-every
        start_rss = next(r for k, r in samples if k >= args.warmup)
    after = [r for k, r in samples if k >= args.warmup]
    growth = (end_rss - start_rss) / start_rss
    max_growth = (max(after) - start_rss) / start_rss
    slope = np.polyfit([k for k, _ in samples if k >= args.warmup], after, 1)[0] if len(after) > 1 else 0.0
    return {
        "ticks": args.ticks,
        "warmup_ticks": args.warmup,
        "rss_start_mib": start_rss / 2**20,
        "rss_end_mib": end_rss / 2**20,
        "rss_max_mib": max_rss / 2**20,
        "growth": growth,
        "max_growth": max_growth,
        "slope_bytes_per_tick": float(slope),
        "limit": args.limit,
        "controller_pickle_bytes": sorted(pickle_sizes),
        "episodes": episodes,
        "outcomes": outcomes,
        "wall_s": wall,
        "ticks_per_s": args.ticks / wall,
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    r = soak(args)
    failures = []
    if r["max_growth"] > args.limit:
        failures.append(f"RSS grew {100 * r['max_growth']:.1f} % after the warm-up (limit {100 * args.limit:.0f} %)")
    if len(r["controller_pickle_bytes"]) > 1:
        failures.append(f"the pickled controller's size changed: {r['controller_pickle_bytes']} bytes")
    if args.json:
        print(json.dumps({**r, "failures": failures}, indent=1))
    else:
        print(
            f"soak: {r['ticks']} ticks ({r['ticks'] / 3.6e6:.2f} h at 1 kHz) in {r['wall_s']:.0f} s "
            f"({r['ticks_per_s']:.0f} ticks/s), {r['episodes']} episodes {r['outcomes']}\n"
            f"  RSS after {r['warmup_ticks']} ticks of warm-up {r['rss_start_mib']:.1f} MiB, "
            f"at the end {r['rss_end_mib']:.1f} MiB, max {r['rss_max_mib']:.1f} MiB: growth "
            f"{100 * r['growth']:+.2f} % (max {100 * r['max_growth']:+.2f} %, limit {100 * args.limit:.0f} %), "
            f"slope {r['slope_bytes_per_tick']:+.2f} B/tick\n"
            f"  pickled controller: {r['controller_pickle_bytes']} bytes"
        )
        for f in failures:
            print(f"FAIL: {f}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
