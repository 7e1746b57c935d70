"""tactile_grasp.LiveEstimator: estimate one joint state at a time, without ROS.

On the messages of a ROS 2 bag it gives estimate's rows bit for bit (the same policy ticked by
the same loop); messages are matched by name; duplicates and older stamps are ignored and
counted; a bad message raises LiveInputError naming the joint or field and changes nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg

from conftest import free_motion
from test_ros_bag import ARM, EPOCH_NS, write_bag


@pytest.fixture(scope="module")
def model() -> tg.BiasModel:
    data = tg.Sim.collect_free_motion(5.0, seed=0)
    return tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"])


@pytest.fixture(scope="module")
def touched(model: tg.BiasModel) -> dict[str, np.ndarray]:
    """1.5 s of free motion with a push on joint 2 from 1.0 s: a contact event in it."""
    data = free_motion(tg.Arm.mico(), n=1500, inertia=False)
    data["tau"] = data["tau"].copy()
    data["tau"][1000:, 1] += 3.0
    return data


def feed(est: tg.LiveEstimator, data: dict[str, np.ndarray]) -> list[dict]:
    rows = []
    for k, t in enumerate(data["t"]):
        ns = EPOCH_NS + round(t * 1e9)
        r = est.update(ns // 10**9, ns % 10**9, ARM, data["q"][k], data["qd"][k], data["tau"][k])
        assert isinstance(r, dict)
        rows.append(r)
    return rows


def test_live_rows_equal_estimate_bit_for_bit(tmp_path: Path, model: tg.BiasModel, touched: dict) -> None:
    bag = tmp_path / "touched.mcap"
    write_bag(bag, touched)
    offline = tg.estimate(bag, model)
    est = tg.LiveEstimator(model, rate_hz=offline["rate_hz"])
    rows = feed(est, touched)
    for key in ("wrench_hand", "wrench_filtered", "sigma_hand"):
        np.testing.assert_array_equal(np.array([r[key] for r in rows]), offline[key], err_msg=key)
    np.testing.assert_array_equal([r["contact"] for r in rows], offline["contact"])
    np.testing.assert_array_equal([r["t"] for r in rows], offline["t"])
    events = [(r["t"], r["event"]) for r in rows if r["event"] is not None]
    assert events == [(e["t"], e["kind"]) for e in offline["events"]] and events
    assert rows[0]["taring"] and not rows[-1]["taring"]
    assert est.samples == len(rows) and est.counts() == {"accepted": len(rows), "duplicate": 0, "out_of_order": 0}
    assert len(rows[-1]["tau_int"]) == 6 and np.all(np.isfinite(rows[-1]["tau_bias"]))


def test_names_in_any_order_duplicates_and_bad_messages(model: tg.BiasModel, touched: dict) -> None:
    est = tg.LiveEstimator(model, rate_hz=1000.0)
    q, qd, tau = touched["q"][0], touched["qd"][0], touched["tau"][0]
    order = [5, 0, 4, 1, 3, 2]
    names = [ARM[i] for i in order] + ["m1n6s200_joint_finger_1"]
    first = est.update(100, 0, names, [*q[order], 0.3], [*qd[order], 0.0], [*tau[order], 0.1])
    ref = tg.LiveEstimator(model, rate_hz=1000.0).update(100, 0, ARM, q, qd, tau)
    np.testing.assert_array_equal(first["wrench_base"], ref["wrench_base"])
    assert est.update(100, 0, ARM, q, qd, tau) == "duplicate"
    assert est.update(99, 999_999_999, ARM, q, qd, tau) == "out_of_order"
    with pytest.raises(tg.LiveInputError, match="m1n6s200_joint_6"):
        est.update(100, 1_000_000, ARM[:5], q[:5], qd[:5], tau[:5])
    bad = tau.copy()
    bad[2] = np.nan
    with pytest.raises(tg.LiveInputError, match="m1n6s200_joint_3"):
        est.update(100, 2_000_000, ARM, q, qd, bad)
    with pytest.raises(tg.LiveInputError, match="nanosec"):
        est.update(100, 1_000_000_000, ARM, q, qd, tau)
    assert est.counts() == {"accepted": 1, "duplicate": 1, "out_of_order": 1}
    # Nothing changed: the next good message is the second sample.
    nxt = est.update(100, 1_000_000, ARM, q, qd, tau)
    assert nxt["t"] == pytest.approx(1e-3) and est.samples == 2


def test_bad_settings_are_refused_by_name(model: tg.BiasModel) -> None:
    with pytest.raises(tg.InputError, match="model"):
        tg.LiveEstimator(42, rate_hz=1000.0)  # type: ignore[arg-type]
    with pytest.raises(tg.TactileGraspError, match="rate"):
        tg.LiveEstimator(model, rate_hz=float("nan"))
    with pytest.raises(tg.TactileGraspError):
        tg.LiveEstimator(model, rate_hz=1000.0, params="no_such_set")


# -- any arm: the robot the model file stores ----------------------------------------------------

#: The Franka Panda's dynamics (the calibration crate's fixture) and its chain to the hand.
PANDA_URDF = Path(__file__).resolve().parents[2] / "data" / "panda" / "panda_dynamics.urdf"
PANDA_BASE, PANDA_HAND = "panda_link0", "panda_hand"
#: franka_ros's ready pose, away from the singularities (rad).
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def panda() -> tg.Arm:
    return tg.Arm.from_urdf(PANDA_URDF, PANDA_BASE, PANDA_HAND)


def panda_free_motion(n: int, push_from: int | None = None, inertia: bool = False) -> dict[str, np.ndarray]:
    """Synthetic free motion of the Panda at 1 kHz around its ready pose, with
    sensors that read 1.1 x gravity, an offset and Coulomb friction (with ``inertia``, the arm's
    inertial torque too, which training takes out); with ``push_from``, 3 N m more on joint 2
    from that sample on (a contact). The Mico's is conftest.free_motion."""
    arm = panda()
    rng = np.random.default_rng(1)
    t = np.arange(n) * 1e-3
    phase, freq = rng.uniform(0, 2 * np.pi, 7), rng.uniform(0.3, 0.8, 7)
    q = PANDA_READY + 0.3 * np.sin(2 * np.pi * freq * t[:, None] + phase)
    qd = 0.3 * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None] + phase)
    tau = 1.1 * np.array([arm.gravity_torques(x) for x in q]) + 0.05 + 0.3 * np.tanh(qd / 0.01)
    if inertia:
        qdd = -0.3 * (2 * np.pi * freq) ** 2 * np.sin(2 * np.pi * freq * t[:, None] + phase)
        tau += np.array([arm.inverse_dynamics(a, b, c) - arm.inverse_dynamics(a, b, 0 * c) for a, b, c in zip(q, qd, qdd)])
    if push_from is not None:
        tau[push_from:, 1] += 3.0
    return {"t": t, "q": q, "qd": qd, "tau": tau}


def save_panda_model(path: Path) -> Path:
    """A physics-baseline model of the Panda trained on 3 s of its free motion, saved: the file
    stores the Panda's URDF and links."""
    data = panda_free_motion(3000, inertia=True)
    tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], t=data["t"], arm=panda()).save(path)
    return path


def test_a_seven_joint_model_serves_its_own_arm(tmp_path: Path) -> None:
    path = save_panda_model(tmp_path / "panda.safetensors")
    est = tg.LiveEstimator(path, rate_hz=1000.0)
    names = panda().joint_names
    assert est.joint_names == names and len(names) == 7
    assert (est.base_link, est.hand_link) == (PANDA_BASE, PANDA_HAND)
    data = panda_free_motion(1500, push_from=1000)
    order = [6, 2, 0, 5, 1, 4, 3]
    rows = []
    for k in range(len(data["t"])):
        r = est.update(10 + k // 1000, k % 1000 * 1_000_000, [names[i] for i in order], data["q"][k][order], data["qd"][k][order], data["tau"][k][order])
        assert isinstance(r, dict)
        rows.append(r)
    wrench = np.array([r["wrench_filtered"] for r in rows])
    assert np.all(np.isfinite(wrench)) and len(rows[-1]["tau_int"]) == 7
    # The push shows as a force at the hand, and as joint 2's interaction torque.
    assert np.abs(wrench[:900, :3]).max() < 0.5 < np.abs(wrench[-1, :3]).max()
    assert rows[-1]["tau_int"][1] == pytest.approx(3.0, abs=0.5)
    with pytest.raises(tg.LiveInputError, match="panda_joint7"):
        est.update(20, 0, names[:6], data["q"][0][:6], data["qd"][0][:6], data["tau"][0][:6])
    # The same arm given is the model's; another (chain or arm) is refused naming both.
    assert tg.LiveEstimator(path, rate_hz=1000.0, arm=panda()).joint_names == names
    with pytest.raises(tg.ModelError, match=r"'panda'.*tip link 'panda_hand'.*tip link 'panda_link8'"):
        tg.LiveEstimator(path, rate_hz=1000.0, arm=tg.Arm.from_urdf(PANDA_URDF, PANDA_BASE, "panda_link8"))
    with pytest.raises(tg.ModelError, match=r"'panda'.*'m1n6s200'"):
        tg.LiveEstimator(path, rate_hz=1000.0, arm=tg.Arm.mico())


def test_a_model_fitted_to_the_mico_serves_the_mico(model: tg.BiasModel) -> None:
    est = tg.LiveEstimator(model, rate_hz=1000.0)
    mico = tg.Arm.mico()
    assert est.joint_names == mico.joint_names and (est.base_link, est.hand_link) == (mico.base_link, mico.tip_link)
    with pytest.raises(tg.ModelError, match="robot mismatch"):
        tg.LiveEstimator(model, rate_hz=1000.0, arm=panda())
