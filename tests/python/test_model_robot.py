"""A model knows its robot (issue 32): `BiasModel.train(..., arm=)` stores the arm in the model,
`BiasModel.load(..., arm=)` / `from_bytes` refuse another arm naming both robots, a stored robot
description that cannot be read (a hostile, deeply nested URDF) is refused, and `estimate` takes
the model's arm. The KUKA LWR4+ URDFs of the real logs' folder (``TG_REAL_DATA``) load,
the nominal one with a warning about its second ``<origin>``."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import safetensors.numpy

import tactile_grasp as tg
from conftest import real_data

# Made-up motion determines only part of a model-based fit, and the identified KUKA URDF's
# inertias are physically doubtful: both warn, neither is what these tests are about.
pytestmark = [
    pytest.mark.filterwarnings("ignore::tactile_grasp.TrainingWarning"),
    pytest.mark.filterwarnings("ignore:.*triangle inequality:tactile_grasp.UrdfWarning"),
]


def _seven_urdf() -> str:
    """A 7-joint column of revolute joints (alternating z and y axes), 1 kg links."""
    s = "<robot name='seven'><link name='base'/>"
    for j in range(1, 8):
        parent = "base" if j == 1 else f"l{j - 1}"
        axis = "0 1 0" if j % 2 == 0 else "0 0 1"
        s += (
            f"<link name='l{j}'><inertial><mass value='1'/><origin xyz='0 0 0.1'/>"
            "<inertia ixx='0.01' iyy='0.01' izz='0.005' ixy='0' ixz='0' iyz='0'/></inertial></link>"
            f"<joint name='j{j}' type='revolute'><parent link='{parent}'/><child link='l{j}'/>"
            f"<origin xyz='0 0 0.2'/><axis xyz='{axis}'/>"
            "<limit lower='-3' upper='3' effort='50' velocity='2'/></joint>"
        )
    return s + "</robot>"


def _motion(arm: tg.Arm, n: int = 3000) -> dict[str, np.ndarray]:
    """Free motion at 1 kHz with sensors reading 1.1 x gravity, an offset and Coulomb friction."""
    t = np.arange(n) * 1e-3
    j = np.arange(arm.dof)
    w = 0.5 + 0.1 * j
    q = 0.3 + 0.7 * np.sin(w * t[:, None] * 2 + j)
    qd = 1.4 * w * np.cos(w * t[:, None] * 2 + j)
    g = np.array([arm.gravity_torques(x) for x in q])
    tau = 1.1 * g + 0.05 * (j + 1) + 0.3 * np.tanh(qd / 0.01)
    return {"t": t, "q": q, "qd": qd, "tau": tau}


@pytest.fixture(scope="module")
def seven() -> tg.Arm:
    return tg.Arm.from_urdf_string(_seven_urdf(), "base", "l7")


@pytest.fixture(scope="module")
def seven_model(seven: tg.Arm) -> tg.BiasModel:
    d = _motion(seven)
    return tg.BiasModel.train("model-based", d["q"], d["qd"], d["tau"], t=d["t"], arm=seven)


def test_a_model_trained_with_an_arm_stores_it_and_rebuilds_it_without_arm(
    seven: tg.Arm, seven_model: tg.BiasModel, tmp_path: Path
) -> None:
    path = tmp_path / "seven.safetensors"
    seven_model.save(path)
    meta = safetensors.safe_open(str(path), "numpy").metadata()
    assert meta["robot"] == "urdf" and meta["tip_link"] == "l7"
    # No arm needed: the file carries it (before, a non-Mico model-based file needed arm=).
    back = tg.BiasModel.load(path)
    assert back.arm is not None
    assert back.arm.dof == 7 and back.arm.tip_link == "l7"
    q = np.full(7, 0.2)
    np.testing.assert_array_equal(back.predict(q, q), seven_model.predict(q, q))
    # The same arm is accepted, and the stored arm survives a pickle.
    tg.BiasModel.load(path, arm=seven)
    again = pickle.loads(pickle.dumps(back))
    assert again.arm is not None and again.arm.joint_names == seven.joint_names


@pytest.mark.parametrize("kind", ["model-based", "paper-mlp", "full-state-mlp", "residual-mlp"])
def test_a_model_used_with_another_arm_is_refused_naming_both(
    kind: str, seven: tg.Arm, tmp_path: Path
) -> None:
    d = _motion(seven, 2000)
    model = tg.BiasModel.train(kind, d["q"], d["qd"], d["tau"], t=d["t"], arm=seven, epochs=1)
    path = tmp_path / "m.safetensors"
    model.save(path)
    with pytest.raises(tg.ModelError, match=r"'seven' \(7 joints.*'m1n6s200' \(6 joints"):
        tg.BiasModel.load(path, arm=tg.Arm.mico())
    with pytest.raises(tg.ModelError, match="tip link 'l6'"):
        tg.BiasModel.from_bytes(model.to_bytes(), arm=tg.Arm.from_urdf_string(_seven_urdf(), "base", "l6"))
    # Same joints and chain, other inertials.
    heavier = tg.Arm.from_urdf_string(_seven_urdf().replace("<mass value='1'/>", "<mass value='1.2'/>", 1), "base", "l7")
    with pytest.raises(tg.ModelError, match="inertials differ"):
        tg.BiasModel.load(path, arm=heavier)


def test_a_hostile_stored_urdf_is_refused_with_or_without_an_arm(tmp_path: Path) -> None:
    from conftest import free_motion

    mico = tg.Arm.mico()
    d = free_motion(mico, 2000)
    model = tg.BiasModel.train("model-based", d["q"], d["qd"], d["tau"], t=d["t"])
    path = tmp_path / "m.safetensors"
    model.save(path)
    with safetensors.safe_open(str(path), "numpy") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    meta["robot"] = "urdf"
    meta["urdf"] = "<robot name='r'>" + "<a>" * 100_000 + "</a>" * 100_000 + "</robot>"
    hostile = tmp_path / "hostile.safetensors"
    safetensors.numpy.save_file(tensors, str(hostile), metadata=meta)
    with pytest.raises(tg.FileFormatError, match="max_depth.*no robot was given"):
        tg.BiasModel.load(hostile)
    # Before, an arm passed in was used without reading the stored URDF.
    with pytest.raises(tg.FileFormatError, match=r"not used with robot 'm1n6s200' \(6 joints"):
        tg.BiasModel.load(hostile, arm=mico)
    # A "billion laughs" document: entity declarations are refused before parsing.
    meta["urdf"] = (
        "<?xml version='1.0'?><!DOCTYPE robot [<!ENTITY a 'aaaaaaaaaa'>"
        "<!ENTITY b '&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;'>]><robot name='&b;'/>"
    )
    safetensors.numpy.save_file(tensors, str(hostile), metadata=meta)
    with pytest.raises(tg.FileFormatError, match="ENTITY"):
        tg.BiasModel.from_bytes(hostile.read_bytes(), arm=mico)


def test_estimate_takes_the_models_arm_and_refuses_another(seven_model: tg.BiasModel, seven: tg.Arm) -> None:
    # A log of the Mico's joints given to a 7-joint model with the Mico as the arm: the arm
    # check comes first, before any log is read.
    with pytest.raises(tg.ModelError, match=r"'seven' \(7 joints.*'m1n6s200'"):
        tg.estimate("no-such-log.mcap", seven_model, arm=tg.Arm.mico())



def test_the_kuka_urdfs_load_and_a_model_refuses_the_other_one(tmp_path: Path) -> None:
    nominal_path = real_data("kuka-lwr4-flobaroid/kuka_lwr4.urdf")
    identified_path = real_data("kuka-lwr4-flobaroid/kuka_lwr4_identified.urdf")
    assert nominal_path is not None and identified_path is not None
    with pytest.warns(tg.UrdfWarning, match="joint 'box_lwr_base_joint' has more than one <origin>"):
        nominal = tg.Arm.from_urdf(nominal_path, "box", "lwr_7_link")
    identified = tg.Arm.from_urdf(identified_path, "box", "lwr_7_link")
    assert nominal.dof == identified.dof == 7
    assert nominal.joint_names == [f"lwr_{j}_joint" for j in range(7)]
    d = _motion(identified, 2000)
    model = tg.BiasModel.train("model-based", d["q"], d["qd"], d["tau"], t=d["t"], arm=identified)
    path = tmp_path / "kuka.safetensors"
    model.save(path)
    tg.BiasModel.load(path, arm=identified)
    # The nominal URDF has the same joints and chain but other inertials.
    with pytest.raises(tg.ModelError, match="inertials differ"):
        tg.BiasModel.load(path, arm=nominal)
