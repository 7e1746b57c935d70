"""tactile_grasp: grasping with joint-torque tactile sensing and deep calibration.

The classes are implemented in Rust (the private module ``tactile_grasp._native``) and take and
return float64 numpy arrays. SI units throughout (m, rad, N, N m, s); wrenches are
``[f_x, f_y, f_z, tau_x, tau_y, tau_z]``, twists ``[v; omega]``, Jacobians 6 x n with the linear
rows first, all about the hand-frame origin.

- :class:`Arm`: kinematics and dynamics of the Mico (or any URDF chain).
- :class:`BiasModel`: the deep calibration of the joint torque sensors (train, predict, files).
- :class:`ControllerParams`, :class:`TactileController`: the paper's tactile grasp controller.
- :class:`Sim`, :class:`SimBatch`: the simulated Mico with objects (single and batched).
- :func:`read_recording`, :func:`recording_info`: MCAP recordings of grasp episodes and ROS 2 bags.
- :func:`read_joint_states`, :func:`estimate`: a real arm's ROS 2 bag of JointState: its joint
  samples, and the hand wrench and contact events estimated offline (docs/REAL_ARM.md).
- :func:`read_log`, :func:`evaluate`: free-motion logs of real arms (Franka of Gaz et al. 2019,
  KUKA LWR4+ of FloBaRoID, or a CSV) and a bias model scored on one (``tactile-grasp evaluate``).
- :func:`run_demo`, :func:`run_bench`: the command line's ``demo`` and ``bench``: the same
  files (without the SVG figures: the wheel has no plotting code), summary and tables.

The Gymnasium environment lives in :mod:`tactile_grasp.env` and is registered when that module
is imported (importing this package does not import gymnasium).
"""

from __future__ import annotations

from tactile_grasp import _boundary, _native

# Before anything is re-exported: every native call raises only the package's exceptions.
_boundary.install(_native)

from tactile_grasp._native import (  # noqa: E402
    Arm,
    BiasModel,
    ControllerParams,
    LiveEstimator,
    LiveLoop,
    Sim,
    SimBatch,
    TactileController,
    __version__,
    estimate,
    evaluate,
    grade_live,
    read_joint_states,
    read_log,
    read_recording,
    recording_info,
    run_bench,
    run_demo,
)
from tactile_grasp.exceptions import (  # noqa: E402
    ConcurrentUseError,
    FileError,
    FileFormatError,
    InputError,
    InputOverflowError,
    InputTypeError,
    LiveInputError,
    LogWarning,
    MissingFileError,
    ModelError,
    PanicError,
    RosUnavailableError,
    SimulationError,
    TactileGraspError,
    TruncatedInputWarning,
    UrdfWarning,
    TrainingWarning,
)

__all__ = [
    "Arm",
    "BiasModel",
    "ConcurrentUseError",
    "ControllerParams",
    "FileError",
    "FileFormatError",
    "InputError",
    "InputOverflowError",
    "InputTypeError",
    "LiveEstimator",
    "LiveInputError",
    "LiveLoop",
    "LogWarning",
    "MissingFileError",
    "ModelError",
    "PanicError",
    "RosUnavailableError",
    "Sim",
    "SimBatch",
    "SimulationError",
    "TactileController",
    "TactileGraspError",
    "TruncatedInputWarning",
    "UrdfWarning",
    "TrainingWarning",
    "__version__",
    "estimate",
    "evaluate",
    "grade_live",
    "read_joint_states",
    "read_log",
    "read_recording",
    "recording_info",
    "run_bench",
    "run_demo",
]
