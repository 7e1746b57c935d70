"""The grasp benchmark as a sweep over any :class:`concurrent.futures.Executor`.

:func:`run` plays the episodes of the command line's ``tactile-grasp bench``: every
configuration (calibration x closing rule x start condition x z-rotation law x control rate, in
that nesting order, as the command line builds its cells) on every (object, seed) episode of an
object set. Each episode is one task: the native ``_bench_episode`` plays it with the same Rust
function as the command line (``tg_app::bench::bench_episode``), so the results are
the ``"episodes"`` of its ``bench.json``, equal float for float (an episode whose start cannot be
reached has ``final_status`` ``"cannot start"`` and the reason under ``cannot_start`` in place of
``outcome``). :func:`tactile_grasp.run_bench` is the whole command instead: the episodes played in
parallel in Rust, with the tables of ``bench.json`` and ``bench.md``. By default the tasks run inline;
any executor distributes them (a ``ProcessPoolExecutor``, or Ray as below), because a task is
plain picklable data (the bias model travels as its safetensors bytes, a scene by name or as its
TOML text).

Example (three episodes, one configuration, inline)::

    import tactile_grasp as tg
    from tactile_grasp import bench
    episodes = bench.run([tg.BiasModel.none()], rules=["latched"], conditions=["near"],
                         rates=[100], trials=1, objects=["soda_can", "soda_can_heavy"])

With Ray (``pip install "tactile-grasp[ray]"``), an executor backed by Ray tasks::

    import ray
    from tactile_grasp.bench import RayExecutor
    ray.init()
    episodes = bench.run(models, executor=RayExecutor())
"""

from __future__ import annotations

import concurrent.futures
import os
from collections.abc import Callable, Sequence
from typing import Any

from tactile_grasp._native import BiasModel, ControllerParams, _bench_episode, _bench_set

__all__ = ["RayExecutor", "episodes", "play_task", "run", "tasks"]

Scene = tuple[str | None, str | None, str | None]
Task = tuple[Any, ...]


def episodes(objects: str | os.PathLike[str] | Sequence[str] | None = None,
             trials: int | None = None) -> list[tuple[Scene, int]]:
    """The (scene, seed) episodes of an object set.

    ``objects`` is an object set file (``crates/sim/data/objects/bench.toml`` layout), None for the bundled
    ``bench`` set (the command line's default), or a list of bundled scene names (``trials``
    episodes each, seeds 0, 1, ...). ``trials`` overrides the set's counts, as ``--trials``."""
    if objects is None or (isinstance(objects, (str, os.PathLike)) and not _is_name(objects)):
        _, eps = _bench_set(None if objects is None else os.fspath(objects), trials)
        return list(eps)
    names = [objects] if isinstance(objects, str) else list(objects)
    n = 1 if trials is None else trials
    return [((name, None, None), seed) for name in names for seed in range(n)]


def _is_name(objects: str | os.PathLike[str]) -> bool:
    s = os.fspath(objects)
    return not (s.endswith(".toml") or os.sep in s)


def tasks(
    calibrations: Sequence[BiasModel | str],
    *,
    objects: str | os.PathLike[str] | Sequence[str] | None = None,
    trials: int | None = None,
    rules: Sequence[str] = ("regulated", "latched"),
    conditions: Sequence[str] = ("near", "no-tare", "far"),
    z_laws: Sequence[str] = ("corrected",),
    rates: Sequence[int] = (1000, 100),
    params: ControllerParams | str = "default",
    max_time: float = 70.0,
) -> list[Task]:
    """The sweep's tasks in the command line's order ((cell, episode), cells nested as
    calibration, rule, condition, z law, rate): arguments of :func:`play_task`. The defaults are
    the command line's."""
    base = params if isinstance(params, ControllerParams) else _params(params)
    cells = [
        (cal, rule, cond, law, rate)
        for cal in calibrations
        for rule in rules
        for cond in conditions
        for law in z_laws
        for rate in rates
    ]
    eps = episodes(objects, trials)
    return [
        (c, cal, rule, cond, law, int(rate), scene, seed, base, float(max_time))
        for c, (cal, rule, cond, law, rate) in enumerate(cells)
        for scene, seed in eps
    ]


def _params(name: str) -> ControllerParams:
    if name.endswith(".toml") or os.sep in name:
        return ControllerParams.from_toml(name)
    return ControllerParams.named(name)


def play_task(task: Task) -> dict[str, Any]:
    """Plays one task of :func:`tasks` (a module-level function, so executors can pickle it)."""
    return _bench_episode(*task)


def run(
    calibrations: Sequence[BiasModel | str],
    *,
    executor: concurrent.futures.Executor | None = None,
    on_done: Callable[[dict[str, Any]], object] | None = None,
    **settings: Any,
) -> list[dict[str, Any]]:
    """Plays the benchmark and returns every episode (a dict: ``cell``, ``object``,
    ``category``, ``seed``, ``final_status``, ``outcome``) in (cell, episode) order, as the
    command line's ``bench.json``.

    ``calibrations`` are ``BiasModel`` s and/or ``"oracle"`` (the simulated sensor's exact
    bias); ``settings`` are those of :func:`tasks` (objects, trials, rules, conditions, z_laws,
    rates, params, max_time). ``executor`` runs the episodes (default: one after the other in
    this thread, each with the GIL released); ``on_done(episode)`` is called as each finishes.
    The first failing episode's error is raised."""
    work = tasks(calibrations, **settings)
    if executor is None:
        results = []
        for t in work:
            results.append(play_task(t))
            if on_done is not None:
                on_done(results[-1])
        return results
    futures = [executor.submit(play_task, t) for t in work]
    if on_done is not None:
        for f in concurrent.futures.as_completed(futures):
            on_done(f.result())
    return [f.result() for f in futures]


class RayExecutor(concurrent.futures.Executor):
    """A :class:`concurrent.futures.Executor` whose tasks are Ray tasks (one CPU each by
    default): ``bench.run(models, executor=RayExecutor())`` spreads a sweep over a Ray cluster.
    Call ``ray.init(...)`` first. ``options`` go to ``ray.remote`` (e.g. ``num_cpus=1``)."""

    def __init__(self, **options: Any) -> None:
        import ray  # optional: pip install "tactile-grasp[ray]"

        self._ray = ray
        self._options = options or {"num_cpus": 1}
        self._remote: dict[Callable[..., Any], Any] = {}

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> concurrent.futures.Future[Any]:
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = self._ray.remote(**self._options)(fn)
        future: concurrent.futures.Future[Any] = remote.remote(*args, **kwargs).future()
        return future

