"""tactile_grasp.run_demo and run_bench: the command line's demo and bench from Python write the
same files and return what they wrote; an unreachable start is a result, not an abort."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

import tactile_grasp as tg
from tactile_grasp import bench

REPO_OBJECTS = Path(__file__).parents[2] / "crates" / "sim" / "data" / "objects"

# The soda can 0.5 m straight in front of the base: its own start is reachable, 9 cm farther out
# (the `far` condition) is not (crates/app/tests/unreachable_start.rs).
EDGE_PLACEMENT = "\n[placement]\nx = 0.5\ny = 0.0\n"

# One latched episode per scene at 100 Hz, 2 s long: seconds, not minutes.
SETTINGS: dict[str, Any] = {
    "rules": ["latched"],
    "conditions": ["near", "far"],
    "rates": [100],
    "max_time": 2.0,
}


def edge_set(folder: Path) -> Path:
    can = (REPO_OBJECTS / "soda_can.toml").read_text()
    (folder / "can.toml").write_text(can)
    (folder / "edge.toml").write_text(can.replace('name = "soda_can"', 'name = "can_at_the_edge"') + EDGE_PLACEMENT)
    set_file = folder / "set.toml"
    set_file.write_text(
        'name = "edge"\n[[entry]]\nobject = "can.toml"\ncount = 1\nseed = 0\n'
        '[[entry]]\nobject = "edge.toml"\ncount = 1\nseed = 0\n'
    )
    return set_file


def test_a_quick_demo_writes_and_returns_its_summary(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    summary = tg.run_demo(out, quick=True, rate_hz=100, collect_seconds=8.0, epochs=2)
    assert summary == json.loads((out / "summary.json").read_text())
    # every kind trained and scored beside the oracle; the grasp used a learned one
    kinds = [m["kind"] for m in summary["calibration"]["all_models"]]
    assert kinds == ["none", "model-based", "paper-mlp", "full-state-mlp", "residual-mlp", "oracle"]
    assert summary["calibration"]["model"] in ("paper-mlp", "full-state-mlp", "residual-mlp")
    assert summary["grasp"]["object"] == "soda_can_backstop" and summary["grasp"]["rate_hz"] == 100
    # the wheel draws no figures, and the summary lists what was written
    assert not any(f.endswith(".svg") for f in summary["files"])
    assert all((out / f).is_file() for f in summary["files"])
    assert "run.mcap" in summary["files"] and (out / "report.md").read_text().startswith("# tactile-grasp")
    # the folder is the demo's: a bench never mixes its files into it
    with pytest.raises(tg.InputError, match="`demo` run"):
        tg.run_bench(out, calibrations=["oracle"], **SETTINGS)


def test_a_tiny_bench_reports_the_unreachable_start_and_plays_the_rest(tmp_path: Path) -> None:
    set_file = edge_set(tmp_path)
    models = tmp_path / "no-models"  # the kind "none" needs no file: nothing is trained
    models.mkdir()
    out = tmp_path / "bench"
    result = tg.run_bench(out, objects=set_file, calibrations=["none"], models=models, **SETTINGS)

    assert (result["set"], result["episodes_per_cell"]) == ("edge", 2)
    on_disk = json.loads((out / "bench.json").read_text())
    assert on_disk == {k: v for k, v in result.items() if k != "markdown"}
    assert (out / "bench.md").read_text() == result["markdown"]
    assert "## Could not start" in result["markdown"]

    statuses = [(e["cell"], e["object"], "outcome" in e) for e in result["episodes"]]
    assert statuses == [(0, "soda_can", True), (0, "can_at_the_edge", True), (1, "soda_can", True), (1, "can_at_the_edge", False)]
    unstarted = result["episodes"][3]
    assert unstarted["final_status"] == "cannot start"
    assert "no start configuration" in unstarted["cannot_start"]
    assert result["cannot_start"] == [
        {"object": "can_at_the_edge", "condition": "far", "seeds": [0], "reason": unstarted["cannot_start"]}
    ]
    far = next(r for r in result["rows"] if r["condition"] == "far" and r["object"] == "can_at_the_edge")
    assert (far["trials"], far["cannot_start"]) == (0, 1)

    # The per-episode sweep of tactile_grasp.bench plays the same episodes, float for float.
    swept = bench.run([tg.BiasModel.none()], objects=set_file, **SETTINGS)
    assert swept == result["episodes"]


def test_bad_workflow_arguments_raise_input_errors(tmp_path: Path) -> None:
    with pytest.raises(tg.InputError, match="rule"):
        tg.run_demo(tmp_path / "d", quick=True, rule="sometimes")
    with pytest.raises(tg.InputError, match="calibrations"):
        tg.run_bench(calibrations=["magic"], **SETTINGS)
    with pytest.raises(tg.InputError, match="condition"):
        tg.run_bench(calibrations=["oracle"], **{**SETTINGS, "conditions": ["sideways"]})
