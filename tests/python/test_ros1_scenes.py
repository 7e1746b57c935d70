"""The five attainable scenes through ROS 1 (scripts/ros1_scenes.py, one benchmark seed each):
per scene, the tactile successes through ROS within one of the same grasps played in-process,
and no false contact through ROS. Under ``CI=true`` this runs or fails; elsewhere, without ROS
1, it skips saying what to install."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tactile_grasp.ros1.harness import require_ros1

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "ros1_scenes.py"
ATTAINABLE = {"soda_can_heavy", "soda_can_backstop", "soda_can_from_above", "can_large", "box"}


def test_the_attainable_scenes_through_ros_match_the_in_process_runs(tmp_path: Path) -> None:
    require_ros1()
    out = tmp_path / "scenes"
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--seeds", "1", "--jobs", "2", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=400,
    )
    result = json.loads((out / "scenes.json").read_text())
    report = f"{done.stdout}\n{done.stderr}"
    episodes = result["episodes"]
    assert {e["scene"] for e in episodes} == ATTAINABLE, report
    ros = sum(bool(e["ros"]["outcome"]["tactile_success"]) for e in episodes)
    in_process = sum(bool(e["in_process"]["outcome"]["tactile_success"]) for e in episodes)
    # One seed per scene: within one per scene holds trivially, so the total is held to it.
    assert abs(ros - in_process) <= 1, report
    assert not any(e["ros"]["outcome"]["false_contact"] for e in episodes), report
    assert done.returncode == 0 and result["pass"], report
