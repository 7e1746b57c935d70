"""ControllerParams and TactileController: the estimate against the kinematics (tau = J^T F
with the sensed reaction convention), the command against the Jacobian, state, faults, and the
boundary behaviour."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg

# Raw estimates: no low-pass, no threshold, so a single tick is comparable with the kinematics.
RAW = {"estimator.low_pass_hz": 0.0, "estimator.deadband_force": [0.0] * 3, "estimator.deadband_torque": [0.0] * 3}


def test_bundled_params() -> None:
    names = tg.ControllerParams.bundled_names()
    assert {"default", "table1", "table1-published", "experiment"} <= set(names)
    for name in names:
        p = tg.ControllerParams.named(name)
        # Sets equal to an earlier one (table1 is the default's values) repr as that one.
        assert repr(p).startswith("ControllerParams.named(")
        assert eval(repr(p), {"ControllerParams": tg.ControllerParams}) == p
        assert tg.ControllerParams.from_toml_string(p.to_toml_string()) == p
    d = tg.ControllerParams().to_dict()
    assert d["laws"]["alpha_vz"] == 0.4 and d["laws"]["v_dz"] == 0.0055
    assert tg.ControllerParams.named("experiment").to_dict()["laws"]["alpha_wx"] == 0.0025
    assert tg.ControllerParams() == tg.ControllerParams.named("default")
    assert tg.ControllerParams() != tg.ControllerParams.named("experiment")


def test_replace_validates_and_reprs_as_a_diff() -> None:
    p = tg.ControllerParams().replace({"laws.v_dz": 0.01, "closing.rule": "convergence"})
    assert p.to_dict()["laws"]["v_dz"] == 0.01
    assert repr(p) == "ControllerParams.named('default').replace({'closing.rule': 'convergence', 'laws.v_dz': 0.01})"
    assert eval(repr(p), {"ControllerParams": tg.ControllerParams}) == p
    with pytest.raises(tg.InputError, match=r"unknown parameter 'laws.v_zz' \('laws' has: "):
        p.replace({"laws.v_zz": 1.0})
    with pytest.raises(tg.InputError, match="parameter 'laws.alpha_vz' must be a number, got 'x'"):
        p.replace({"laws.alpha_vz": "x"})
    with pytest.raises(tg.InputError, match="laws.alpha_vz"):
        p.replace({"laws.alpha_vz": -1.0})
    with pytest.raises(tg.InputError, match="a sequence of 3 values"):
        p.replace({"laws.b_v": [1.0, 2.0]})
    with pytest.raises(tg.InputError, match="closing.rule"):
        p.replace({"closing.rule": "sometimes"})


def test_parameters_by_name_and_attribute() -> None:
    p = tg.ControllerParams()
    assert p["laws.v_dz"] == 0.0055 and p.laws.v_dz == 0.0055
    assert p["closing.rule"] == "latched" and p.closing.rule == "latched"
    assert p["laws.b_v"] == [1.0, 1.0, 1.0] and p.laws.align_before_contact is False
    table = tg.ControllerParams.parameters()
    assert ("closing.contact_force", "N", "finite and > 0 N") in table
    # The table is every parameter, and to_dict's keys are the table's.
    assert sorted(k for k, _, _ in table) == sorted(f"{s}.{f}" for s, d in p.to_dict().items() for f in d)
    assert all(p[key] == p.to_dict()[key.split(".")[0]][key.split(".")[1]] for key, _, _ in table)
    with pytest.raises(tg.InputError, match=r"unknown parameter 'laws.v_zz' \('laws' has: v_dz"):
        p["laws.v_zz"]
    with pytest.raises(AttributeError, match="laws.v_zz"):
        p.laws.v_zz
    assert not hasattr(p, "lawz") and getattr(p.laws, "v_zz", None) is None
    with pytest.raises(AttributeError, match=r"immutable: use p.replace\(\{'laws.v_dz': \.\.\.\}\)"):
        p.laws.v_dz = 0.01
    assert "v_dz" in dir(p.laws) and repr(p.laws).startswith("ParamsSection('laws', v_dz=0.0055")
    # The same messages as a file's: the field, the value and the range, from the one table.
    with pytest.raises(tg.InputError, match=r"closing.contact_force = -1 in .*: must be finite and > 0 N"):
        p.replace({"closing.contact_force": -1.0})
    with pytest.raises(tg.InputError, match=r"laws.b_v\[1\] = -1 .*: must be finite, in \[0, 100\] 1/s"):
        p.replace({"laws.b_v": [1.0, -1.0, 1.0]})
    with pytest.raises(tg.InputError, match="parameter 'laws.align_before_contact' must be a bool, got 1"):
        p.replace({"laws.align_before_contact": 1})
    with pytest.raises(tg.InputError, match="must be one of 'latched', 'convergence', 'regulated', 'disabled'"):
        p.replace({"closing.rule": "sometimes"})
    # Bounds that name another parameter are checked once every change is made: any order works.
    fast = {"laws.v_dz": 0.1, "estimator.tare_time": 0.0, "safety.max_linear_speed": 0.2}
    assert p.replace(fast)["laws.v_dz"] == 0.1
    with pytest.raises(tg.InputError, match=r"laws.v_dz = 0.1 .*safety.max_linear_speed"):
        p.replace({"laws.v_dz": 0.1, "estimator.tare_time": 0.0})
    # The controller's parameters read the same way.
    ctrl = tg.TactileController(tg.BiasModel.none(), p.replace({"closing.contact_force": 2.0}))
    assert ctrl.params["closing.contact_force"] == 2.0 and ctrl.params.closing.contact_force == 2.0


def test_params_files_and_pickle(tmp_path: Path) -> None:
    p = tg.ControllerParams().replace({"laws.alpha_vz": 0.5})
    path = tmp_path / "mine.toml"
    p.save(path)
    assert tg.ControllerParams.from_toml(path) == p
    assert pickle.loads(pickle.dumps(p)) == p
    ctrl = tg.TactileController(tg.BiasModel.none(), str(path))
    assert ctrl.params == p
    assert tg.TactileController(tg.BiasModel.none(), path).params == p
    with pytest.raises(tg.MissingFileError):
        tg.ControllerParams.from_toml(tmp_path / "missing.toml")
    with pytest.raises(tg.MissingFileError):
        tg.TactileController(tg.BiasModel.none(), str(tmp_path / "missing.toml"))
    path.write_text(p.to_toml_string().replace("alpha_vz = 0.5", "alpha_vz = 0.5\nalpha_extra = 1.0"))
    with pytest.raises(tg.FileFormatError, match="alpha_extra"):
        tg.ControllerParams.from_toml(path)
    with pytest.raises(tg.InputError, match="unknown parameter set 'fast'"):
        tg.TactileController(tg.BiasModel.none(), "fast")


def _hand_jacobian(arm: tg.Arm, q: np.ndarray) -> np.ndarray:
    return arm.jacobian(q, frame="hand")


def test_static_contact_reads_as_the_reaction_wrench(arm: tg.Arm, home: np.ndarray) -> None:
    # Convention (docs/FRAMES.md): in static contact tau_s = g(q) - J^T F_hand, with F_hand the
    # wrench ON the hand. A gravity-exact bias model leaves F_hand.
    data = _gravity_data(arm)
    # These torques are exactly g(q), with no inertial part to take out.
    bias = tg.BiasModel.train("model-based", data["q"], data["qd"], data["tau"], block_len=200, remove_inertia=False)
    # The paper's parameter set: no tare (the default tares the first 0.2 s of free space).
    ctrl = tg.TactileController(bias, tg.ControllerParams.named("table1").replace(RAW), rate_hz=1000.0)
    f_hand = np.array([0.4, -0.3, -2.5, 0.02, -0.01, -0.0625])
    tau_s = arm.gravity_torques(home) - _hand_jacobian(arm, home).T @ f_hand
    ctrl.step(home, np.zeros(6), tau_s)
    np.testing.assert_allclose(ctrl.wrench_raw, f_hand, atol=1e-6)
    np.testing.assert_allclose(ctrl.wrench, f_hand, atol=1e-6)
    np.testing.assert_allclose(ctrl.tau_int, tau_s - ctrl.tau_bias, atol=1e-12)
    r = arm.forward(home)[:3, :3]
    np.testing.assert_allclose(ctrl.wrench_base[:3], r @ f_hand[:3], atol=1e-6)
    # The same estimate through the kinematics binding: tau_ext = tau_bias - tau_s.
    np.testing.assert_allclose(arm.wrench_from_torques(home, ctrl.tau_bias - tau_s), ctrl.wrench_raw, atol=1e-12)


def test_wrench_sigma_is_the_propagated_residual(arm: tg.Arm, home: np.ndarray) -> None:
    sigma_tau = np.array([0.05, 0.1, 0.08, 0.02, 0.02, 0.01])
    ctrl = tg.TactileController(tg.BiasModel.none(residual_std=sigma_tau), tg.ControllerParams().replace(RAW))
    ctrl.step(home, np.zeros(6), np.zeros(6))
    m = np.linalg.inv(_hand_jacobian(arm, home).T)  # F_hand = J_hand^-T tau
    np.testing.assert_allclose(ctrl.wrench_sigma, np.sqrt((m**2) @ sigma_tau**2), rtol=1e-6)


def test_approach_command_realises_the_twist(arm: tg.Arm, home: np.ndarray) -> None:
    ctrl = tg.TactileController(tg.BiasModel.none(), rate_hz=1000.0)
    for _ in range(200):
        qd, finger = ctrl.step(home, np.zeros(6), np.zeros(6))
    assert ctrl.status == "approaching" and finger == 0.0
    assert qd.shape == (6,) and qd.dtype == np.float64
    twist = ctrl.twist
    # Free approach: first-order rise of v_z toward v_dz along hand +z, nothing else.
    v_dz = 0.0055
    assert 0 < twist[2] < v_dz
    assert twist[2] == pytest.approx(v_dz * (1 - np.exp(-0.2)), rel=0.02)
    np.testing.assert_allclose(twist[[0, 1, 3, 4, 5]], 0.0, atol=1e-12)
    np.testing.assert_allclose(_hand_jacobian(arm, home) @ qd, twist, atol=1e-9)
    assert np.all(np.abs(qd) <= arm.velocity_limits)
    assert ctrl.t == pytest.approx(0.199)


def test_contact_latches_and_fingers_close(arm: tg.Arm, home: np.ndarray) -> None:
    # The paper's parameter set: contact latches at 0.1 N, no tare.
    ctrl = tg.TactileController(tg.BiasModel.none(), "table1", rate_hz=100.0)
    # Pushing along hand +z into an object: reaction f_z < 0.
    tau_s = -_hand_jacobian(arm, home).T @ np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    for _ in range(20):
        _, finger = ctrl.step(home, np.zeros(6), tau_s)
    assert ctrl.status == "closing"
    assert ctrl.wrench[2] < -1.0
    assert ctrl.t_contact is not None and ctrl.t_contact == pytest.approx(0.0)
    assert 0 < finger == ctrl.finger_target <= 1.0
    state = ctrl.state_dict
    assert state["status"] == "closing" and state["t_contact"] == ctrl.t_contact
    np.testing.assert_array_equal(state["wrench"], ctrl.wrench)
    ctrl.reset()
    assert ctrl.status == "approaching" and ctrl.t_contact is None and ctrl.finger_target == 0.0


def test_stale_time_faults_until_reset(home: np.ndarray) -> None:
    ctrl = tg.TactileController(tg.BiasModel.none())
    ctrl.step(home, np.zeros(6), np.zeros(6), t=1.0)
    qd, _ = ctrl.step(home, np.zeros(6), np.zeros(6), t=1.0)
    assert ctrl.status == "fault" and "does not advance" in ctrl.status_detail and ctrl.is_final
    np.testing.assert_array_equal(qd, np.zeros(6))
    ctrl.reset()
    ctrl.step(home, np.zeros(6), np.zeros(6))
    assert ctrl.status == "approaching"


def test_bad_step_input_raises_and_leaves_the_controller_untouched(home: np.ndarray) -> None:
    ctrl = tg.TactileController(tg.BiasModel.none())
    ctrl.step(home, np.zeros(6), np.zeros(6))
    before = ctrl.state_dict
    cases = [
        ((home, np.zeros(6), np.zeros(5)), {}, "argument 'tau_s' has length 5, expected 6"),
        ((home, np.zeros(6, np.float32), np.zeros(6)), {}, "argument 'qd' must be a float64 array"),
        ((home, np.zeros(6), np.full(6, np.nan)), {}, "argument 'tau_s' holds a non-finite value at index 0"),
        ((np.zeros(12)[::2], np.zeros(6), np.zeros(6)), {}, "argument 'q' is not a C-contiguous array"),
        ((home, np.zeros(6), np.zeros(6)), {"t": float("nan")}, "argument 't' must be finite"),
        ((home, np.zeros(6), np.zeros(6)), {"finger_closure": float("inf")}, "argument 'finger_closure' must be finite"),
        # A closure in other units (percent, raw Kinova counts): refused with the range.
        ((home, np.zeros(6), np.zeros(6)), {"finger_closure": 2.0}, "argument 'finger_closure' must be in [-0.1, 1.5]"),
        ((home, np.zeros(6), np.zeros(6)), {"finger_closure": 6800.0}, "got 6800"),
        ((home, np.zeros(6), np.zeros(6)), {"finger_closure": -1.0}, "argument 'finger_closure' must be in [-0.1, 1.5]"),
    ]
    for args, kwargs, message in cases:
        with pytest.raises(tg.InputError) as info:
            ctrl.step(*args, **kwargs)
        assert message in str(info.value)
    assert ctrl.status == "approaching" and ctrl.t == before["t"]


def test_constructor_errors() -> None:
    with pytest.raises(tg.ModelError, match="bias model 'none'"):
        tg.TactileController(tg.BiasModel.none(dof=3))
    with pytest.raises(tg.InputError, match="control rate"):
        tg.TactileController(tg.BiasModel.none(), rate_hz=0.0)
    with pytest.raises(TypeError):
        tg.TactileController("none")  # type: ignore[arg-type]


def test_accessors_and_repr() -> None:
    bias = tg.BiasModel.none(residual_std=np.full(6, 0.02))
    ctrl = tg.TactileController(bias, "experiment", rate_hz=100.0)
    assert ctrl.rate_hz == 100.0 and ctrl.dof == 6
    assert ctrl.params == tg.ControllerParams.named("experiment")
    np.testing.assert_array_equal(ctrl.bias.residual_std, bias.residual_std)
    assert ctrl.arm.joint_names == tg.Arm.mico().joint_names
    assert repr(ctrl) == (
        "TactileController(BiasModel(kind='none', dof=6, residual_std=[0.0200, 0.0200, 0.0200, 0.0200, 0.0200, 0.0200]), "
        "ControllerParams.named('experiment'), arm=Arm.mico(), rate_hz=100.0)"
    )


def _gravity_data(arm: tg.Arm) -> dict[str, np.ndarray]:
    """Free motion whose sensors read exactly g(q): the model-based fit is then exact."""
    from conftest import free_motion

    d = free_motion(arm, n=2000)
    d["tau"] = np.array([arm.gravity_torques(x) for x in d["q"]])
    return d
