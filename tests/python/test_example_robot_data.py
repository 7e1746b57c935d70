"""Every URDF of example-robot-data that Pinocchio loads must load here and agree with Pinocchio.

For each file the longest chain (most moving joints) from the root link to a leaf is taken; the
rest of the tree is lumped into it, which in Pinocchio's full model is every other joint held at
its neutral position with zero velocity and acceleration (the chain's rows and columns of its
Jacobian, gravity, RNEA and mass matrix are compared). At random configurations within the limits, the hand
pose, the base-frame Jacobian (joint axes and placements), gravity torques, inverse dynamics
and the mass matrix must agree within 1e-9 (relative to the size of the value), and so must the
moving mass. Doubtful inertials (point masses, inertias without mass) must come with a
`tg.UrdfWarning` naming the link.

Needs the optional extra `urdf` (`pip install ".[urdf]"`: pin and example-robot-data); skipped
without it.
"""

from __future__ import annotations

import importlib.metadata
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import tactile_grasp as tg

pin = pytest.importorskip("pinocchio")

TOL = 1e-9


def _robots_dir() -> Path | None:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    return root if root.is_dir() else None


ROBOTS = _robots_dir()
URDFS = sorted(ROBOTS.rglob("*.urdf")) if ROBOTS is not None else []
if not URDFS:
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

MOVING = {"revolute", "continuous", "prismatic"}


def _longest_chain(root: ET.Element) -> tuple[str, str, int]:
    """(root link, leaf link, moving joints) of the root-to-leaf path with most moving joints."""
    links = [link.get("name") for link in root.findall("link")]
    parent = {}
    for joint in root.findall("joint"):
        child = joint.find("child").get("link")
        parent[child] = (joint.find("parent").get("link"), joint.get("type") in MOVING)
    roots = [name for name in links if name not in parent]
    assert len(roots) == 1, roots
    best = (roots[0], roots[0], 0)
    for leaf in links:
        count, link = 0, leaf
        while link in parent:
            link, moving = parent[link]
            count += moving
        if count > best[2]:
            best = (roots[0], leaf, count)
    return best


def _exact_inertial_warnings(root: ET.Element) -> list[str]:
    """Links whose inertial is a point mass or an inertia without mass: exact conditions."""
    names = []
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        mass = float(mass_el.get("value")) if mass_el is not None else 0.0
        tensor_el = inertial.find("inertia")
        tensor = [
            float(tensor_el.get(k, 0.0)) if tensor_el is not None else 0.0
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ]
        if (mass > 0 and not any(tensor)) or (mass == 0 and any(tensor)):
            names.append(link.get("name"))
    return names


def _close(ours: np.ndarray, theirs: np.ndarray, what: str) -> None:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    # Same shape, never broadcast: eigenpy hands a 6x1 Jacobian back as a vector of 6, and
    # (6, 1) - (6,) would compare every entry with every other.
    assert ours.shape == theirs.shape, f"{what}: shape {ours.shape} against {theirs.shape}"
    scale = max(1.0, float(np.abs(theirs).max(initial=0.0)))
    err = float(np.abs(ours - theirs).max(initial=0.0))
    assert err <= TOL * scale, f"{what}: max difference {err:.3e} (scale {scale:.3e})"


@pytest.mark.parametrize("path", URDFS, ids=lambda p: str(p.relative_to(ROBOTS)))
def test_loads_and_agrees_with_pinocchio(path: Path) -> None:
    try:
        full = pin.buildModelFromUrdf(str(path))
    except Exception as e:  # noqa: BLE001 - Pinocchio raises plain RuntimeErrors
        pytest.skip(f"Pinocchio refuses this file too: {e}")
    xml = ET.parse(path).getroot()
    base, tip, dof = _longest_chain(xml)
    if dof == 0:
        pytest.skip("no moving joint")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        arm = tg.Arm.from_urdf(path, base, tip)
    ours_warned = [str(w.message) for w in caught if issubclass(w.category, tg.UrdfWarning)]
    assert len(ours_warned) == len(caught), [str(w.message) for w in caught]
    for link in _exact_inertial_warnings(xml):
        assert any(f"'{link}'" in m for m in ours_warned), (link, ours_warned)

    chain = arm.joint_names
    assert len(chain) == dof
    # The chain inside Pinocchio's full model: the other joints held at their neutral position
    # with zero velocity and acceleration, which is exactly the rigid lumping done here. (No
    # `buildReducedModel`: it refuses models where a link and a joint share a name.)
    ids = [full.getJointId(n) for n in chain]
    assert all(i < full.njoints for i in ids), (chain, list(full.names))
    data = full.createData()
    frame = full.getFrameId(tip, pin.BODY)
    v_index = [full.joints[i].idx_v for i in ids]
    assert all(full.joints[i].nv == 1 for i in ids)
    moving = sum(full.inertias[j].mass for j in full.subtrees[ids[0]])
    _close(arm.moving_mass, moving, "moving mass")

    rng = np.random.default_rng(len(chain) * 1000 + len(str(path.relative_to(ROBOTS))))
    lo = np.where(np.isfinite(arm.lower_limits), arm.lower_limits, -np.pi)
    hi = np.where(np.isfinite(arm.upper_limits), arm.upper_limits, np.pi)
    for _ in range(3):
        q = rng.uniform(lo, hi)
        qd = rng.normal(size=dof)
        qdd = rng.normal(size=dof)
        q_pin = pin.neutral(full)
        v_pin, a_pin = np.zeros(full.nv), np.zeros(full.nv)
        for i, qi, qdi, qddi in zip(ids, q, qd, qdd):
            joint = full.joints[i]
            # Pinocchio stores a continuous joint's angle as (cos, sin).
            q_pin[joint.idx_q : joint.idx_q + joint.nq] = [np.cos(qi), np.sin(qi)] if joint.nq == 2 else [qi]
            v_pin[joint.idx_v], a_pin[joint.idx_v] = qdi, qddi
        pin.framesForwardKinematics(full, data, q_pin)
        _close(arm.forward(q), data.oMf[frame].homogeneous, "hand pose")
        jac = pin.computeFrameJacobian(full, data, q_pin, frame, pin.LOCAL_WORLD_ALIGNED)
        _close(arm.jacobian(q, frame="base"), jac[:, v_index], "base-frame Jacobian")
        gravity = pin.computeGeneralizedGravity(full, data, q_pin)
        _close(arm.gravity_torques(q), gravity[v_index], "gravity")
        rnea = pin.rnea(full, data, q_pin, v_pin, a_pin)
        _close(arm.inverse_dynamics(q, qd, qdd), rnea[v_index], "RNEA")
        mass_matrix = pin.crba(full, data, q_pin)
        mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
        zero = np.zeros(dof)
        bias = arm.inverse_dynamics(q, zero, zero)
        ours = np.column_stack([arm.inverse_dynamics(q, zero, e) - bias for e in np.eye(dof)])
        _close(ours, mass_matrix[np.ix_(v_index, v_index)], "mass matrix")


def test_the_survey_covers_the_package() -> None:
    # example-robot-data 6.0.0 ships 69 URDFs; a packaging change that hides them fails here
    # instead of passing on nothing.
    assert len(URDFS) >= 60, len(URDFS)
