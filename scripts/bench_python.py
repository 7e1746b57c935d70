#!/usr/bin/env python3
"""Per-call cost of the Python bindings, and simulation steps per second (single and batched).

Run it in a virtual environment where the package is installed (scripts/test-python.sh leaves
one in target/py-venv):

    target/py-venv/bin/python scripts/bench_python.py            # markdown table on stdout
    target/py-venv/bin/python scripts/bench_python.py --quick    # fewer repeats
    target/py-venv/bin/python scripts/bench_python.py --tick     # only the controller's step rows

Instructions per `step` (repeatable, unlike times on a loaded machine): `--loop N [--wrapped]`
only makes N model-free steps; run it under valgrind for two N and divide the difference:

    valgrind --tool=callgrind --callgrind-out-file=/dev/null target/py-venv/bin/python \
        scripts/bench_python.py --loop 1000      # and --loop 6000: (Ir(6000) - Ir(1000)) / 5000

Each per-call figure is the median over `repeats` timing runs of the mean time per call in a run
of `number` calls (timeit, garbage collector off). Python references measured in the same run
(an empty function call, numpy's `q + 1.0`) put the figures in scale. This is a benchmark, not
a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import timeit
from collections.abc import Callable

import numpy as np

import tactile_grasp as tg
from tactile_grasp import _boundary

HOME = np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233])


def per_call(fn: Callable[[], object], number: int, repeats: int) -> tuple[float, float]:
    """(median, min) seconds per call."""
    runs = timeit.repeat(fn, number=number, repeat=repeats)
    per = [r / number for r in runs]
    return statistics.median(per), min(per)


def fmt_time(s: float) -> str:
    return f"{s * 1e9:,.0f} ns" if s < 1e-5 else f"{s * 1e6:,.1f} us"


def loop(n: int, wrapped: bool) -> None:
    """`n` model-free steps of an arm standing still, times advancing (no fault)."""
    q, zeros = HOME.copy(), np.zeros(6)
    tau = tg.Arm.mico().gravity_torques(q)
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=np.full(6, 0.05)), "default", rate_hz=1000.0)
    step = _boundary._wrap(tg.TactileController.step) if wrapped else tg.TactileController.step
    for i in range(n):
        step(ctrl, q, zeros, tau, t=i * 1e-3)


def print_rows(rows: list[tuple[str, float, float]]) -> None:
    print(f"## Python per-call cost ({platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}, tactile_grasp {tg.__version__}, {platform.machine()})\n")
    print("| call | median | min |")
    print("|---|---|---|")
    for name, med, lo in rows:
        print(f"| {name} | {fmt_time(med)} | {fmt_time(lo)} |")


def add_live(add: Callable[..., None], tau: np.ndarray) -> None:
    """The live node's per-period calls on a `LiveLoop` (bias none, the arm still, no effort
    check): a joint state of the 6 arm joints and 2 fingers offered as rospy hands it over
    (tuples), the tick, the sent mark; and the three in one period."""
    names = tuple(tg.Arm.mico().joint_names) + ("finger_1", "finger_2")
    position = tuple(HOME) + (0.0, 0.0)
    velocity = (0.0,) * 8
    effort = tuple(tau) + (0.0, 0.0)
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=np.full(6, 0.05)), "default", rate_hz=100.0)
    live = tg.LiveLoop(ctrl, finger_joints=["finger_1", "finger_2"], effort_check_time=0.0)
    clock = iter(np.arange(100_000_000) * 1e-2)

    def period() -> object:
        stamp = next(clock)
        live.offer_joint_state(stamp, names, position, velocity, effort, stamp)
        command = live.tick(stamp)
        live.mark_sent(stamp)
        return command

    add("LiveLoop: offer_joint_state + tick + mark_sent, 6 joints + 2 fingers (incl. next(clock))", period)
    assert live.fault is None, live.fault


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (noisier)")
    ap.add_argument("--tick", action="store_true", help="only the references and the controller's step rows")
    ap.add_argument("--live", action="store_true", help="only the references and LiveLoop's rows")
    ap.add_argument("--loop", type=int, metavar="N", help="only N model-free steps (for valgrind)")
    ap.add_argument("--wrapped", action="store_true", help="with --loop: through the Python error wrapper")
    args = ap.parse_args()
    if args.loop is not None:
        loop(args.loop, args.wrapped)
        return
    repeats = 7 if args.quick else 25
    n_fast = 20_000 if args.quick else 50_000

    arm = tg.Arm.mico()
    q = HOME.copy()
    zeros = np.zeros(6)
    tau = arm.gravity_torques(q)

    def noop() -> None:
        pass

    rows: list[tuple[str, float, float]] = []

    def add(name: str, fn: Callable[[], object], number: int = n_fast) -> None:
        med, lo = per_call(fn, number, repeats)
        rows.append((name, med, lo))

    # The controller's rows are timed side by side: each round times every one of them once, so
    # that a change of the machine's load during the run reaches them all alike. Each timing run
    # starts from `reset()`: a controller keeps every sample since its reset (for pickling), and
    # one never reset would time the growth of that log over millions of ticks instead of the
    # tick (a run is `n_fast` ticks, 50 s of an attempt at 1 kHz).
    side_by_side: list[tuple[str, Callable[[], object], Callable[[], object]]] = []

    def add_side_by_side() -> None:
        per: dict[str, list[float]] = {name: [] for name, _, _ in side_by_side}
        for _ in range(repeats):
            for name, fn, reset in side_by_side:
                reset()
                per[name].append(timeit.timeit(fn, number=n_fast) / n_fast)
        rows.extend((name, statistics.median(v), min(v)) for name, v in per.items())

    add("Python: empty function call (reference)", noop)
    add("numpy: q + 1.0 (reference)", lambda: q + 1.0)
    if args.live:
        add_live(add, tau)
        print_rows(rows)
        print(f"\n(`{' '.join(sys.argv)}`)")
        return
    if not args.tick:
        add("Arm.forward(q) -> 4x4", lambda: arm.forward(q))
        add("Arm.jacobian(q) -> 6x6", lambda: arm.jacobian(q))
        add("Arm.jacobian(q, frame='hand')", lambda: arm.jacobian(q, frame="hand"))
        add("Arm.gravity_torques(q)", lambda: arm.gravity_torques(q))
        add("Arm.wrench_from_torques(q, tau)", lambda: arm.wrench_from_torques(q, tau))

    data = tg.Sim.collect_free_motion(20.0, seed=0)
    models = {
        "none": tg.BiasModel.none(residual_std=np.full(6, 0.05)),
        "model-based": tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"]),
        "paper-mlp": tg.BiasModel.train("paper-mlp", data["q"], data["qd"], data["tau"], epochs=1, block_len=500),
        # The demo's residual model has the same size (baseline plus five members); one epoch is
        # enough for a timing, which does not depend on the weights.
        "residual-mlp": tg.BiasModel.train(
            "residual-mlp", data["q"], data["qd"], data["tau"], epochs=1, block_len=500
        ),
    }
    for kind, model in models.items():
        ctrl = tg.TactileController(model, "default", rate_hz=1000.0)
        # Explicit times keep the controller out of its stale-input fault over long runs.
        clock = iter(np.arange(10_000_000) * 1e-3)

        def step(ctrl: tg.TactileController = ctrl, clock=clock) -> object:  # noqa: ANN001
            return ctrl.step(q, zeros, tau, t=next(clock))

        side_by_side.append((f"TactileController.step, bias '{kind}' (incl. next(clock))", step, ctrl.reset))
        out = np.zeros(6)

        def step_into(ctrl: tg.TactileController = ctrl, clock=clock, out=out) -> object:  # noqa: ANN001
            return ctrl.step_into(q, zeros, tau, out, t=next(clock))

        side_by_side.append(
            (f"TactileController.step_into, bias '{kind}' (incl. next(clock))", step_into, ctrl.reset)
        )
        # The same call through the package's error-mapping wrapper (tactile_grasp/_boundary.py),
        # which `step` had before it bound its own call (_boundary.SELF_CHECKED): what the
        # wrapper's Python frame costs.
        wrapped = _boundary._wrap(tg.TactileController.step)

        def step_wrapped(ctrl: tg.TactileController = ctrl, clock=clock, wrapped=wrapped) -> object:  # noqa: ANN001
            return wrapped(ctrl, q, zeros, tau, t=next(clock))

        side_by_side.append(
            (
                f"  the same step through the Python error wrapper (as before), bias '{kind}'",
                step_wrapped,
                ctrl.reset,
            )
        )
    side_by_side.append(("  next(clock) alone (subtract)", lambda it=iter(range(10**9)): next(it), noop))
    add_side_by_side()
    if not args.tick:
        add("BiasModel.predict(q, qd), paper-mlp", lambda: models["paper-mlp"].predict(q, zeros))

    print_rows(rows)

    if args.tick:
        print(f"\n(`{' '.join(sys.argv)}`)")
        return
    # Environment steps per second.
    env_rows: list[tuple[str, float]] = []
    steps = 200 if args.quick else 1000
    for rate in (1000, 100):
        sim = tg.Sim("soda_can", seed=1, control_rate_hz=rate)
        cmd = np.zeros(6)
        med, _ = per_call(lambda: sim.step(cmd), steps // (rate // 100 if rate == 1000 else 10) or 1, 3)
        env_rows.append((f"Sim.step at {rate} Hz ({1000 // rate} physics steps)", 1.0 / med))
    for n in (2, 4, 8):
        batch = tg.SimBatch(n, "soda_can", seed=1, control_rate_hz=1000)
        cmds = np.zeros((n, 6))
        med, _ = per_call(lambda: batch.step(cmds), max(steps // 10, 10), 3)
        env_rows.append((f"SimBatch({n}).step at 1000 Hz: env-steps/s", n / med))
    try:
        import gymnasium as gym

        import tactile_grasp.env  # noqa: F401

        env = gym.make("tactile_grasp/Grasp-v0", control_rate_hz=1000)
        env.reset(seed=0)
        action = np.zeros(7, dtype=np.float32)
        med, _ = per_call(lambda: env.step(action), max(steps // 10, 10), 3)
        env_rows.append(("gym.make('tactile_grasp/Grasp-v0', control_rate_hz=1000).step", 1.0 / med))
    except ImportError:
        pass
    print("\n## Simulation steps per second (wall clock)\n")
    print("| what | steps/s |")
    print("|---|---|")
    for name, rate in env_rows:
        print(f"| {name} | {rate:,.0f} |")
    print(f"\n(`{' '.join(sys.argv)}`)")


if __name__ == "__main__":
    main()
