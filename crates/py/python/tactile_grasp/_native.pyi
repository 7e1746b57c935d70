# Hand-written stub of the native module; scripts/test-python.sh checks it against the built
# extension with `python -m mypy.stubtest tactile_grasp._native`.
import builtins
from collections.abc import Callable, Mapping, Sequence
from os import PathLike
from typing import Any, Literal, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Arm",
    "BiasModel",
    "ControllerParams",
    "LiveEstimator",
    "LiveLoop",
    "ParamsSection",
    "Sim",
    "SimBatch",
    "TactileController",
    "__version__",
    "_bench_episode",
    "_bench_set",
    "_debug_panic",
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
__version__: str

# float64 numpy arrays (C-contiguous), or sequences of numbers; float32 arrays are rejected.
_Vector = NDArray[np.float64] | Sequence[float]
_Frame = Literal["base", "hand"]
_Matrix = NDArray[np.float64] | Sequence[Sequence[float]]
_BiasKind = Literal["paper-mlp", "full-state-mlp", "model-based", "none", "residual-mlp"]
_Dtype = Literal["float64", "float32"]
_Path = str | PathLike[str]

def _debug_panic(message: str) -> None: ...

# (bundled name, TOML text, TOML source): one of the first two is set.
_Scene = tuple[str | None, str | None, str | None]

def _bench_episode(
    cell: int,
    calibration: BiasModel | str,
    rule: str,
    condition: str,
    z_law: str,
    rate_hz: int,
    scene: _Scene,
    seed: int,
    params: ControllerParams,
    max_time: float,
) -> dict[str, Any]: ...
def _bench_set(path: _Path | None = None, trials: int | None = None) -> tuple[str, list[tuple[_Scene, int]]]: ...

# Immutable: threads share an arm (a call lends its workspace, or makes one for a concurrent call).
@final
class Arm:
    def __new__(
        cls, urdf: str | None = None, base_link: str | None = None, tip_link: str | None = None
    ) -> Arm: ...
    @staticmethod
    def mico() -> Arm: ...
    @staticmethod
    def from_urdf(path: str | PathLike[str], base_link: str, tip_link: str) -> Arm: ...
    @staticmethod
    def from_urdf_string(urdf: str, base_link: str, tip_link: str) -> Arm: ...
    @property
    def moving_mass(self) -> float: ...
    @property
    def dof(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def base_link(self) -> str: ...
    @property
    def tip_link(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def lower_limits(self) -> NDArray[np.float64]: ...
    @property
    def upper_limits(self) -> NDArray[np.float64]: ...
    @property
    def velocity_limits(self) -> NDArray[np.float64]: ...
    @property
    def effort_limits(self) -> NDArray[np.float64]: ...
    @property
    def gravity(self) -> NDArray[np.float64]: ...
    def forward(self, q: _Vector) -> NDArray[np.float64]: ...
    def jacobian(self, q: _Vector, frame: _Frame = "base") -> NDArray[np.float64]: ...
    def gravity_torques(self, q: _Vector) -> NDArray[np.float64]: ...
    def inverse_dynamics(self, q: _Vector, qd: _Vector, qdd: _Vector) -> NDArray[np.float64]: ...
    def wrench_from_torques(
        self, q: _Vector, tau: _Vector, frame: _Frame = "hand"
    ) -> NDArray[np.float64]: ...
    def joint_velocities_from_twist(
        self, q: _Vector, twist: _Vector, frame: _Frame = "hand"
    ) -> NDArray[np.float64]: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

# Immutable: threads share a model; concurrent predict batches run at once (GIL released).
@final
class BiasModel:
    @staticmethod
    def none(dof: int = 6, residual_std: _Vector | None = None) -> BiasModel: ...
    @staticmethod
    def train(
        kind: _BiasKind,
        q: _Matrix,
        qd: _Matrix,
        tau: _Matrix,
        *,
        t: _Vector | None = None,
        arm: Arm | None = None,
        epochs: int = 50,
        batch_size: int = 20,
        learning_rate: float = 1e-3,
        optimizer: Literal["adam", "sgd"] = "adam",
        momentum: float = 0.0,
        seed: int = 0,
        validation_fraction: float = 0.2,
        block_len: int = 1000,
        hidden: Sequence[int] | None = None,
        direction: Literal["tanh", "deadband"] = "tanh",
        direction_eps: float = 0.01,
        remove_inertia: bool = True,
        residual_gain_holdout: float = 0.2,
        gear_ripple: bool = False,
        progress: Callable[[dict[str, Any]], object] | None = None,
    ) -> BiasModel: ...
    def predict(self, q: _Vector | _Matrix, qd: _Vector | _Matrix) -> NDArray[np.float64]: ...
    def predict_with_std(
        self, q: _Vector | _Matrix, qd: _Vector | _Matrix
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def evaluate(
        self,
        q: _Matrix,
        qd: _Matrix,
        tau: _Matrix,
        *,
        t: _Vector | None = None,
        arm: Arm | None = None,
        remove_inertia: bool = True,
    ) -> dict[str, Any]: ...
    def save(self, path: _Path, dtype: _Dtype = "float64") -> None: ...
    @staticmethod
    def load(path: _Path, arm: Arm | None = None) -> BiasModel: ...
    def to_bytes(self, dtype: _Dtype = "float64") -> bytes: ...
    # A class method in Rust; the package's boundary wrapper makes it a static method of the
    # (final) class, which pickles by reference (tactile_grasp/_boundary.py).
    @staticmethod
    def from_bytes(data: bytes, arm: Arm | None = None) -> BiasModel: ...
    @property
    def kind(self) -> _BiasKind: ...
    @property
    def dof(self) -> int: ...
    @property
    def arm(self) -> Arm | None: ...
    @property
    def joint_names(self) -> list[str] | None: ...
    @property
    def residual_std(self) -> NDArray[np.float64]: ...
    @property
    def direction(self) -> dict[str, Any] | None: ...
    @property
    def training_report(self) -> dict[str, Any] | None: ...
    # Pickling keeps the training report; train() warns with tactile_grasp.TrainingWarning.
    def __reduce__(self) -> tuple[Any, ...]: ...
    @staticmethod
    def _from_pickle(data: bytes, report: str | None = None) -> BiasModel: ...

# Immutable: shared freely.
@final
class ControllerParams:
    def __new__(cls, name: str = "default") -> ControllerParams: ...
    @staticmethod
    def named(name: str) -> ControllerParams: ...
    @staticmethod
    def bundled_names() -> list[str]: ...
    @staticmethod
    def from_toml(path: _Path) -> ControllerParams: ...
    @staticmethod
    def from_toml_string(text: str) -> ControllerParams: ...
    def to_toml_string(self) -> str: ...
    def save(self, path: _Path) -> None: ...
    def to_dict(self) -> dict[str, Any]: ...
    # (dotted name, unit, requirement) of every parameter.
    @staticmethod
    def parameters() -> list[tuple[str, str, str]]: ...
    def replace(self, changes: Mapping[str, Any]) -> ControllerParams: ...
    # p["laws.v_dz"]: a float, a list of 3 floats, a bool or a choice's name.
    def __getitem__(self, key: str, /) -> Any: ...
    # p.laws, p.closing, ...: a section's values as attributes.
    def __getattr__(self, name: str, /) -> ParamsSection: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

# A read-only view of one section of a ControllerParams: p.laws.v_dz.
@final
class ParamsSection:
    def __getattr__(self, name: str, /) -> Any: ...
    def __setattr__(self, name: str, value: Any, /) -> None: ...
    def __dir__(self) -> list[str]: ...

# The state of one attempt: a call while another thread's call uses it raises ConcurrentUseError.
@final
class TactileController:
    def __new__(
        cls,
        bias: BiasModel,
        params: ControllerParams | str | PathLike[str] | None = None,
        *,
        arm: Arm | None = None,
        rate_hz: float = 1000.0,
    ) -> TactileController: ...
    def step(
        self, q: _Vector, qd: _Vector, tau_s: _Vector, *, t: float | None = None, finger_closure: float = 0.0
    ) -> tuple[NDArray[np.float64], float]: ...
    def step_into(
        self,
        q: _Vector,
        qd: _Vector,
        tau_s: _Vector,
        out: NDArray[np.float64],
        *,
        t: float | None = None,
        finger_closure: float = 0.0,
    ) -> float: ...
    def reset(self) -> None: ...
    @property
    def t(self) -> float: ...
    @property
    def status(self) -> str: ...
    @property
    def status_detail(self) -> str: ...
    @property
    def is_holding(self) -> bool: ...
    @property
    def is_final(self) -> bool: ...
    @property
    def wrench(self) -> NDArray[np.float64]: ...
    @property
    def wrench_filtered(self) -> NDArray[np.float64]: ...
    @property
    def wrench_raw(self) -> NDArray[np.float64]: ...
    @property
    def wrench_base(self) -> NDArray[np.float64]: ...
    @property
    def wrench_sigma(self) -> NDArray[np.float64]: ...
    @property
    def tau_bias(self) -> NDArray[np.float64]: ...
    @property
    def tau_int(self) -> NDArray[np.float64]: ...
    @property
    def twist(self) -> NDArray[np.float64]: ...
    @property
    def finger_target(self) -> float: ...
    @property
    def t_contact(self) -> float | None: ...
    @property
    def t_grasped(self) -> float | None: ...
    @property
    def state_dict(self) -> dict[str, Any]: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def dof(self) -> int: ...
    @property
    def params(self) -> ControllerParams: ...
    @property
    def bias(self) -> BiasModel: ...
    @property
    def arm(self) -> Arm: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @staticmethod
    def _from_state(
        bias: BiasModel,
        params: ControllerParams,
        arm: Arm,
        rate_hz: float,
        state: bytes,
        next_t: float = 0.0,
        joint_velocity: Sequence[float] | None = None,
        finger: float = 0.0,
    ) -> TactileController: ...

# The native live loop behind the ROS node: its calls hold the GIL throughout, so a subscriber's
# thread and a timer's can share it; a tick borrows the controller only while it runs.
@final
class LiveLoop:
    def __new__(
        cls,
        controller: TactileController,
        *,
        joint_names: Sequence[str] | None = None,
        finger_joints: Sequence[str] = (),
        finger_angle_closed: float = ...,
        watchdog_periods: float = 2.0,
        effort_check_time: float = 0.5,
        effort_hint: str = "",
        record: str | PathLike[str] | None = None,
        run_info: Mapping[str, str] | None = None,
    ) -> LiveLoop: ...
    @property
    def period(self) -> float: ...
    @property
    def controller(self) -> TactileController: ...
    def offer_joint_state(
        self,
        stamp: float,
        names: Sequence[str],
        position: _Vector,
        velocity: _Vector,
        effort: _Vector,
        arrival: float,
    ) -> Literal["duplicate", "out_of_order", "stale"] | None: ...
    def offer_driver_wrench(self, stamp: float, wrench_base: _Vector) -> None: ...
    def tick(self, now: float) -> tuple[NDArray[np.float64], float]: ...
    def stop(self, reason: str) -> None: ...
    def mark_sent(self, sent: float) -> None: ...
    @property
    def status(self) -> str: ...
    @property
    def fault(self) -> str | None: ...
    @property
    def done(self) -> bool: ...
    def take_events(self) -> list[tuple[float, str, str]]: ...
    def summary(self) -> dict[str, Any]: ...
    def finish(self) -> dict[str, Any]: ...

# The native estimator behind the ROS 2 estimator node: `estimate` one joint state at a time.
@final
class LiveEstimator:
    def __new__(
        cls,
        model: BiasModel | _Path,
        *,
        rate_hz: float,
        params: ControllerParams | str | None = None,
        arm: Arm | None = None,
    ) -> LiveEstimator: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def base_link(self) -> str: ...
    @property
    def hand_link(self) -> str: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def samples(self) -> int: ...
    def update(
        self,
        sec: int,
        nanosec: int,
        names: Sequence[str],
        position: _Vector,
        velocity: _Vector,
        effort: _Vector,
    ) -> dict[str, Any] | Literal["duplicate", "out_of_order"]: ...
    def counts(self) -> dict[str, int]: ...

# Not shareable: step/reset during another thread's run_grasp raise ConcurrentUseError.
@final
class Sim:
    def __new__(
        cls,
        object: str | PathLike[str] | None = None,
        seed: int = 0,
        control_rate_hz: int = 1000,
        *,
        start: _Vector | None = None,
    ) -> Sim: ...
    @staticmethod
    def object_names() -> list[str]: ...
    def reset(self, seed: int | None = None) -> dict[str, Any]: ...
    def step(self, joint_velocity: _Vector, finger: float = 0.0) -> dict[str, Any]: ...
    @property
    def observation(self) -> dict[str, Any]: ...
    @property
    def ground_truth(self) -> dict[str, Any]: ...
    @property
    def metrics(self) -> dict[str, Any]: ...
    @property
    def time(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def control_rate_hz(self) -> int: ...
    @property
    def object(self) -> str | None: ...
    def run_grasp(
        self,
        controller: TactileController,
        *,
        seed: int | None = None,
        max_time: float = 60.0,
        record: _Path | None = None,
        # `builtins.object`: inside this class `object` is the property above.
        on_tick: Callable[[dict[str, Any]], builtins.object] | None = None,
    ) -> dict[str, Any]: ...
    @staticmethod
    def collect_free_motion(
        duration: float = 60.0,
        *,
        seed: int = 0,
        control_rate_hz: int = 1000,
        speeds: _Vector | None = None,
        center: _Vector | None = None,
        range: _Vector | None = None,
    ) -> dict[str, Any]: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @staticmethod
    def _from_state(
        object_name: str | None,
        object_toml: str | None,
        object_source: str | None,
        start: Sequence[float],
        seed: int,
        control_rate_hz: int,
        commands: bytes,
    ) -> Sim: ...

# Not shareable: any call during another thread's step/reset raises ConcurrentUseError.
@final
class SimBatch:
    def __new__(
        cls, num_envs: int, object: str | PathLike[str] | None = None, seed: int = 0, control_rate_hz: int = 1000
    ) -> SimBatch: ...
    @property
    def num_envs(self) -> int: ...
    def reset(self, index: int | None = None, seed: int | None = None) -> dict[str, Any]: ...
    def step(self, joint_velocity: _Matrix, finger: _Vector | None = None) -> dict[str, Any]: ...
    def metrics(self) -> list[dict[str, Any]]: ...
    def ground_truth(self, index: int) -> dict[str, Any]: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @staticmethod
    def _from_state(
        object_name: str | None,
        object_toml: str | None,
        object_source: str | None,
        control_rate_hz: int,
        first_seed: int,
        seeds: Sequence[int],
        commands: Sequence[bytes],
    ) -> SimBatch: ...

def read_recording(
    path: _Path, topics: Sequence[str] | None = None
) -> dict[str, dict[str, Any]]: ...
def recording_info(path: _Path) -> dict[str, Any]: ...
def read_joint_states(
    path: _Path,
    topic: str | None = None,
    time: Literal["header", "log"] = "header",
    arm: Arm | None = None,
) -> dict[str, Any]: ...
def estimate(
    data: _Path,
    model: BiasModel | _Path,
    topic: str | None = None,
    time: Literal["header", "log"] = "header",
    params: ControllerParams | str | None = None,
    out: _Path | None = None,
    arm: Arm | None = None,
) -> dict[str, Any]: ...

# Free-motion logs of real arms (tg_logs) and a model scored on one (`tactile-grasp evaluate`).
def read_log(path: _Path) -> dict[str, Any]: ...
def evaluate(
    model: BiasModel | _Path,
    data: _Path | Mapping[str, Any],
    out: _Path | None = None,
    *,
    arm: Arm | None = None,
    damping: float = 0.001,
    inertia: Literal["mass", "rigid-body", "none"] | None = None,
    low_pass_hz: float | None = None,
) -> dict[str, Any]: ...

# The command line's `demo` and `bench` (tg_app's workflows); no figures (the wheel draws none).
def run_demo(
    out: _Path,
    *,
    quick: bool = False,
    seed: int = 0,
    rate_hz: int = 1000,
    calibration: _BiasKind | None = None,
    object: str | PathLike[str] | None = None,
    params: ControllerParams | str | PathLike[str] | None = None,
    rule: Literal["regulated", "latched", "params"] = "regulated",
    collect_seconds: float | None = None,
    epochs: int | None = None,
) -> dict[str, Any]: ...
def run_bench(
    out: _Path | None = None,
    *,
    objects: _Path | None = None,
    trials: int | None = None,
    calibrations: Sequence[str] | None = None,
    models: _Path | None = None,
    rules: Sequence[str] | None = None,
    conditions: Sequence[str] | None = None,
    z_laws: Sequence[str] | None = None,
    rates: Sequence[int] | None = None,
    params: ControllerParams | str | PathLike[str] | None = None,
    max_time: float = 70.0,
    collect_seconds: float | None = None,
    epochs: int | None = None,
) -> dict[str, Any]: ...

def grade_live(
    truth: Mapping[str, Any], summary: Mapping[str, Any], recording: str | PathLike[str]
) -> dict[str, Any]: ...
