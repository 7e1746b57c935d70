"""Train a bias model (the deep calibration) from a CSV of free motion, score it on held-out
data, save it and load it back.

    python examples/python/train_from_csv.py

The CSV has one row per sample of motion that touches nothing: t, q1..q6, qd1..qd6,
tau1..tau6 (s, rad, rad/s, N m), as `tactile-grasp collect` writes it or as you export it from
your arm's log. Here the simulation records 30 s of it first.
"""

from __future__ import annotations

import numpy as np

import tactile_grasp as tg
from _common import out_dir

out = out_dir()
csv = out / "free_motion.csv"

# 1. Free motion in the simulation, written as the CSV a real arm's log would give.
data = tg.Sim.collect_free_motion(30.0, seed=0)
header = ",".join(["t"] + [f"{p}{j}" for p in ("q", "qd", "tau") for j in range(1, 7)])
np.savetxt(csv, np.column_stack([data["t"], data["q"], data["qd"], data["tau"]]),
           delimiter=",", header=header, comments="")

# 2. Read it back: columns 1-6 are q, 7-12 qd, 13-18 tau (the bindings take C-contiguous arrays,
#    so each column block is copied out of the table).
rows = np.loadtxt(csv, delimiter=",", skiprows=1)
t, q, qd, tau = (np.ascontiguousarray(rows[:, c]) for c in (0, slice(1, 7), slice(7, 13), slice(13, 19)))
print(f"read {len(t)} samples from {csv}")

# 3. Train. `model-based` fits the physics (URDF gravity, offsets, friction) in under a second;
#    the paper's per-joint MLP trains small networks (5 epochs here; the demo trains 50). A fifth
#    of the data, in blocks, is held out for the training report.
#    `epochs` applies to the networks only: the least-squares fit would warn that it ignores it.
for kind, settings in (("model-based", {}), ("paper-mlp", {"epochs": 5})):
    model = tg.BiasModel.train(kind, q, qd, tau, t=t, **settings)
    # 4. Score it: per joint, and as the force error at the hand, which the contact test sees.
    ev = model.evaluate(q, qd, tau, t=t)
    raw, left = ev["raw_wrench"]["force_rms"], ev["residual_wrench"]["force_rms"]
    print(f"{kind:>12}: hand force error (RMS) raw {raw:.2f} N -> {left:.3f} N")

    # 5. Save (safetensors in PyTorch's state_dict layout) and load it back.
    path = out / f"model_{kind}.safetensors"
    model.save(path)
    loaded = tg.BiasModel.load(path, arm=tg.Arm.mico())
    assert loaded.kind == kind
    assert np.allclose(loaded.predict(q[:10], qd[:10]), model.predict(q[:10], qd[:10]))
    print(f"{'':>12}  saved to {path}")
