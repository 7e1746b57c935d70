"""tactile_grasp.bench: the benchmark's episodes over executors (inline, a process pool, Ray)
give identical results, and one episode equals the same grasp played by Sim.run_grasp."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from pathlib import Path
from typing import Any

import pytest

import tactile_grasp as tg
from tactile_grasp import bench

# Two scenes, two seeds, two configurations: 8 short episodes at 100 Hz.
SETTINGS: dict[str, Any] = {
    "objects": ["soda_can", "soda_can_backstop"],
    "trials": 2,
    "rules": ["latched"],
    "conditions": ["near", "no-tare"],
    "rates": [100],
    "max_time": 8.0,
}


@pytest.fixture(scope="module")
def inline() -> list[dict[str, Any]]:
    return bench.run([tg.BiasModel.none()], **SETTINGS)


def test_the_sweep_has_the_command_lines_order_and_fields(inline: list[dict[str, Any]]) -> None:
    assert [(e["cell"], e["object"], e["seed"]) for e in inline] == [
        (c, o, s) for c in (0, 1) for o in ("soda_can", "soda_can_backstop") for s in (0, 1)
    ]
    for e in inline:
        assert e.keys() == {"cell", "object", "category", "seed", "final_status", "outcome"}
        assert e["category"] in ("attainable", "hard")
        assert isinstance(e["outcome"]["success"], bool)
    # the conditions differ (the tare), so the episodes of the two cells do
    assert [e["outcome"] for e in inline[:4]] != [e["outcome"] for e in inline[4:]]


def test_an_episode_equals_run_grasp(inline: list[dict[str, Any]]) -> None:
    ctrl = tg.TactileController(tg.BiasModel.none(), "default", rate_hz=100.0)
    run = tg.Sim("soda_can_backstop", control_rate_hz=100).run_grasp(ctrl, seed=1, max_time=8.0)
    episode = next(e for e in inline if e["cell"] == 0 and e["object"] == "soda_can_backstop" and e["seed"] == 1)
    assert episode["outcome"] == run["outcome"]
    assert episode["final_status"] == run["final_status"]


def test_a_process_pool_gives_the_inline_results(inline: list[dict[str, Any]]) -> None:
    # spawn, not fork: a forked child of a process with Rust threads (rayon) may hang.
    with concurrent.futures.ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert bench.run([tg.BiasModel.none()], executor=pool, **SETTINGS) == inline


def test_the_bundled_set_and_set_files(tmp_path: Path) -> None:
    eps = bench.episodes(None, trials=1)
    names = [scene[0] for scene, _ in eps]
    assert "soda_can" in names and len(names) == len(set(names))
    assert all(scene[1] is None for scene, _ in eps)  # bundled scenes travel by name
    repo_objects = Path(__file__).parents[2] / "crates" / "sim" / "data" / "objects"
    (tmp_path / "odd.toml").write_text(
        (repo_objects / "soda_can.toml").read_text().replace('name = "soda_can"', 'name = "odd_can"')
    )
    (tmp_path / "set.toml").write_text('name = "mine"\n[[entry]]\nobject = "odd.toml"\ncount = 2\nseed = 7\n')
    eps = bench.episodes(tmp_path / "set.toml")
    assert [seed for _, seed in eps] == [7, 8]
    scene = eps[0][0]
    assert scene[0] is None and scene[1] is not None and "odd_can" in scene[1]  # as TOML text


def test_bad_settings_raise_input_errors() -> None:
    with pytest.raises(tg.InputError, match="rule"):
        bench.run([tg.BiasModel.none()], **{**SETTINGS, "rules": ["sometimes"]})
    with pytest.raises(tg.InputError, match="condition"):
        bench.run([tg.BiasModel.none()], **{**SETTINGS, "conditions": ["sideways"]})
    with pytest.raises(tg.InputError, match="calibration"):
        bench.run(["magic"], **SETTINGS)


def test_ray_gives_the_inline_results(inline: list[dict[str, Any]]) -> None:
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert bench.run([tg.BiasModel.none()], executor=bench.RayExecutor(), **SETTINGS) == inline
    finally:
        ray.shutdown()
