"""The live node's parts that need no ROS: its refusals before anything starts, the parameters
it resolves, and the timer's rule (one tick per period, a late one skipped, never a burst)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import tactile_grasp as tg
from tactile_grasp.ros1 import live


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("model") / "none.safetensors"
    tg.BiasModel.none().save(path)
    return path


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--rate", "200"], "--rate 200: kinova-ros takes joint velocities at 100 Hz only"),
        (["--rate", "50"], "slower ones and the arm does not reach the requested speed"),
        (["--robot-name", "1arm"], "--robot-name '1arm': a ROS name"),
        (["--robot-name", "m1n6s200/x"], "--robot-name"),
        (["--max-time", "0"], "--max-time 0.0: must be a positive number of seconds"),
        (["--max-time", "nan"], "--max-time nan"),
        (["--params", "no_such_set"], "no_such_set"),
    ],
)
def test_bad_settings_are_refused_before_ros_starts(
    args: list[str], named: str, model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert live.main(["--model", str(model), "--out", str(out), *args]) == live.EXIT_REFUSED
    err = capsys.readouterr().err
    assert err.startswith("tactile_grasp_live: refused: ") and named in err, err
    assert not out.exists()  # nothing written, nothing started


def test_a_missing_model_is_refused_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "model.safetensors"
    assert live.main(["--model", str(missing), "--out", str(tmp_path / "out")]) == live.EXIT_REFUSED
    assert str(missing) in capsys.readouterr().err


def test_an_output_folder_of_something_else_is_refused(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "report.md").write_text("a demo's\n")
    assert live.main(["--model", str(model), "--out", str(tmp_path)]) == live.EXIT_REFUSED
    assert "report.md" in capsys.readouterr().err
    # An earlier live run's files are not something else.
    other = tmp_path / "again"
    other.mkdir()
    (other / "summary.json").write_text("{}\n")
    live.check_settings(live.parse_args(["--model", str(model), "--out", str(other)]))


def test_the_rule_replaces_the_sets_own_unless_params() -> None:
    assert live.resolve_params("default", "regulated")["closing.rule"] == "regulated"
    assert live.resolve_params("default", "latched")["closing.rule"] == "latched"
    assert live.resolve_params("default", "params") == tg.ControllerParams("default")


def test_effort_hints_name_the_parameter_and_the_topic() -> None:
    names = live.kinova.DriverNames("m1n6s200")
    hint = live.effort_hint(names, "joint_state")
    assert "/m1n6s200_driver/out/joint_state" in hint and "--effort joint_torques" in hint
    assert "/m1n6s200_driver/torque_parameters/publish_torque_with_gravity_compensation" in hint
    assert "/m1n6s200_driver/out/joint_torques" in live.effort_hint(names, "joint_torques")


class _Clock:
    """time.monotonic and time.sleep of the live module, with a wake-up delay per sleep."""

    def __init__(self, delays: list[float]) -> None:
        self.now = 100.0
        self.delays = list(delays)

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds + (self.delays.pop(0) if self.delays else 0.0)


def test_a_late_tick_is_skipped_and_never_sent_close_behind(monkeypatch: pytest.MonkeyPatch) -> None:
    # Wake-ups 1 ms late, on time, 3.9 ms late (kept: the next one, on time, is 6.1 ms behind),
    # 4.1 ms late (skipped), 25 ms late (skipped with the two deadlines it passed).
    clock = _Clock([0.001, 0.0, 0.0039, 0.0, 0.0041, 0.0, 0.025] + [0.0] * 20)
    monkeypatch.setattr(live.time, "monotonic", clock.monotonic)
    monkeypatch.setattr(live.time, "sleep", clock.sleep)
    schedule = live._Schedule(0.01, clock.now + 0.01)
    starts: list[float] = []
    while len(starts) < 10:
        schedule.wait()
        if schedule.keep():
            starts.append(clock.now)
    gaps = [b - a for a, b in zip(starts, starts[1:])]
    assert math.isclose(min(gaps), 0.0061)
    assert schedule.skipped == 1 + 3
    # Every kept tick starts at most 4 ms after a deadline of the absolute grid (no drift from
    # the late ones), and the last ones on it.
    after_grid = [(t - 100.0) % 0.01 for t in starts]
    assert all(a <= 0.004 + 1e-9 or a > 0.01 - 1e-9 for a in after_grid)
    assert math.isclose(starts[-1], starts[-2] + 0.01)
