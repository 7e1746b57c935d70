#!/usr/bin/env python3
"""The attainable scenes through ROS 1 against the same grasps played in-process.

For each attainable scene of the bundled benchmark set (`category = "attainable"` in
`crates/sim/data/objects/`) and each of its first N benchmark seeds, the grasp is played twice
with the same model and parameters:

- through ROS: a fresh `rosmaster` on 127.0.0.1, the simulated kinova-ros driver
  (`python -m tactile_grasp.ros1 sim-driver`) and the live node (`... live`) as separate
  processes, graded with `tactile_grasp.grade_live` from the driver's truth and the node's
  summary and recording;
- in-process: `tactile_grasp.Sim(scene, seed, control_rate_hz=100).run_grasp(controller)`.

It prints, per scene, the tactile successes through ROS and in-process and the false contacts,
and writes `OUT/scenes.json` (every episode, both ways). Several episodes run at once
(`--jobs`), each under its own master.

    python scripts/ros1_scenes.py --seeds 3 --out tactile-grasp-out/ros1-scenes

`--load N` runs N busy Python processes meanwhile (the loaded-machine timing of
docs/PERFORMANCE.md); the loop's timing (tick period, its jitter, the latency from a joint
state's stamp to its command) is printed over every episode through ROS.

Without `--model` it trains the physics baseline (`model-based`) on 20 s of simulated free
motion (seed 0) and saves it in OUT. `--params` and `--rule` are the node's (the bundled
parameters and the demo's `regulated` rule by default). Exit code 0 when every scene is within
one tactile success of the in-process run and no episode through ROS has a false contact, 1
otherwise, 2 when ROS 1 is missing.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import signal
import subprocess
import sys
import re
import time
from pathlib import Path
from typing import Any

import tactile_grasp as tg
from tactile_grasp import bench
from tactile_grasp.ros1 import live
from tactile_grasp.ros1.harness import RosMaster, ros1_available

OBJECTS = Path(__file__).resolve().parents[1] / "crates" / "sim" / "data" / "objects"
#: Wall-clock bound of one episode through ROS (the bench's 70 s grasp bound, plus start-up).
EPISODE_TIMEOUT = 100.0
MAX_TIME = 70.0
#: How long the driver runs on after the node's exit: the arm holds the can at zero velocity
#: with the fingers closed, as a real arm does, and the truth's success (the can 5 cm up for
#: 2 s) sees the end of a hold that began during the lift. In-process the episode ends at the
#: controller's final state, the step in which the simulation's hold test also passes; through
#: ROS the can was 5 cm up only 1.2-1.5 s before the node's final state in three of five scenes
#: (measured 2026-12-25), and stopping the driver with the node graded those lifts as drops.
HOLD_AFTER_EXIT = 2.5


def attainable_scenes() -> list[str]:
    """The bundled scenes whose category is "attainable", in the benchmark set's order."""
    names = []
    for (name, _, _), _seed in bench.episodes(None, trials=1):
        assert name is not None
        category = re.search(r'^category\s*=\s*"(\w+)"', (OBJECTS / f"{name}.toml").read_text(), re.M)
        if category is not None and category.group(1) == "attainable":
            names.append(name)
    return names


def through_ros(scene: str, seed: int, model: Path, params: Path, folder: Path) -> dict[str, Any]:
    """One episode through ROS under its own master; the graded outcome and the node's end."""
    folder.mkdir(parents=True)
    with RosMaster(root=folder / "ros") as master:
        driver = master.spawn(
            [
                "sim-driver",
                "--object",
                scene,
                "--seed",
                str(seed),
                "--truth",
                str(folder / "truth.json"),
                "--ready-file",
                str(folder / "driver.ready"),
            ],
            name="driver",
        )
        driver.wait_for_file(folder / "driver.ready", timeout=60.0)
        node = master.spawn(
            [
                "live",
                "--model",
                str(model),
                "--params",
                str(params),
                "--rule",
                "params",
                "--out",
                str(folder / "out"),
                "--max-time",
                str(MAX_TIME),
            ],
            name="node",
        )
        code = node.wait(EPISODE_TIMEOUT)
        time.sleep(HOLD_AFTER_EXIT)
        driver.signal(signal.SIGTERM)
        driver.wait(20.0)
        truth = json.loads((folder / "truth.json").read_text())
        summary = json.loads((folder / "out" / "summary.json").read_text())
    try:
        outcome = tg.grade_live(truth, summary, folder / "out" / "run.mcap")
        ungraded = None
    except tg.InputError as e:
        # A run that faulted before the controller's first tick has no estimate to grade: no
        # tactile success, and no contact it could have felt falsely.
        if summary["fault"] is None:
            raise
        outcome, ungraded = {"tactile_success": False, "false_contact": False}, str(e)
    return {
        "exit_code": code,
        "final_status": summary["grasp"].get("final_status"),
        "fault": summary["fault"],
        "loop": summary["loop"],
        "skipped_late": summary["node"]["skipped_late"],
        # Periods the simulated driver missed (its work or wake-up took over 10 ms): 20 ms
        # without a joint state, the watchdog's fault.
        "driver_overruns": truth.get("driver", {}).get("overruns"),
        "outcome": outcome,
        "ungraded": ungraded,
    }


def in_process(scene: str, seed: int, model: tg.BiasModel, params: tg.ControllerParams) -> dict[str, Any]:
    controller = tg.TactileController(model, params, rate_hz=100.0)
    run = tg.Sim(scene, seed=seed, control_rate_hz=100).run_grasp(controller, max_time=MAX_TIME)
    return {"final_status": run["final_status"], "outcome": run["outcome"]}


def table(episodes: list[dict[str, Any]], scenes: list[str]) -> tuple[str, bool]:
    """The per-scene table (Markdown) and whether every scene passes."""
    lines = [
        "| scene | episodes | tactile success, ROS / in-process | false contacts, ROS / in-process "
        "| faults through ROS | driver overruns |",
        "|---|---|---|---|---|---|",
    ]
    ok = True
    for scene in scenes:
        mine = [e for e in episodes if e["scene"] == scene]
        ros = sum(bool(e["ros"]["outcome"]["tactile_success"]) for e in mine)
        sim = sum(bool(e["in_process"]["outcome"]["tactile_success"]) for e in mine)
        false_ros = sum(bool(e["ros"]["outcome"]["false_contact"]) for e in mine)
        false_sim = sum(bool(e["in_process"]["outcome"]["false_contact"]) for e in mine)
        faults = sum(e["ros"]["fault"] is not None for e in mine)
        overruns = sum(e["ros"]["driver_overruns"] or 0 for e in mine)
        ok &= abs(ros - sim) <= 1 and false_ros == 0
        counts = f"{ros} / {sim} | {false_ros} / {false_sim} | {faults} | {overruns}"
        lines.append(f"| {scene} | {len(mine)} | {counts} |")
    return "\n".join(lines), ok


def timing(episodes: list[dict[str, Any]]) -> str:
    """The loop's timing over the episodes through ROS: the median of their p50s, the largest of
    their p99s and maxima, ms."""
    lines = ["| over the episodes through ROS | p50 (median) | p99 (largest) | max |", "|---|---|---|---|"]
    rows = (
        ("period_ms", "tick period"),
        ("jitter_ms", "period jitter"),
        ("latency_ms", "latency stamp to command"),
    )
    for key, label in rows:
        stats = [e["ros"]["loop"][key] for e in episodes if e["ros"]["loop"][key]["p50"] is not None]
        if not stats:
            continue
        p50 = sorted(s["p50"] for s in stats)[len(stats) // 2]
        p99, top = max(s["p99"] for s in stats), max(s["max"] for s in stats)
        lines.append(f"| {label} | {p50:.2f} ms | {p99:.2f} ms | {top:.2f} ms |")
    skipped = sum(e["ros"]["skipped_late"] for e in episodes)
    ticks = sum(e["ros"]["loop"]["ticks"] for e in episodes)
    lines.append(f"\n{ticks} ticks, {skipped} skipped late")
    return "\n".join(lines)


def run_through_ros(episodes: list[dict[str, Any]], model: Path, params: Path, out: Path, jobs: int) -> None:
    """Each episode's ROS half (``episode["ros"]``), ``jobs`` at once."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = [
            pool.submit(through_ros, e["scene"], e["seed"], model, params, out / f"{e['scene']}-{e['seed']}")
            for e in episodes
        ]
        for episode, future in zip(episodes, futures):
            episode["ros"] = future.result()
            print(
                f"{episode['scene']} seed {episode['seed']}: ROS {episode['ros']['final_status']} "
                f"(exit {episode['ros']['exit_code']}), in-process {episode['in_process']['final_status']}",
                file=sys.stderr,
            )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3, help="benchmark seeds per scene (default 3)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (new or empty)")
    parser.add_argument("--model", type=Path, help="a trained bias model (default: trained here)")
    parser.add_argument("--params", default="default", help="controller parameters: a bundled name or a TOML file")
    parser.add_argument("--rule", default="regulated", choices=live.RULES, help="the closing rule (as the node's)")
    parser.add_argument("--jobs", type=int, default=2, help="episodes through ROS at once (default 2)")
    parser.add_argument("--scenes", nargs="*", help="only these scenes (default: every attainable one)")
    parser.add_argument("--load", type=int, default=0, help="busy Python processes meanwhile (default 0)")
    args = parser.parse_args()

    available, reason = ros1_available()
    if not available:
        print(f"ros1_scenes: {reason}", file=sys.stderr)
        return 2
    if args.out.exists() and any(args.out.iterdir()):
        print(f"ros1_scenes: --out {args.out} is not empty", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    args.out = args.out.resolve()
    start = time.monotonic()

    if args.model is None:
        data = tg.Sim.collect_free_motion(20.0, seed=0)
        model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])
        model_path = args.out / "model.safetensors"
        model.save(model_path)
    else:
        model, model_path = tg.BiasModel.load(args.model), args.model.resolve()
    params = live.resolve_params(args.params, args.rule)
    # The node gets the resolved set as a file, by absolute path (its working folder is its log's).
    params_path = args.out / "params.toml"
    params.save(params_path)

    scenes = args.scenes or attainable_scenes()
    every = bench.episodes(None, trials=args.seeds)
    pairs = [(name, seed) for (name, _, _), seed in every if name is not None and name in scenes]
    episodes: list[dict[str, Any]] = [
        {"scene": name, "seed": seed, "in_process": in_process(name, seed, model, params)} for name, seed in pairs
    ]
    load = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.load)]
    try:
        run_through_ros(episodes, model_path, params_path, args.out, args.jobs)
    finally:
        for process in load:
            process.kill()
            process.wait()

    text, ok = table(episodes, scenes)
    elapsed = time.monotonic() - start
    result = {
        "seeds": args.seeds,
        "rule": args.rule,
        "model": str(model_path),
        "jobs": args.jobs,
        "load": args.load,
        "elapsed_s": elapsed,
        "pass": ok,
        "episodes": episodes,
    }
    (args.out / "scenes.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    print(text)
    print()
    print(timing(episodes))
    print(
        f"\n{len(episodes)} episodes, {args.jobs} at once, {args.load} busy processes, {elapsed:.0f} s",
        file=sys.stderr,
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
