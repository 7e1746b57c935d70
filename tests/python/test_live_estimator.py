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
