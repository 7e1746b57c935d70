"""Writing bias-model files from other tools (PyTorch, numpy): the safetensors metadata.

A tactile-grasp bias model file is a safetensors file whose tensors carry PyTorch
``nn.Sequential`` state-dict names and whose ``__metadata__`` says what the network computes.
:func:`bias_model_metadata` builds that metadata, so that a network trained in PyTorch can be
saved with ``safetensors.torch.save_file`` and loaded by :meth:`tactile_grasp.BiasModel.load`
(and so run inside the Rust controller).

The full-state model (``kind="full-state-mlp"``) is one network
``nn.Sequential(Linear(3n, h1), ReLU(), Linear(h1, h2), ReLU(), Linear(h2, n))`` on the features
``[sin q_1..n, cos q_1..n, dir(qd_1)..dir(qd_n)]`` with ``dir(qd) = tanh(qd / eps)``. Besides
the layers' ``"0.weight"``, ``"0.bias"``, ``"2.weight"``, ... it needs four normalisation
tensors: ``input_mean``, ``input_std`` (3n values) and ``output_mean``, ``output_std``
(n values), with ``y = net((x - input_mean) / input_std) * output_std + output_mean``.
The paper model (``kind="paper-mlp"``) is one such network per joint j, mapping
``[q_j, dir(qd_j)]`` to ``tau_bias_j``, with every tensor name prefixed by ``"joint{j}."``.

The residual model (``kind="residual-mlp"``) is the model-based baseline
``gravity_scale_i g_i(q) + offset_i + coulomb_i dir(qd_i) + viscous_i qd_i
+ coulomb_asymmetry_i |dir(qd_i)| + eccentricity_sin_i sin(q_i) + eccentricity_cos_i cos(q_i)
+ ripple_sin_i sin(n_i q_i) + ripple_cos_i cos(n_i q_i)`` with ``n_i = ripple_order_i``, the gear
ripple's cycles per turn (a whole number from 0 to 4096; 0 for none, and then both its
coefficients must be 0)
(tensors ``baseline.gravity_scale``, ``baseline.offset``, ``baseline.coulomb``,
``baseline.viscous``, ``baseline.coulomb_asymmetry``, ``baseline.eccentricity_sin``,
``baseline.eccentricity_cos``, ``baseline.ripple_order``, ``baseline.ripple_sin``,
``baseline.ripple_cos``, each of n values; g from the bundled Mico URDF; with
``baseline="extended"`` only the first seven, with ``baseline="classic"`` only the first four)
plus the mean of K networks
``members.{k}.0.weight``, ``members.{k}.0.bias``, ``members.{k}.2.weight``, ... (an
``nn.ModuleList`` of ``nn.Sequential``) on the 5n features
``[sin q, cos q, dir(qd), |dir(qd)|, qd]`` (blocks of n), sharing one ``input_mean``,
``input_std`` (5n) and ``output_mean``, ``output_std`` (n). Its sigma is
``sqrt(aleatoric_std^2 + output_std^2 * var_k(members))`` with the unbiased (K - 1) variance.

Example (PyTorch is not needed by tactile_grasp itself)::

    import safetensors.torch, torch
    from tactile_grasp.model_format import bias_model_metadata
    tensors = {k: v.float() for k, v in net.state_dict().items()}
    tensors |= {"input_mean": x_mean, "input_std": x_std, "output_mean": y_mean, "output_std": y_std}
    safetensors.torch.save_file(tensors, "bias.safetensors",
                                metadata=bias_model_metadata("full-state-mlp", dof=6, layers=[18, 64, 64, 6]))
"""

from __future__ import annotations

import json
from collections.abc import Sequence

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "bias_model_metadata"]

FORMAT_NAME = "tactile-grasp-bias"
FORMAT_VERSION = "1"

_FEATURES = {"paper-mlp": "q_dir", "full-state-mlp": "sin_cos_dir", "residual-mlp": "sin_cos_dir_absdir_qd"}
_BASELINES = {
    "ripple": "gravity_offset_coulomb_viscous_asymmetry_eccentricity_ripple",
    "extended": "gravity_offset_coulomb_viscous_asymmetry_eccentricity",
    "classic": "gravity_offset_coulomb_viscous",
}


def bias_model_metadata(
    kind: str,
    dof: int,
    layers: Sequence[int],
    *,
    residual_std: Sequence[float] | None = None,
    direction: str = "tanh",
    direction_eps: float = 0.01,
    joint_names: Sequence[str] | None = None,
    members: int | None = None,
    aleatoric_std: Sequence[float] | None = None,
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    baseline: str = "ripple",
) -> dict[str, str]:
    """The ``__metadata__`` of a bias-model file for an MLP trained elsewhere.

    Args:
        kind: ``"full-state-mlp"``, ``"paper-mlp"`` or ``"residual-mlp"``.
        dof: Number of joints.
        layers: Layer widths including input and output, e.g. ``[18, 64, 64, 6]`` for the
            full-state model of 6 joints, ``[2, 32, 32, 1]`` for each network of the paper model,
            ``[30, 32, 6]`` for each member of the residual model of 6 joints.
        residual_std: Per-joint standard deviation of the calibrated residual (N m) on held-out
            data; the controller propagates it into the wrench uncertainty. Default 0.
        direction: ``"tanh"`` (``tanh(qd / eps)``) or ``"deadband"`` (0 inside ``|qd| < eps``,
            else the sign).
        direction_eps: The ``eps`` of the direction feature, rad/s.
        joint_names: URDF joint names, checked against the robot when given.
        members: ``"residual-mlp"`` only (required): the number K of ensemble members.
        aleatoric_std: ``"residual-mlp"`` only: per-joint aleatoric std (N m) under the members'
            spread; default ``residual_std``.
        gravity: ``"residual-mlp"`` only: the gravity vector of the baseline (base frame, m/s^2);
            the baseline's robot is the bundled Mico.
        baseline: ``"residual-mlp"`` only: ``"ripple"`` (the ten baseline tensors, as Rust
            writes them), ``"extended"`` (the seven without the gear ripple) or ``"classic"``
            (gravity scale, offset, Coulomb and viscous friction only).

    Raises:
        ValueError: an unknown kind or direction, or sizes that do not fit the kind.
    """
    if kind not in _FEATURES:
        raise ValueError(f"kind must be one of {sorted(_FEATURES)}, got {kind!r}")
    if direction not in ("tanh", "deadband"):
        raise ValueError(f"direction must be 'tanh' or 'deadband', got {direction!r}")
    layers = [int(n) for n in layers]
    expected = {"full-state-mlp": (3 * dof, dof), "paper-mlp": (2, 1), "residual-mlp": (5 * dof, dof)}[kind]
    if len(layers) < 2 or (layers[0], layers[-1]) != expected:
        raise ValueError(f"a {kind} model of {dof} joints needs layers {expected[0]} -> ... -> {expected[1]}, got {layers}")
    std = [0.0] * dof if residual_std is None else [float(s) for s in residual_std]
    if len(std) != dof:
        raise ValueError(f"residual_std needs {dof} values, got {len(std)}")
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "dof": str(dof),
        "residual_std": json.dumps(std),
        "direction": json.dumps({"kind": direction, "eps": float(direction_eps)}),
        "features": _FEATURES[kind],
        "layers": json.dumps(layers),
        "activation": "relu",
        "normalization": "y = net((x - input_mean) / input_std) * output_std + output_mean",
    }
    if joint_names is not None:
        if len(joint_names) != dof:
            raise ValueError(f"joint_names needs {dof} names, got {len(joint_names)}")
        meta["joint_names"] = json.dumps(list(joint_names))
    if kind == "residual-mlp":
        if members is None or int(members) < 1:
            raise ValueError(f"a residual-mlp model needs members >= 1, got {members!r}")
        meta["members"] = str(int(members))
        if baseline not in _BASELINES:
            raise ValueError(f"baseline must be one of {sorted(_BASELINES)}, got {baseline!r}")
        meta["baseline"] = _BASELINES[baseline]
        meta["robot"] = "bundled-mico"
        g = [float(v) for v in gravity]
        if len(g) != 3:
            raise ValueError(f"gravity needs 3 values, got {len(g)}")
        meta["gravity"] = json.dumps(g)
        meta["normalization"] = (
            "y = baseline + mean_k(members[k]((x - input_mean) / input_std)) * output_std + output_mean"
        )
        if aleatoric_std is not None:
            a = [float(v) for v in aleatoric_std]
            if len(a) != dof:
                raise ValueError(f"aleatoric_std needs {dof} values, got {len(a)}")
            meta["aleatoric_std"] = json.dumps(a)
    elif members is not None or aleatoric_std is not None:
        raise ValueError("members and aleatoric_std apply to kind 'residual-mlp' only")
    return meta
