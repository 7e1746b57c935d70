"""One exception tree: wrong argument types, integer overflows, sizes out of range and an object
used from two threads all raise subclasses of TactileGraspError (that are also the built-in
Python would have raised)."""

from __future__ import annotations

import inspect
import threading
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg
from tactile_grasp import _native


def test_the_classes() -> None:
    assert issubclass(tg.InputTypeError, tg.InputError) and issubclass(tg.InputTypeError, TypeError)
    assert issubclass(tg.InputOverflowError, tg.InputError) and issubclass(tg.InputOverflowError, OverflowError)
    assert issubclass(tg.ConcurrentUseError, tg.TactileGraspError) and issubclass(tg.ConcurrentUseError, RuntimeError)


def test_wrong_types_in_methods_and_constructors(arm: tg.Arm, home: np.ndarray) -> None:
    with pytest.raises(tg.InputTypeError, match="frame"):
        arm.jacobian(home, frame=None)  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.Sim("soda_can", seed="1")  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.TactileController(None)  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.TactileController(tg.BiasModel.none(), rate_hz="fast")  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.ControllerParams(3)  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.Sim(3)  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.read_recording(None)  # type: ignore[arg-type]
    with pytest.raises(tg.InputTypeError):
        tg.BiasModel.from_bytes(12)  # type: ignore[arg-type]


def test_overflows() -> None:
    data = tg.Sim.collect_free_motion(2.0)
    with pytest.raises(tg.InputOverflowError, match="epochs"):
        tg.BiasModel.train("paper-mlp", data["q"], data["qd"], data["tau"], epochs=-1)
    with pytest.raises(tg.InputOverflowError):
        tg.Sim("soda_can", seed=-1)
    with pytest.raises(tg.InputOverflowError):
        tg.Sim("soda_can", seed=2**64)
    with pytest.raises(tg.InputOverflowError):
        tg.SimBatch(-1)
    with pytest.raises(tg.InputOverflowError):
        tg.Sim("soda_can").reset(seed=-5)


def test_sizes_are_range_checked() -> None:
    with pytest.raises(tg.InputError, match=r"num_envs' must be in 1..=4096"):
        tg.SimBatch(2**31)
    with pytest.raises(tg.InputError, match="at least 1|1..="):
        tg.SimBatch(0)
    with pytest.raises(tg.InputError, match="overflow"):
        tg.SimBatch(2, seed=2**64 - 1)


def test_a_callbacks_own_errors_propagate_unchanged() -> None:
    data = tg.Sim.collect_free_motion(2.0)

    def progress(report: dict[str, object]) -> None:
        raise TypeError("mine")

    with pytest.raises(TypeError, match="mine") as info:
        tg.BiasModel.train("paper-mlp", data["q"], data["qd"], data["tau"], epochs=2, progress=progress)
    assert not isinstance(info.value, tg.TactileGraspError)


def test_recorder_errors_map_into_the_tree(tmp_path: Path) -> None:
    with pytest.raises(tg.FileError):
        tg.read_recording(tmp_path)  # a directory, not a file
    with pytest.raises(tg.MissingFileError):
        tg.read_recording(tmp_path / "nothing.mcap")


@pytest.mark.parametrize(
    "load",
    [
        pytest.param(lambda p: tg.Sim(object=p), id="Sim(object=)"),
        pytest.param(tg.ControllerParams.from_toml, id="ControllerParams.from_toml"),
        pytest.param(tg.BiasModel.load, id="BiasModel.load"),
        pytest.param(lambda p: tg.Arm.from_urdf(p, "root", "m1n6s200_end_effector"), id="Arm.from_urdf"),
        pytest.param(tg.read_recording, id="read_recording"),
    ],
)
def test_every_loader_refuses_a_device_and_an_oversized_file(load, tmp_path: Path) -> None:
    # /dev/zero never ends: a loader that read it whole would exhaust memory.
    with pytest.raises(tg.FileError, match="/dev/zero.*not a regular file"):
        load("/dev/zero")
    # 1 GiB + 1 byte, sparse: over every loader's bound, so refused by its size alone.
    big = tmp_path / "big"
    with open(big, "wb") as f:
        f.truncate((1 << 30) + 1)
    with pytest.raises(tg.FileFormatError, match="big"):
        load(str(big))


def test_wrappers_keep_signatures_and_docs() -> None:
    assert "frame" in str(inspect.signature(tg.Arm.jacobian))
    assert tg.Sim.step.__doc__ and "control period" in tg.Sim.step.__doc__
    assert str(inspect.signature(tg.BiasModel.from_bytes)) == "(data, arm=None)"
    assert isinstance(inspect.getattr_static(tg.Sim, "object_names"), staticmethod)
    assert _native._boundary_installed  # type: ignore[attr-defined]


def test_a_batch_shared_by_two_threads_never_raises_a_pyo3_error() -> None:
    batch = tg.SimBatch(16, "soda_can", control_rate_hz=100)
    v = np.zeros((16, 6))
    errors: list[BaseException] = []

    def work() -> None:
        for _ in range(30):
            try:
                batch.step(v)
            except tg.ConcurrentUseError:
                pass
            except BaseException as e:  # noqa: BLE001 - what the test looks for
                errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []


def test_a_model_shared_by_two_threads(home: np.ndarray) -> None:
    data = tg.Sim.collect_free_motion(2.0)
    model = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"])
    q = np.tile(home, (20000, 1))
    errors: list[BaseException] = []
    busy = []

    def work() -> None:
        for _ in range(5):
            try:
                model.predict(q, np.zeros_like(q))
            except tg.ConcurrentUseError as e:
                busy.append(e)
            except BaseException as e:  # noqa: BLE001
                errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    # A model is immutable: its batches run side by side, none is refused.
    assert busy == []
