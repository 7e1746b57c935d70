"""BiasModel: training from numpy arrays, prediction against an independent numpy forward
pass over the saved tensors, files in the PyTorch layout, pickling, bad input."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import safetensors.numpy
from conftest import free_motion

import tactile_grasp as tg
from tactile_grasp.model_format import bias_model_metadata

KINDS = ["none", "model-based", "paper-mlp", "full-state-mlp"]


@pytest.fixture(scope="module")
def data() -> dict[str, np.ndarray]:
    return free_motion(tg.Arm.mico())


@pytest.fixture(scope="module")
def models(data: dict[str, np.ndarray]) -> dict[str, tg.BiasModel]:
    return {
        # epochs only where it applies: elsewhere it is a TrainingWarning.
        kind: tg.BiasModel.train(
            kind, data["q"], data["qd"], data["tau"], t=data["t"], block_len=200, **({"epochs": 4} if "mlp" in kind else {})
        )
        for kind in KINDS
    }


def _direction(qd: np.ndarray, eps: float = 0.01) -> np.ndarray:
    return np.tanh(qd / eps)


def _mlp(tensors: dict[str, np.ndarray], prefix: str, x: np.ndarray) -> np.ndarray:
    """The network of the file layout, written out in numpy: normalise, Linear/ReLU, denormalise."""
    h = (x - tensors[prefix + "input_mean"]) / tensors[prefix + "input_std"]
    layer = 0
    while prefix + f"{layer}.weight" in tensors:
        h = h @ tensors[prefix + f"{layer}.weight"].T.astype(np.float64) + tensors[prefix + f"{layer}.bias"]
        layer += 2
        if prefix + f"{layer}.weight" in tensors:
            h = np.maximum(h, 0.0)
    return h * tensors[prefix + "output_std"] + tensors[prefix + "output_mean"]


def _numpy_predict(kind: str, tensors: dict[str, np.ndarray], q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    tensors = {k: v.astype(np.float64) for k, v in tensors.items()}
    if kind == "full-state-mlp":
        x = np.concatenate([np.sin(q), np.cos(q), _direction(qd)], axis=1)
        return _mlp(tensors, "", x)
    assert kind == "paper-mlp"
    cols = [_mlp(tensors, f"joint{j}.", np.stack([q[:, j], _direction(qd[:, j])], axis=1))[:, 0] for j in range(6)]
    return np.stack(cols, axis=1)


def test_training_reduces_the_residual(models: dict[str, tg.BiasModel], data: dict[str, np.ndarray]) -> None:
    raw = models["none"].evaluate(data["q"], data["qd"], data["tau"])
    for kind in ("model-based", "paper-mlp", "full-state-mlp"):
        ev = models[kind].evaluate(data["q"], data["qd"], data["tau"])
        assert ev["kind"] == kind and ev["samples"] == len(data["t"])
        assert np.all(np.array(ev["residual_rmse"]) < np.array(raw["residual_rmse"])), kind
        assert ev["residual_wrench"]["force_rms"] < ev["raw_wrench"]["force_rms"]
    # The physics baseline is the exact model of these sensors: it fits to the direction
    # smoothing error and what the differentiation leaves of the inertial torque (qdd from qd
    # over +-5 ms: an error of about qddd h^2 / 6, up to 1e-3 N m on these fast sinusoids).
    ev = models["model-based"].evaluate(data["q"], data["qd"], data["tau"])
    assert max(ev["residual_rmse"]) < 2e-3
    # Scored with the inertial torque left in, the same model is far worse: the removal matters.
    raw_inertia = models["model-based"].evaluate(data["q"], data["qd"], data["tau"], remove_inertia=False)
    assert max(raw_inertia["residual_rmse"]) > 10 * max(ev["residual_rmse"])


def test_properties_and_report(models: dict[str, tg.BiasModel]) -> None:
    mico = tg.Arm.mico()
    for kind, m in models.items():
        assert m.kind == kind and m.dof == 6
        assert m.residual_std.shape == (6,) and np.all(m.residual_std >= 0)
        report = m.training_report
        assert report is not None and report["kind"] == kind
        assert len(report["val_rmse"]) == 6
        if kind in ("paper-mlp", "full-state-mlp"):
            assert report["epochs_run"] == 4 and len(report["history"]) == 4
            assert [h["epoch"] for h in report["history"]] == [1, 2, 3, 4]
    assert models["paper-mlp"].joint_names == mico.joint_names
    assert models["paper-mlp"].direction == {"kind": "tanh", "eps": 0.01}
    assert models["none"].direction is None
    assert repr(models["none"]).startswith("BiasModel(kind='none', dof=6, residual_std=[")


@pytest.mark.parametrize("kind", ["paper-mlp", "full-state-mlp"])
def test_predict_matches_a_numpy_forward_pass_of_the_saved_tensors(
    models: dict[str, tg.BiasModel], data: dict[str, np.ndarray], tmp_path: Path, kind: str
) -> None:
    model = models[kind]
    path = tmp_path / f"{kind}.safetensors"
    model.save(path)
    tensors = safetensors.numpy.load_file(str(path))
    q, qd = data["q"][::97].copy(), data["qd"][::97].copy()
    expected = _numpy_predict(kind, tensors, q, qd)
    np.testing.assert_allclose(model.predict(q, qd), expected, rtol=1e-12, atol=1e-12)
    # One sample at a time gives the same numbers as the batch.
    np.testing.assert_array_equal(model.predict(q[3], qd[3]), model.predict(q, qd)[3])


def test_model_based_predicts_its_physics(models: dict[str, tg.BiasModel], data: dict[str, np.ndarray]) -> None:
    arm = tg.Arm.mico()
    q, qd = data["q"][::250].copy(), data["qd"][::250].copy()
    g = np.array([arm.gravity_torques(x) for x in q])
    # Within what the inertia removal leaves (see test_training_reduces_the_residual).
    np.testing.assert_allclose(models["model-based"].predict(q, qd), 1.1 * g + 0.05 + 0.3 * np.tanh(qd / 0.01), atol=2e-3)


@pytest.mark.parametrize("kind", KINDS)
def test_save_load_bytes_and_pickle_round_trip(
    models: dict[str, tg.BiasModel], data: dict[str, np.ndarray], tmp_path: Path, kind: str
) -> None:
    model = models[kind]
    q, qd = data["q"][:50], data["qd"][:50]
    expected = model.predict(q, qd)
    path = tmp_path / "m.safetensors"
    model.save(path)
    for again in (
        tg.BiasModel.load(path),
        tg.BiasModel.load(str(path)),
        tg.BiasModel.from_bytes(model.to_bytes()),
        pickle.loads(pickle.dumps(model)),
    ):
        assert again.kind == kind
        np.testing.assert_array_equal(again.predict(q, qd), expected)
        np.testing.assert_array_equal(again.residual_std, model.residual_std)
    # A file holds no training report; a pickle keeps it (issue 34: it was lost).
    assert tg.BiasModel.from_bytes(model.to_bytes()).training_report is None
    assert pickle.loads(pickle.dumps(model)).training_report == model.training_report
    # float32 files (what PyTorch writes) round to float32 weights.
    model.save(path, dtype="float32")
    np.testing.assert_allclose(tg.BiasModel.load(path).predict(q, qd), expected, rtol=1e-4, atol=1e-4)
    assert path.stat().st_size < len(model.to_bytes()) or kind in ("none",)


def _torch_like_tensors(rng: np.random.Generator, sizes: list[int], prefix: str = "") -> dict[str, np.ndarray]:
    """A state dict as PyTorch's nn.Sequential(Linear, ReLU, Linear, ReLU, Linear) gives it,
    float32, weights [out, in], plus the normalisation tensors."""
    t: dict[str, np.ndarray] = {}
    for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        t[f"{prefix}{2 * layer}.weight"] = (rng.standard_normal((n_out, n_in)) / np.sqrt(n_in)).astype(np.float32)
        t[f"{prefix}{2 * layer}.bias"] = (0.1 * rng.standard_normal(n_out)).astype(np.float32)
    t[prefix + "input_mean"] = rng.normal(size=sizes[0]).astype(np.float32)
    t[prefix + "input_std"] = rng.uniform(0.5, 2.0, sizes[0]).astype(np.float32)
    t[prefix + "output_mean"] = rng.normal(size=sizes[-1]).astype(np.float32)
    t[prefix + "output_std"] = rng.uniform(0.5, 2.0, sizes[-1]).astype(np.float32)
    return t


def test_pytorch_layout_full_state_file_loads_and_predicts(tmp_path: Path, data: dict[str, np.ndarray]) -> None:
    rng = np.random.default_rng(3)
    sizes = [18, 64, 64, 6]
    tensors = _torch_like_tensors(rng, sizes)
    assert all(v.dtype == np.float32 for v in tensors.values())
    path = tmp_path / "torch_full_state.safetensors"
    safetensors.numpy.save_file(
        tensors, str(path), metadata=bias_model_metadata("full-state-mlp", 6, sizes, residual_std=[0.02] * 6)
    )
    model = tg.BiasModel.load(path)
    assert model.kind == "full-state-mlp"
    np.testing.assert_array_equal(model.residual_std, [0.02] * 6)
    q, qd = data["q"][::50].copy(), data["qd"][::50].copy()
    np.testing.assert_allclose(model.predict(q, qd), _numpy_predict("full-state-mlp", tensors, q, qd), rtol=1e-12, atol=1e-12)
    # It runs inside the controller like a model trained here.
    ctrl = tg.TactileController(model, "default")
    ctrl.step(q[0], qd[0], data["tau"][0])
    np.testing.assert_allclose(ctrl.tau_bias, model.predict(q[0], qd[0]), rtol=1e-12)


def test_pytorch_layout_paper_file_loads_and_predicts(tmp_path: Path, data: dict[str, np.ndarray]) -> None:
    rng = np.random.default_rng(4)
    sizes = [2, 32, 32, 1]
    tensors: dict[str, np.ndarray] = {}
    for j in range(6):
        tensors |= _torch_like_tensors(rng, sizes, prefix=f"joint{j}.")
    path = tmp_path / "torch_paper.safetensors"
    names = tg.Arm.mico().joint_names
    safetensors.numpy.save_file(tensors, str(path), metadata=bias_model_metadata("paper-mlp", 6, sizes, joint_names=names))
    model = tg.BiasModel.load(path)
    assert model.kind == "paper-mlp" and model.joint_names == names
    q, qd = data["q"][::50].copy(), data["qd"][::50].copy()
    np.testing.assert_allclose(model.predict(q, qd), _numpy_predict("paper-mlp", tensors, q, qd), rtol=1e-12, atol=1e-12)


def test_bad_model_files(tmp_path: Path) -> None:
    with pytest.raises(tg.MissingFileError):
        tg.BiasModel.load(tmp_path / "nope.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a safetensors file")
    with pytest.raises(tg.FileFormatError, match="junk.safetensors"):
        tg.BiasModel.load(junk)
    rng = np.random.default_rng(5)
    sizes = [18, 8, 6]
    good_meta = bias_model_metadata("full-state-mlp", 6, sizes)
    tensors = _torch_like_tensors(rng, sizes)
    cases = {
        "missing tensor '2.bias'": ({k: v for k, v in tensors.items() if k != "2.bias"}, good_meta),
        "tensor '0.weight' has shape [6, 18], expected [8, 18]": ({**tensors, "0.weight": np.zeros((6, 18), np.float32)}, good_meta),
        "metadata 'format'": (tensors, {**good_meta, "format": "something-else"}),
        "unexpected tensor 'extra'": ({**tensors, "extra": np.zeros(3, np.float32)}, good_meta),
        "unsupported dtype": ({**tensors, "0.bias": tensors["0.bias"].astype(np.float16)}, good_meta),
        "weights must be finite": ({**tensors, "0.bias": np.full(8, np.nan, np.float32)}, good_meta),
    }
    for message, (t, meta) in cases.items():
        path = tmp_path / "bad.safetensors"
        safetensors.numpy.save_file(t, str(path), metadata=meta)
        with pytest.raises(tg.FileFormatError, match="bad.safetensors") as info:
            tg.BiasModel.load(path)
        assert message in str(info.value), (message, str(info.value))
    with pytest.raises(tg.FileFormatError, match="<memory>"):
        tg.BiasModel.from_bytes(b"\x00" * 16)


def test_metadata_helper_rejects_inconsistent_sizes() -> None:
    with pytest.raises(ValueError, match="needs layers 18"):
        bias_model_metadata("full-state-mlp", 6, [12, 32, 6])
    with pytest.raises(ValueError, match="kind must be one of"):
        bias_model_metadata("transformer", 6, [18, 6])
    meta = bias_model_metadata("paper-mlp", 6, [2, 16, 1], direction="deadband", direction_eps=0.005)
    assert json.loads(meta["direction"]) == {"kind": "deadband", "eps": 0.005}


def test_progress_callback_sees_every_epoch_and_can_stop(data: dict[str, np.ndarray]) -> None:
    seen: list[dict[str, object]] = []
    m = tg.BiasModel.train("paper-mlp", data["q"], data["qd"], data["tau"], epochs=3, block_len=200, progress=seen.append)
    assert [r["epoch"] for r in seen] == [1, 2, 3]
    assert all(r["epochs"] == 3 and len(r["val_rmse"]) == 6 for r in seen)  # type: ignore[arg-type]
    assert m.training_report is not None and not m.training_report["cancelled"]

    stopped = tg.BiasModel.train(
        "full-state-mlp", data["q"], data["qd"], data["tau"], epochs=10, block_len=200, progress=lambda r: r["epoch"] < 2
    )
    report = stopped.training_report
    assert report is not None and report["cancelled"] and report["epochs_run"] == 2

    class Boom(RuntimeError):
        pass

    def fail(report: dict[str, object]) -> None:
        raise Boom("stop here")

    with pytest.raises(Boom, match="stop here"):
        tg.BiasModel.train("paper-mlp", data["q"], data["qd"], data["tau"], epochs=5, block_len=200, progress=fail)


def test_training_is_reproducible(data: dict[str, np.ndarray]) -> None:
    args = ("full-state-mlp", data["q"], data["qd"], data["tau"])
    a = tg.BiasModel.train(*args, epochs=2, block_len=200, seed=11)
    b = tg.BiasModel.train(*args, epochs=2, block_len=200, seed=11)
    c = tg.BiasModel.train(*args, epochs=2, block_len=200, seed=12)
    ta, tb, tc = (safetensors.numpy.load(m.to_bytes()) for m in (a, b, c))
    assert ta.keys() == tb.keys() == tc.keys()
    assert all(np.array_equal(ta[k], tb[k]) for k in ta)
    assert not all(np.array_equal(ta[k], tc[k]) for k in ta)


def test_bad_training_input(data: dict[str, np.ndarray]) -> None:
    q, qd, tau = data["q"], data["qd"], data["tau"]
    with pytest.raises(tg.InputError, match="argument 'kind' must be one of"):
        tg.BiasModel.train("lstm", q, qd, tau)  # type: ignore[arg-type]
    with pytest.raises(tg.InputError, match="argument 'qd' has 10 rows, 'q' has 4000"):
        tg.BiasModel.train("paper-mlp", q, qd[:10], tau)
    with pytest.raises(tg.InputError, match=r"argument 'tau' must have shape \(N, 6\), got \(4000, 5\)"):
        tg.BiasModel.train("paper-mlp", q, qd, tau[:, :5].copy())
    with pytest.raises(tg.InputError, match="argument 'q' must be a float64 array, got dtype float32"):
        tg.BiasModel.train("paper-mlp", q.astype(np.float32), qd, tau)
    with pytest.raises(tg.InputError, match="argument 'q' is not a C-contiguous array"):
        tg.BiasModel.train("paper-mlp", np.asfortranarray(q), qd, tau)
    bad = tau.copy()
    bad[7, 2] = np.inf
    with pytest.raises(tg.InputError, match="argument 'tau' holds a non-finite value at row 7, column 2"):
        tg.BiasModel.train("paper-mlp", q, qd, bad)
    with pytest.raises(tg.InputError, match="epochs"):
        tg.BiasModel.train("paper-mlp", q, qd, tau, epochs=0)
    with pytest.raises(tg.InputError, match="validation_fraction"):
        tg.BiasModel.train("paper-mlp", q, qd, tau, validation_fraction=1.5)
    with pytest.raises(tg.InputError, match="train/validation split"):
        tg.BiasModel.train("paper-mlp", q[:100], qd[:100], tau[:100], block_len=1000)
    # A learning rate past the documented range is refused before training (a diverging run in
    # range ends in Diverged: crates/calibration/tests/hostile.rs).
    with pytest.raises(tg.InputError):
        tg.BiasModel.train("full-state-mlp", q, qd, tau, epochs=3, block_len=200, optimizer="sgd", learning_rate=1e6)
    with pytest.raises(tg.InputError):
        tg.BiasModel.train("full-state-mlp", q, qd, tau * 1e6, epochs=3, block_len=200)


def test_bad_predict_input(models: dict[str, tg.BiasModel]) -> None:
    m = models["paper-mlp"]
    with pytest.raises(tg.InputError, match="argument 'qd' has length 5, expected 6"):
        m.predict(np.zeros(6), np.zeros(5))
    with pytest.raises(tg.InputError, match="argument 'q' holds a non-finite value at index 1"):
        m.predict(np.array([0, np.nan, 0, 0, 0, 0.0]), np.zeros(6))
    with pytest.raises(tg.InputError, match="argument 'qd' has 2 rows, 'q' has 3"):
        m.predict(np.zeros((3, 6)), np.zeros((2, 6)))


def test_none_model() -> None:
    m = tg.BiasModel.none(residual_std=np.full(6, 0.1))
    np.testing.assert_array_equal(m.predict(np.ones(6), np.ones(6)), np.zeros(6))
    np.testing.assert_array_equal(m.residual_std, np.full(6, 0.1))
    assert tg.BiasModel.none(3).dof == 3
    with pytest.raises(tg.InputError, match="argument 'residual_std' is negative at index 0"):
        tg.BiasModel.none(2, residual_std=[-1.0, 0.0])


def _constant(n: int, q: float, qd: float, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A still arm whose sensors read: the torques carry 1 mN m of deterministic noise, so the
    data are refused for their missing motion, not as an unfilled effort field."""
    noise = 1e-3 * ((np.arange(n * 6).reshape(n, 6) * 7919) % 1000) / 1000.0
    return np.full((n, 6), q), np.full((n, 6), qd), tau + noise


@pytest.mark.parametrize("kind", ["model-based", "paper-mlp", "full-state-mlp", "residual-mlp"])
def test_data_that_cannot_train_is_refused(kind: str, data: dict[str, np.ndarray]) -> None:
    # Constant data and all zeros (issue 34: a "perfect" 0.000 N model and "force NaN N").
    for args in (_constant(2000, 0.1, 0.0, 0.5), _constant(2000, 0.0, 0.0, 0.0)):
        with pytest.raises(tg.InputError, match="no joint moves"):
            tg.BiasModel.train(kind, *args, epochs=1, block_len=200)
    # Every column zero: the efforts are refused first, as an unfilled driver field.
    zeros = np.zeros((2000, 6))
    with pytest.raises(tg.InputError, match="which no torque sensor reads"):
        tg.BiasModel.train(kind, zeros, zeros, zeros, epochs=1, block_len=200)
    # Three distinct samples repeated: fewer than a joint's baseline has parameters.
    idx = np.arange(2000) % 3
    q, qd, tau = (np.ascontiguousarray(data[k][idx]) for k in ("q", "qd", "tau"))
    with pytest.raises(tg.InputError, match="3 distinct"):
        tg.BiasModel.train(kind, q, qd, tau, epochs=1, block_len=200)
    # Unordered time stamps (issue 34: the inertia term was dropped without a word).
    t = data["t"].copy()
    t[[100, 101]] = t[[101, 100]]
    with pytest.raises(tg.InputError, match="do not increase at sample 101"):
        tg.BiasModel.train(kind, data["q"], data["qd"], data["tau"], t=t, epochs=1, block_len=200)


def test_partly_determined_data_trains_with_a_training_warning(data: dict[str, np.ndarray]) -> None:
    assert issubclass(tg.TrainingWarning, UserWarning) and tg.TrainingWarning is tg.exceptions.TrainingWarning
    q, qd = data["q"].copy(), data["qd"].copy()
    q[:, 2], qd[:, 2] = 1.0, 0.0
    with pytest.warns(tg.TrainingWarning, match=r"^joint 3 .*does not move"):
        model = tg.BiasModel.train("paper-mlp", q, qd, data["tau"], t=data["t"], epochs=1, block_len=200)
    report = model.training_report
    assert report is not None
    assert any(w.startswith("joint 3 ") and "does not move" in w for w in report["warnings"])
    # A setting the kind does not use is said to be ignored, not silently dropped.
    with pytest.warns(tg.TrainingWarning, match="'epochs' does not apply to the model-based kind"):
        tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"], epochs=3, block_len=200)


def test_a_least_squares_report_has_no_nan(models: dict[str, tg.BiasModel]) -> None:
    # The history entry of a kind without epochs had train_loss NaN.
    report = models["model-based"].training_report
    assert report is not None
    figures = [report["train_seconds"], report["total_seconds"], report["samples_per_second"]]
    figures += report["val_rmse"] + report["residual_std"]
    for e in report["history"]:
        figures += [e["train_loss"], e["val_mse"], *e["val_rmse"]]
    assert all(np.isfinite(figures)), report
