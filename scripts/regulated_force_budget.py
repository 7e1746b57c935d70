"""Where a regulated grasp's force error comes from, per joint and at the hand.

Reads the recording of one simulated grasp (``tactile-grasp grasp ... --out DIR``, then
``DIR/run.mcap``) and splits the estimate's error between two stretches of it, the approach
just before the detected contact (where the zero was last tracked) and the settled window
(where the regulated force is read), into

- the calibration's own part: its predicted bias minus the oracle's (the simulated sensor's
  exact deterministic bias), the part a better calibration could remove;
- the gain error acting on the contact's own torque, which no calibration from (q, qd) sees;
- the rest of what the oracle too would leave: the drift since the zero froze, noise, vibration.

Only the change between the two stretches reaches the settled window's force, since the zero
taken on the approach removes the rest.

    python scripts/regulated_force_budget.py RUN.mcap CONTACT_S WINDOW_START_S WINDOW_END_S

The sensor's parameters are read from the simulation's defaults in ``crates/sim/src/bias.rs``
(a recording of a simulation with other sensor parameters is not decomposed right). Writes
nothing; prints the split. Needs the ``tactile_grasp`` module and numpy.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

import tactile_grasp as tg

BIAS_SOURCE = Path(__file__).resolve().parent.parent / "crates" / "sim" / "src" / "bias.rs"
FIELDS = (
    "offset",
    "gain_error",
    "eccentricity",
    "eccentricity_phase",
    "coulomb_positive",
    "coulomb_negative",
    "viscous",
    "ripple",
    "ripple_order",
    "ripple_phase",
)


def default_sensor() -> dict[str, np.ndarray | float]:
    """The fields of ``impl Default for SensorBias``, parsed from its source."""
    text = BIAS_SOURCE.read_text()
    block = text.split("impl Default for SensorBias", 1)[1].split("\n    }\n}", 1)[0]
    sensor: dict[str, np.ndarray | float] = {}
    for name in FIELDS:
        found = re.search(rf"\b{name}: \[([^\]]*)\]", block)
        if found is None:
            raise SystemExit(f"{BIAS_SOURCE}: field '{name}' not found in SensorBias::default")
        sensor[name] = np.array([float(v) for v in found.group(1).split(",") if v.strip()])
    found = re.search(r"\bsign_velocity: ([0-9.eE+-]+)", block)
    if found is None:
        raise SystemExit(f"{BIAS_SOURCE}: field 'sign_velocity' not found in SensorBias::default")
    sensor["sign_velocity"] = float(found.group(1))
    return sensor


def oracle_bias(arm: tg.Arm, s: dict, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Rigid-body torque at rest acceleration plus the sensor's deterministic bias
    (``SensorBias::deterministic``), as the oracle calibration predicts it."""
    tau = arm.inverse_dynamics(q, qd, np.zeros(6))
    sign = np.tanh(qd / s["sign_velocity"])
    return (
        tau
        + s["offset"]
        + s["gain_error"] * tau
        + s["eccentricity"] * np.sin(q + s["eccentricity_phase"])
        + 0.5 * (s["coulomb_positive"] + s["coulomb_negative"]) * sign
        + 0.5 * (s["coulomb_positive"] - s["coulomb_negative"]) * np.abs(sign)
        + s["viscous"] * qd
        + s["ripple"] * np.sin(s["ripple_order"] * q + s["ripple_phase"])
    )


def main(argv: list[str]) -> None:
    if len(argv) != 5:
        raise SystemExit(__doc__)
    path = argv[1]
    contact, start, end = (float(v) for v in argv[2:5])
    run = tg.read_recording(path)
    joints, torques = run["/joint_states"], run["/joint_torques"]
    t = joints["t"]
    q = np.stack([joints[f"joints[{i}].position"] for i in range(6)], 1)
    qd = np.stack([joints[f"joints[{i}].velocity"] for i in range(6)], 1)

    def column(name: str) -> np.ndarray:
        return np.stack([torques[f"{name}[{i}]"] for i in range(6)], 1)

    measured, predicted, external = column("measured"), column("bias"), column("true_external")
    arm, sensor = tg.Arm.mico(), default_sensor()
    oracle = np.array([oracle_bias(arm, sensor, q[k], qd[k]) for k in range(len(t))])
    # The zero follows the approach until the contact; its last 2 s, without the final 0.3 s
    # in which the touch may already build.
    approach = (t > contact - 2.0) & (t < contact - 0.3)
    window = (t >= start) & (t <= end)
    if not approach.any() or not window.any():
        raise SystemExit(f"{path}: no samples in the approach or the window")
    q_window = q[window].mean(0)
    gain_on_contact = -sensor["gain_error"] * external
    parts = {
        "the calibration's own (model - oracle)": -(predicted - oracle),
        "the gain error on the contact torque": gain_on_contact,
        "drift, noise, vibration (the rest the oracle leaves)": (measured - oracle + external)
        - gain_on_contact,
    }
    np.set_printoptions(precision=3, suppress=True)
    print(f"mean joint speeds, approach {qd[approach].mean(0)}, window {qd[window].mean(0)} rad/s")
    print(f"joint moves from the approach to the window {q_window - q[approach].mean(0)} rad")
    total = np.zeros(6)
    for name, error in parts.items():
        change = error[window].mean(0) - error[approach].mean(0)
        hand = -np.asarray(arm.wrench_from_torques(q_window, change))
        total += hand
        print(f"{name}: per joint {change} N m; at the hand f = {hand[:3]} N")
    estimated = run["/wrench/estimated"]["force.z"][window].mean()
    true = run["/wrench/true"]["force.z"][window].mean()
    print(f"sum at the hand f_z {total[2]:+.3f} N; the window's estimated - true f_z "
          f"{estimated - true:+.3f} N (estimated {estimated:.3f}, true {true:.3f})")


if __name__ == "__main__":
    main(sys.argv)
