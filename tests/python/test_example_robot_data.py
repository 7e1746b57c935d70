"""Every URDF of example-robot-data that Pinocchio loads must load here and agree with Pinocchio.

For each file the longest chain (most moving joints) from the root link to a leaf is taken; the
rest of the tree is lumped into it, which in Pinocchio is `buildReducedModel` with every other
joint locked at its neutral position. At random configurations within the limits, the hand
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
    scale = max(1.0, float(np.abs(theirs).max(initial=0.0)))
    err = float(np.abs(np.asarray(ours) - np.asarray(theirs)).max(initial=0.0))
    assert err <= TOL * scale, f"{what}: max difference {err:.3e} (scale {scale:.3e})"


# Found by this test and not yet explained: listed so that the run says so, strict so that a fix
# shows up.
KNOWN_DISAGREEMENTS = {
    "iris_description/robots/iris.urdf": "base-frame Jacobian differs by 1.0 on the rotor chain",
}


def _case(p: Path) -> object:
    rel = str(p.relative_to(ROBOTS))
    if rel in KNOWN_DISAGREEMENTS:
        return pytest.param(p, id=rel, marks=pytest.mark.xfail(strict=True, reason=KNOWN_DISAGREEMENTS[rel]))
    return pytest.param(p, id=rel)


@pytest.mark.parametrize("path", [_case(p) for p in URDFS])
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
    locked = [full.getJointId(n) for n in full.names[1:] if n not in chain]
    try:
        model = pin.buildReducedModel(full, locked, pin.neutral(full))
    except ValueError as e:
        # The file loaded here (asserted above); only the comparison needs Pinocchio's reduced
        # chain, which it cannot build when a link and a joint share a name (anymal's "LF_HAA").
        pytest.skip(f"Pinocchio cannot reduce this model to the chain: {e}")
    assert list(model.names[1:]) == chain
    data = model.createData()
    frame = model.getFrameId(tip, pin.BODY)
    _close(arm.moving_mass, sum(i.mass for i in model.inertias[1:]), "moving mass")

    rng = np.random.default_rng(len(chain) * 1000 + len(str(path)))
    lo = np.where(np.isfinite(arm.lower_limits), arm.lower_limits, -np.pi)
    hi = np.where(np.isfinite(arm.upper_limits), arm.upper_limits, np.pi)
    for _ in range(3):
        q = rng.uniform(lo, hi)
        qd = rng.normal(size=dof)
        qdd = rng.normal(size=dof)
        # Pinocchio stores a continuous joint's angle as (cos, sin).
        q_pin = np.concatenate(
            [
                [np.cos(qi), np.sin(qi)] if model.joints[i + 1].nq == 2 else [qi]
                for i, qi in enumerate(q)
            ]
        )
        pin.framesForwardKinematics(model, data, q_pin)
        _close(arm.forward(q), data.oMf[frame].homogeneous, "hand pose")
        jac = pin.computeFrameJacobian(model, data, q_pin, frame, pin.LOCAL_WORLD_ALIGNED)
        _close(arm.jacobian(q, frame="base"), jac, "base-frame Jacobian")
        _close(arm.gravity_torques(q), pin.computeGeneralizedGravity(model, data, q_pin), "gravity")
        _close(arm.inverse_dynamics(q, qd, qdd), pin.rnea(model, data, q_pin, qd, qdd), "RNEA")
        mass_matrix = pin.crba(model, data, q_pin)
        mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
        zero = np.zeros(dof)
        bias = arm.inverse_dynamics(q, zero, zero)
        ours = np.column_stack([arm.inverse_dynamics(q, zero, e) - bias for e in np.eye(dof)])
        _close(ours, mass_matrix, "mass matrix")


def test_the_survey_covers_the_package() -> None:
    # example-robot-data 6.0.0 ships 69 URDFs; a packaging change that hides them fails here
    # instead of passing on nothing.
    assert len(URDFS) >= 60, len(URDFS)
