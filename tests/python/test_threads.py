"""Objects shared by threads. A BiasModel (and an Arm, and ControllerParams) is immutable data:
threads share one and their calls run at once, the GIL released, with the results of sequential
calls. A Sim, a SimBatch or a TactileController holds the state of a run and cannot be shared:
a call while another thread's call is using it raises the package's ConcurrentUseError, never
pyo3's "Already borrowed" RuntimeError (nor a PanicException)."""

from __future__ import annotations

import pickle
import signal
import threading
from pathlib import Path

import numpy as np
import pytest
import safetensors.numpy
from conftest import free_motion
from test_residual_model import DOF, MEMBERS, SIZES, _tensors

import tactile_grasp as tg
from tactile_grasp.model_format import bias_model_metadata

THREADS = 4


def _residual_model(tmp_path: Path) -> tg.BiasModel:
    path = tmp_path / "residual.safetensors"
    meta = bias_model_metadata(
        "residual-mlp", DOF, SIZES, members=MEMBERS, residual_std=[0.06] * DOF, aleatoric_std=[0.05] * DOF
    )
    safetensors.numpy.save_file(_tensors(np.random.default_rng(5)), str(path), metadata=meta)
    return tg.BiasModel.load(path)


@pytest.fixture(scope="module")
def data() -> dict[str, np.ndarray]:
    return free_motion(tg.Arm.mico(), n=3000, seed=4)


@pytest.mark.parametrize("kind", ["model-based", "paper-mlp", "full-state-mlp", "residual-mlp"])
def test_a_bias_model_shared_by_four_threads_predicts_as_sequential_calls(
    kind: str, data: dict[str, np.ndarray], tmp_path: Path
) -> None:
    if kind == "residual-mlp":
        model = _residual_model(tmp_path)
    else:
        model = tg.BiasModel.train(kind, data["q"], data["qd"], data["tau"], epochs=2, block_len=200)
    # Each thread predicts its own batch (large enough that the GIL-free parts overlap) and a few
    # single samples; the sequential calls are the reference.
    rng = np.random.default_rng(1)
    batches = [np.ascontiguousarray(np.tile(data["q"], (3, 1))[rng.permutation(9000)]) for _ in range(THREADS)]
    qd = [np.ascontiguousarray(np.tile(data["qd"], (3, 1))[rng.permutation(9000)]) for _ in range(THREADS)]
    want = [model.predict_with_std(q, v) for q, v in zip(batches, qd)]
    want_single = [model.predict(q[7], v[7]) for q, v in zip(batches, qd)]
    barrier = threading.Barrier(THREADS)
    got: list[object] = [None] * THREADS
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            barrier.wait(timeout=30)
            results = []
            for _ in range(3):
                results.append(model.predict_with_std(batches[i], qd[i]))
                results.append(model.predict(batches[i], qd[i]))
            single = model.predict(batches[i][7], qd[i][7])
            got[i] = (results, single)
        except BaseException as e:  # noqa: BLE001 - what the test looks for
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(THREADS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    for i, entry in enumerate(got):
        assert isinstance(entry, tuple)
        results, single = entry
        for r in results:
            if isinstance(r, tuple):
                np.testing.assert_array_equal(r[0], want[i][0])
                np.testing.assert_array_equal(r[1], want[i][1])
            else:
                np.testing.assert_array_equal(r, want[i][0])
        np.testing.assert_array_equal(single, want_single[i])


def test_an_arm_and_controller_params_are_shared_by_threads(home: np.ndarray) -> None:
    arm = tg.Arm.mico()
    params = tg.ControllerParams.named("default")
    want = (arm.jacobian(home), arm.gravity_torques(home), params.to_toml_string())
    errors: list[BaseException] = []
    barrier = threading.Barrier(THREADS)

    def work() -> None:
        try:
            barrier.wait(timeout=30)
            for _ in range(200):
                got = (arm.jacobian(home), arm.gravity_torques(home), params.to_toml_string())
                np.testing.assert_array_equal(got[0], want[0])
                np.testing.assert_array_equal(got[1], want[1])
                assert got[2] == want[2]
        except BaseException as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(THREADS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []


class _Stop(Exception):
    pass


def test_a_sim_used_by_a_second_thread_during_run_grasp_raises_concurrent_use_error() -> None:
    """Deterministic: run_grasp (on the main thread, the GIL released) polls the interpreter's
    signals every 50 ms; a signal handler therefore runs *inside* run_grasp, while the Sim is held.
    The handler first checks that it is inside (a call that changes the Sim must fail), then lets
    a second thread use the Sim and waits for it, then stops the episode."""
    sim = tg.Sim("soda_can", seed=1)
    ctrl = tg.TactileController(tg.BiasModel.none(6), "default", rate_hz=1000.0)
    inside = threading.Event()
    probed = threading.Event()
    done = threading.Event()
    seen: dict[str, object] = {}

    def handler(signum: int, frame: object) -> None:
        if inside.is_set():
            return
        try:
            sim.reset()  # changes the Sim: refused while run_grasp holds it
        except tg.ConcurrentUseError:
            inside.set()
            assert probed.wait(timeout=30), "the second thread did not report"
            raise _Stop from None
        # Not yet inside run_grasp (the signal came before the call): wait for the next one.

    def second_thread() -> None:
        while not inside.is_set() and not done.is_set():
            signal.pthread_kill(threading.main_thread().ident, signal.SIGUSR1)  # type: ignore[arg-type]
            inside.wait(timeout=0.02)
        if not inside.is_set():
            return
        try:
            sim.step(np.zeros(6))
        except BaseException as e:  # noqa: BLE001 - what the test looks for
            seen["step"] = e
        try:
            seen["time"] = sim.time  # a read: shared with run_grasp's own read-only use
        except BaseException as e:  # noqa: BLE001
            seen["time"] = e
        try:
            ctrl.reset()  # the controller is not held: run_grasp copies what it needs
            seen["controller"] = "ok"
        except BaseException as e:  # noqa: BLE001
            seen["controller"] = e
        probed.set()

    previous = signal.signal(signal.SIGUSR1, handler)
    worker = threading.Thread(target=second_thread)
    try:
        worker.start()
        with pytest.raises(_Stop):
            sim.run_grasp(ctrl, max_time=600.0)
    finally:
        done.set()
        worker.join()
        signal.signal(signal.SIGUSR1, previous)
    assert inside.is_set()
    err = seen["step"]
    assert isinstance(err, tg.ConcurrentUseError), repr(err)
    assert isinstance(err, tg.TactileGraspError) and isinstance(err, RuntimeError)
    message = str(err)
    assert "Sim is in use by another thread" in message, message
    assert "each thread should make its own Sim" in message, message
    assert isinstance(seen["time"], float), seen["time"]
    assert seen["controller"] == "ok", seen["controller"]
    # Free again once run_grasp has returned.
    assert sim.step(np.zeros(6))["t"] > 0


def test_a_busy_batch_raises_concurrent_use_error_from_every_entry_point() -> None:
    """Getters, repr and pickling are not wrapped by the Python boundary: they too must raise the
    package's error (not pyo3's RuntimeError, nor a PanicException from a failed borrow)."""
    batch = tg.SimBatch(64, "soda_can", control_rate_hz=100)
    v = np.zeros((64, 6))
    stop = threading.Event()
    errors: list[BaseException] = []
    busy: list[tg.ConcurrentUseError] = []

    def stepper() -> None:
        try:
            while not stop.is_set():
                batch.step(v)
        except tg.ConcurrentUseError:
            pass
        except BaseException as e:  # noqa: BLE001
            errors.append(e)

    calls = [
        lambda: batch.num_envs,
        lambda: repr(batch),
        lambda: pickle.dumps(batch),
        lambda: batch.metrics(),
        lambda: batch.ground_truth(0),
    ]
    t = threading.Thread(target=stepper)
    t.start()
    try:
        for _ in range(40):
            for call in calls:
                try:
                    call()
                except tg.ConcurrentUseError as e:
                    busy.append(e)
                except BaseException as e:  # noqa: BLE001
                    errors.append(e)
    finally:
        stop.set()
        t.join()
    assert errors == []
    for e in busy:
        assert "SimBatch is in use by another thread" in str(e), str(e)
        assert "each thread should make its own SimBatch" in str(e), str(e)
