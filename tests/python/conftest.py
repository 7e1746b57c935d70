"""Shared fixtures of the Python test suite (run by scripts/test-python.sh on the installed
package: these tests never import from the source tree)."""

from __future__ import annotations

import numpy as np
import pytest

import tactile_grasp as tg

# The SRDF "home" pose of the Mico (shared/reference/mico/FACTS.md section 3).
HOME = np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233])


@pytest.fixture
def arm() -> tg.Arm:
    return tg.Arm.mico()


@pytest.fixture
def home() -> np.ndarray:
    return HOME.copy()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def random_q(arm: tg.Arm, rng: np.random.Generator) -> np.ndarray:
    """A random configuration inside the joint limits (continuous joints over one turn)."""
    lo = np.where(np.isfinite(arm.lower_limits), arm.lower_limits, 0.0)
    hi = np.where(np.isfinite(arm.upper_limits), arm.upper_limits, 2 * np.pi)
    return rng.uniform(lo, hi)
