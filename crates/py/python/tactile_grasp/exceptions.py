"""The exceptions raised by tactile_grasp.

Every error the package raises derives from :class:`TactileGraspError`, so one ``except`` clause
catches them all. The classes that describe bad input or a failed file access also derive from
the matching built-in (``ValueError``, ``OSError``, ``FileNotFoundError``), so code that already
catches those keeps working.

They are defined here, in Python, because a class with two bases (``InputError`` is both a
``TactileGraspError`` and a ``ValueError``) cannot be declared from Rust with pyo3's
``create_exception!``; the native module raises them through ``import_exception!``.

Example:
    >>> import numpy as np
    >>> import tactile_grasp as tg
    >>> try:
    ...     tg.Arm.mico().forward(np.zeros(5))
    ... except tg.InputError as e:
    ...     print(e)
    argument 'q' has length 5, expected 6
"""

from __future__ import annotations

__all__ = [
    "TactileGraspError",
    "InputError",
    "LiveInputError",
    "InputTypeError",
    "InputOverflowError",
    "ModelError",
    "FileFormatError",
    "FileError",
    "MissingFileError",
    "SimulationError",
    "ConcurrentUseError",
    "PanicError",
    "UrdfWarning",
    "LogWarning",
    "TruncatedInputWarning",
    "TrainingWarning",
    "RosUnavailableError",
]


class TactileGraspError(Exception):
    """Base class of every error raised by tactile_grasp."""


class InputError(TactileGraspError, ValueError):
    """An argument is invalid: wrong dtype, length or shape, a non-contiguous array, a
    non-finite value, an unknown name (link, frame, parameter set, object), or a value out of
    its documented range. The message names the argument."""


class LiveInputError(InputError):
    """A joint-state message offered to :class:`tactile_grasp.LiveLoop` that cannot be a
    measurement of the arm: a NaN or infinite value, a value outside a real arm's range (a
    unit error), a missing joint, lengths that disagree. The message names the joint and the
    field. The loop latches a fault when it raises this: zero joint velocity from then on."""


class InputTypeError(InputError, TypeError):
    """An argument of the wrong type, e.g. ``frame=None`` where a string is expected, or a
    float where an integer is. Also a ``TypeError``, as Python's own would be."""


class InputOverflowError(InputError, OverflowError):
    """An integer argument outside the range of its type, e.g. ``epochs=-1`` or
    ``seed=2**64``. Also an ``OverflowError``, as Python's own would be."""


class ModelError(TactileGraspError):
    """A model is unusable: a URDF that describes no valid chain, a bias model that does not
    fit the robot (joint count or names), or training that diverged."""


class FileFormatError(TactileGraspError, ValueError):
    """A file exists and was read, but its content is not what was expected: malformed URDF,
    safetensors, TOML parameters or MCAP. The message names the file and the field at fault."""


class FileError(TactileGraspError, OSError):
    """A file could not be read or written. ``errno``, ``strerror`` and ``filename`` are set as
    for a built-in ``OSError``."""


class MissingFileError(FileError, FileNotFoundError):
    """A file that does not exist."""


class SimulationError(TactileGraspError):
    """The simulation could not carry out a request (for example a physics state that went
    non-finite, or an episode asked of a finished simulation)."""


class ConcurrentUseError(TactileGraspError, RuntimeError):
    """An object that holds the state of a run (a ``Sim``, a ``SimBatch``, a
    ``TactileController``) was used from a second thread while a call on it was running, for
    example ``sim.step`` while another thread's ``sim.run_grasp`` runs with the GIL released.
    The call that raised did nothing; each thread should make its own object (or serialise the
    calls). ``BiasModel``, ``Arm`` and ``ControllerParams`` are immutable and never raise it:
    share them freely."""


class PanicError(TactileGraspError):
    """An internal error (a Rust panic) was caught at the boundary. This is a bug in
    tactile_grasp: please report it with the message."""


class UrdfWarning(UserWarning):
    """A URDF loaded, as urdfdom and Pinocchio load it, but describes something physically
    doubtful: a point mass, an inertia without mass, a negative principal moment (round-off or
    worse), or moments that violate the triangle inequality. The values are kept as written;
    the message names the link."""


class LogWarning(UserWarning):
    """A log (a ROS 2 bag, a rosbag2 directory, a recording) was read, but not all of what was
    handed in was used: files in a rosbag2 directory that its ``metadata.yaml`` does not list
    are ignored. The message names the files."""


class TruncatedInputWarning(LogWarning):
    """A file of a log ends early (a recorder that was killed) or is damaged: what comes
    before that point is used, the rest is not. The message names the file, how many of its
    bytes were read, whether messages were lost, and the later split files of a rosbag2
    directory that were not read. A truncated file with no complete message at all raises
    ``FileFormatError`` instead: there is nothing to use."""


class TrainingWarning(UserWarning):
    """``BiasModel.train`` trained a model, but the data determine only part of it or a setting
    was ignored: a joint that does not move (its friction and direction terms are
    extrapolated), regressors the data do not separate, a validation set that repeats the
    training samples (its score is not held-out), or a setting such as ``epochs`` that the kind
    does not use. The message names the joint or the setting; the same text is in
    ``training_report['warnings']``. Data from which nothing can be learned (no joint moving,
    fewer than 7 distinct samples, time stamps that do not increase) raise ``InputError``
    instead."""


class RosUnavailableError(TactileGraspError, ImportError):
    """ROS 1 (rospy, actionlib, the message packages) cannot be imported: the live node and
    the simulated driver of :mod:`tactile_grasp.ros1` need it. The message says how to install
    it (``scripts/install-ros1.sh``). Also an ``ImportError``."""
