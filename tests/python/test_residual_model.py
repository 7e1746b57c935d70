"""The residual-mlp kind from outside Rust: a file written from numpy in the documented layout
(as a PyTorch ``state_dict`` would be) loads, and its prediction and sigma match an independent
numpy forward pass of the baseline plus the ensemble."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import safetensors.numpy
from conftest import free_motion

import tactile_grasp as tg
from tactile_grasp.model_format import bias_model_metadata

DOF = 6
MEMBERS = 4
SIZES = [5 * DOF, 16, 12, DOF]
EPS = 0.01


def _tensors(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """An nn.ModuleList of nn.Sequential members, the shared normalisation and the baseline's
    parameters, float32 as PyTorch writes them."""
    t: dict[str, np.ndarray] = {}
    for k in range(MEMBERS):
        for layer, (n_in, n_out) in enumerate(zip(SIZES[:-1], SIZES[1:])):
            t[f"members.{k}.{2 * layer}.weight"] = (rng.standard_normal((n_out, n_in)) / np.sqrt(n_in)).astype(np.float32)
            t[f"members.{k}.{2 * layer}.bias"] = (0.1 * rng.standard_normal(n_out)).astype(np.float32)
    t["input_mean"] = rng.normal(size=SIZES[0]).astype(np.float32)
    t["input_std"] = rng.uniform(0.5, 2.0, SIZES[0]).astype(np.float32)
    t["output_mean"] = (0.1 * rng.normal(size=DOF)).astype(np.float32)
    t["output_std"] = rng.uniform(0.05, 0.2, DOF).astype(np.float32)
    t["baseline.gravity_scale"] = rng.uniform(0.9, 1.1, DOF).astype(np.float32)
    t["baseline.offset"] = rng.normal(scale=0.3, size=DOF).astype(np.float32)
    t["baseline.coulomb"] = rng.uniform(0.1, 0.6, DOF).astype(np.float32)
    t["baseline.viscous"] = rng.uniform(0.0, 0.5, DOF).astype(np.float32)
    t["baseline.coulomb_asymmetry"] = rng.normal(scale=0.05, size=DOF).astype(np.float32)
    t["baseline.eccentricity_sin"] = rng.normal(scale=0.1, size=DOF).astype(np.float32)
    t["baseline.eccentricity_cos"] = rng.normal(scale=0.1, size=DOF).astype(np.float32)
    t["baseline.ripple_order"] = np.array([4, 0, 5, 8, 0, 9], dtype=np.float32)
    has_ripple = t["baseline.ripple_order"] > 0
    t["baseline.ripple_sin"] = (has_ripple * rng.normal(scale=0.05, size=DOF)).astype(np.float32)
    t["baseline.ripple_cos"] = (has_ripple * rng.normal(scale=0.05, size=DOF)).astype(np.float32)
    return t


def _numpy_predict(
    t: dict[str, np.ndarray], g: np.ndarray, q: np.ndarray, qd: np.ndarray, aleatoric: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """FORMAT.md's formula written out: baseline + mean of the members, and the sigma."""
    t = {k: v.astype(np.float64) for k, v in t.items()}
    d = np.tanh(qd / EPS)
    baseline = t["baseline.gravity_scale"] * g + t["baseline.offset"] + t["baseline.coulomb"] * d + t["baseline.viscous"] * qd
    if "baseline.coulomb_asymmetry" in t:
        baseline = (
            baseline
            + t["baseline.coulomb_asymmetry"] * np.abs(d)
            + t["baseline.eccentricity_sin"] * np.sin(q)
            + t["baseline.eccentricity_cos"] * np.cos(q)
        )
    if "baseline.ripple_order" in t:
        n = t["baseline.ripple_order"]
        baseline = baseline + t["baseline.ripple_sin"] * np.sin(n * q) + t["baseline.ripple_cos"] * np.cos(n * q)
    x = np.concatenate([np.sin(q), np.cos(q), d, np.abs(d), qd], axis=1)
    h0 = (x - t["input_mean"]) / t["input_std"]
    outs = []
    for k in range(MEMBERS):
        h = h0
        for layer in range(len(SIZES) - 1):
            h = h @ t[f"members.{k}.{2 * layer}.weight"].T + t[f"members.{k}.{2 * layer}.bias"]
            if layer < len(SIZES) - 2:
                h = np.maximum(h, 0.0)
        outs.append(h)
    r = np.stack(outs)  # [K, N, n], normalised
    bias = baseline + r.mean(axis=0) * t["output_std"] + t["output_mean"]
    var = r.var(axis=0, ddof=1) * t["output_std"] ** 2
    return bias, np.sqrt(aleatoric**2 + var)


def test_a_numpy_written_residual_file_loads_and_predicts_the_documented_formula(tmp_path: Path) -> None:
    arm = tg.Arm.mico()
    data = free_motion(arm, n=2000, seed=3)
    rng = np.random.default_rng(11)
    tensors = _tensors(rng)
    aleatoric = np.array([0.05, 0.06, 0.04, 0.02, 0.02, 0.01])
    residual_std = aleatoric * 1.1
    path = tmp_path / "residual.safetensors"
    meta = bias_model_metadata(
        "residual-mlp",
        DOF,
        SIZES,
        members=MEMBERS,
        residual_std=residual_std.tolist(),
        aleatoric_std=aleatoric.tolist(),
        joint_names=arm.joint_names,
    )
    safetensors.numpy.save_file(tensors, str(path), metadata=meta)
    model = tg.BiasModel.load(path)
    assert model.kind == "residual-mlp"
    np.testing.assert_array_equal(model.residual_std, residual_std)

    q, qd = data["q"][::20].copy(), data["qd"][::20].copy()
    g = np.array([arm.gravity_torques(x) for x in q])
    want_bias, want_std = _numpy_predict(tensors, g, q, qd, aleatoric)
    np.testing.assert_allclose(model.predict(q, qd), want_bias, rtol=0, atol=1e-6)
    bias, std = model.predict_with_std(q, qd)
    np.testing.assert_allclose(bias, want_bias, rtol=0, atol=1e-6)
    np.testing.assert_allclose(std, want_std, rtol=0, atol=1e-6)
    # The members disagree, so the sigma is above the noise level somewhere.
    assert (std > aleatoric + 1e-3).any()
    # One sample at a time gives the same.
    b0, s0 = model.predict_with_std(q[0], qd[0])
    np.testing.assert_allclose(b0, want_bias[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(s0, want_std[0], rtol=0, atol=1e-6)


def test_a_classic_baseline_file_loads_with_the_extended_terms_zero(tmp_path: Path) -> None:
    arm = tg.Arm.mico()
    data = free_motion(arm, n=400, seed=4)
    tensors = _tensors(np.random.default_rng(13))
    for name in ("coulomb_asymmetry", "eccentricity_sin", "eccentricity_cos", "ripple_order", "ripple_sin", "ripple_cos"):
        del tensors[f"baseline.{name}"]
    path = tmp_path / "classic.safetensors"
    meta = bias_model_metadata("residual-mlp", DOF, SIZES, members=MEMBERS, baseline="classic")
    safetensors.numpy.save_file(tensors, str(path), metadata=meta)
    model = tg.BiasModel.load(path)
    q, qd = data["q"][::20].copy(), data["qd"][::20].copy()
    g = np.array([arm.gravity_torques(x) for x in q])
    want_bias, _ = _numpy_predict(tensors, g, q, qd, np.zeros(DOF))
    np.testing.assert_allclose(model.predict(q, qd), want_bias, rtol=0, atol=1e-6)
    # An extended file without its extended tensors names the one missing.
    path2 = tmp_path / "missing.safetensors"
    meta2 = bias_model_metadata("residual-mlp", DOF, SIZES, members=MEMBERS)
    safetensors.numpy.save_file(tensors, str(path2), metadata=meta2)
    with pytest.raises(tg.FileFormatError, match="baseline.coulomb_asymmetry"):
        tg.BiasModel.load(path2)


def test_a_baseline_file_without_the_gear_ripple_loads_and_a_ripple_of_order_zero_must_vanish(tmp_path: Path) -> None:
    arm = tg.Arm.mico()
    data = free_motion(arm, n=400, seed=5)
    tensors = _tensors(np.random.default_rng(14))
    q, qd = data["q"][::20].copy(), data["qd"][::20].copy()
    g = np.array([arm.gravity_torques(x) for x in q])
    # The ripple's order matters: the file as written predicts the formula with it.
    path = tmp_path / "ripple.safetensors"
    safetensors.numpy.save_file(tensors, str(path), metadata=bias_model_metadata("residual-mlp", DOF, SIZES, members=MEMBERS))
    with_ripple, _ = _numpy_predict(tensors, g, q, qd, np.zeros(DOF))
    np.testing.assert_allclose(tg.BiasModel.load(path).predict(q, qd), with_ripple, rtol=0, atol=1e-6)
    # Written before the ripple: the seven extended tensors and baseline="extended".
    older = {k: v for k, v in tensors.items() if not k.startswith("baseline.ripple_")}
    path = tmp_path / "extended.safetensors"
    meta = bias_model_metadata("residual-mlp", DOF, SIZES, members=MEMBERS, baseline="extended")
    safetensors.numpy.save_file(older, str(path), metadata=meta)
    want, _ = _numpy_predict(older, g, q, qd, np.zeros(DOF))
    np.testing.assert_allclose(tg.BiasModel.load(path).predict(q, qd), want, rtol=0, atol=1e-6)
    assert np.abs(want - with_ripple).max() > 1e-3
    # Order 0 with a coefficient is refused, naming the joint.
    tensors["baseline.ripple_cos"][1] = 0.2
    path = tmp_path / "bad_order.safetensors"
    safetensors.numpy.save_file(tensors, str(path), metadata=bias_model_metadata("residual-mlp", DOF, SIZES, members=MEMBERS))
    with pytest.raises(tg.FileFormatError, match="baseline.ripple_cos"):
        tg.BiasModel.load(path)


def test_metadata_that_disagrees_with_the_tensors_names_the_tensor(tmp_path: Path) -> None:
    tensors = _tensors(np.random.default_rng(12))
    path = tmp_path / "bad_residual.safetensors"
    meta = bias_model_metadata("residual-mlp", DOF, SIZES, members=MEMBERS + 1)
    safetensors.numpy.save_file(tensors, str(path), metadata=meta)
    with pytest.raises(tg.FileFormatError, match=f"members.{MEMBERS}.0.weight"):
        tg.BiasModel.load(path)


def test_metadata_helper_checks_the_residual_layout() -> None:
    with pytest.raises(ValueError, match="needs layers 30"):
        bias_model_metadata("residual-mlp", DOF, [18, 8, 6], members=2)
    with pytest.raises(ValueError, match="members"):
        bias_model_metadata("residual-mlp", DOF, SIZES)
    with pytest.raises(ValueError, match="residual-mlp"):
        bias_model_metadata("full-state-mlp", DOF, [18, 8, 6], members=2)
    with pytest.raises(ValueError, match="baseline"):
        bias_model_metadata("residual-mlp", DOF, SIZES, members=2, baseline="quadratic")


def test_training_reports_the_residual_gain_and_can_switch_it_off() -> None:
    # Sensors that read 1.1 x gravity, an offset and Coulomb friction: all of it is in the
    # physics baseline, so what the members learn is noise and the held-out gain shrinks it.
    data = free_motion(tg.Arm.mico(), n=8000)
    args = (data["q"], data["qd"], data["tau"])
    shrunk = tg.BiasModel.train("residual-mlp", *args, t=data["t"], block_len=200, hidden=[8])
    report = shrunk.training_report
    assert report is not None
    gain = np.asarray(report["residual_gain"])
    assert gain.shape == (6,) and np.all((gain >= 0.0) & (gain <= 1.0))
    assert gain.mean() < 0.5  # measured 0.09 (0.21, 0, 0.04, 0, 0.27, 0)
    whole = tg.BiasModel.train(
        "residual-mlp", *args, t=data["t"], block_len=200, hidden=[8], residual_gain_holdout=0.0
    )
    assert whole.training_report is not None
    np.testing.assert_array_equal(whole.training_report["residual_gain"], np.ones(6))
    with pytest.raises(tg.InputError, match="residual_gain_holdout"):
        tg.BiasModel.train("residual-mlp", *args, t=data["t"], block_len=200, residual_gain_holdout=0.95)


def test_the_gear_ripple_is_fitted_when_asked_for() -> None:
    # A wrist ripple of 8 cycles per turn on joint 4, whose sweep covers more than its period.
    data = free_motion(tg.Arm.mico(), n=20000, seed=6)
    tau = data["tau"].copy()
    tau[:, 3] += 0.05 * np.sin(8.0 * data["q"][:, 3] + 0.4)
    args = (data["q"], data["qd"], tau)
    plain = tg.BiasModel.train("model-based", *args, t=data["t"], block_len=200)
    ripple = tg.BiasModel.train("model-based", *args, t=data["t"], block_len=200, gear_ripple=True)
    assert ripple.residual_std[3] < 0.7 * plain.residual_std[3], (plain.residual_std, ripple.residual_std)
    # Saved with its order, and read back predicting the same.
    q, qd = data["q"][::97].copy(), data["qd"][::97].copy()
    again = tg.BiasModel.from_bytes(ripple.to_bytes())
    np.testing.assert_array_equal(again.predict(q, qd), ripple.predict(q, qd))
