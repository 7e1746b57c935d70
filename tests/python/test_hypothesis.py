"""Property-based tests of the whole public API: every public function, method and constructor
called with arguments drawn from None, bools, huge and negative integers, NaN and infinities,
strings, bytes, and numpy arrays of the wrong dtype, shape or size returns a result or raises
an error of the package's tree (TactileGraspError), never another exception and never a crash.

Derandomized with a fixed example budget per call, so CI sees the same examples on every run
(about 20-40 s in all). File-writing calls run in a temporary directory, and strings have no
path separators, so nothing is written elsewhere.
"""

from __future__ import annotations

import inspect
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import tactile_grasp as tg  # noqa: E402

SETTINGS = settings(
    derandomize=True,
    max_examples=50,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

HOME = np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233])

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
small_floats = st.sampled_from([0.0, 0.2, -0.5, 1.0, 1e-9, -1e300, float("nan"), float("inf"), -float("inf")])
ints = st.one_of(
    st.integers(-3, 8),
    st.sampled_from([-(2**63), 2**31, 2**32 + 1, 2**63, 2**64, 2**64 + 7, 2**100]),
)
# No '/' or '\\': a generated path stays in the test's temporary directory.
texts = st.one_of(
    st.text(alphabet="ab.x", max_size=4),
    st.sampled_from(
        ["", "\x00", "\ud800", "default", "soda_can", "hand", "base", "model-based", "none", "oracle", "latched"]
    ),
)
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.complex128])
arrays = hnp.arrays(
    dtype=dtypes,
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7),
    elements=None,
)
good_vectors = st.one_of(
    st.just(HOME.copy()),
    hnp.arrays(np.float64, st.sampled_from([(6,), (1, 6), (3, 6), (2, 7), (5,)]), elements=floats),
    st.just(HOME[::2]),  # a strided view
    st.just(np.asfortranarray(np.ones((3, 6)))),
)
values = st.one_of(
    st.none(),
    st.booleans(),
    ints,
    floats,
    texts,
    st.binary(max_size=16),
    arrays,
    good_vectors,
    st.lists(st.one_of(floats, st.none(), texts), max_size=7),
    st.lists(st.lists(floats, min_size=6, max_size=6), max_size=3),
    st.dictionaries(texts, st.one_of(floats, texts, st.none()), max_size=2),
)

# Arguments that are valid but make a call long by design (a 1e9 s data collection, 4096
# simulations, a 1e300 s episode): drawn from a tamer pool. Their refusal at absurd sizes is
# tested explicitly (test_error_tree.py) where the refusal exists.
TAME = {
    "duration": small_floats,
    "max_time": small_floats,
    "num_envs": st.sampled_from([-1, 0, 1, 2, 2**31, 2**64, None, "2", 1.5]),
    "epochs": st.sampled_from([-1, 0, 1, 2, 2**64, None, "3", 1.5]),
    "block_len": st.sampled_from([-1, 0, 1, 50, 2**64, None]),
    "batch_size": st.sampled_from([-1, 0, 1, 20, 2**64, None]),
    "trials": st.sampled_from([-1, 0, 1, 2**64, None]),
    "hidden": st.sampled_from([None, [], [0], [4], [-1], [2**40], "x"]),
    # BiasModel.none(2**40) allocates; its range check lives in the calibration crate.
    "dof": st.sampled_from([-1, 0, 1, 6, 7, 2**64, None, "6", 6.0]),
}


def arg_strategy(name: str) -> st.SearchStrategy[Any]:
    return TAME.get(name, values)


@contextmanager
def in_tempdir() -> Iterator[None]:
    old = os.getcwd()
    with tempfile.TemporaryDirectory() as d:
        os.chdir(d)
        try:
            yield
        finally:
            os.chdir(old)


def call_is_safe(f: Callable[..., Any], args: list[Any], kwargs: dict[str, Any]) -> None:
    try:
        f(*args, **kwargs)
    except tg.TactileGraspError:
        pass
    except Exception as e:  # noqa: BLE001 - the property under test
        raise AssertionError(f"{f.__qualname__}(*{args!r}, **{kwargs!r}) raised {type(e).__name__}: {e}") from e


def parameters(f: Callable[..., Any]) -> list[inspect.Parameter]:
    params = list(inspect.signature(f).parameters.values())
    return [p for p in params if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def calls_strategy(f: Callable[..., Any]) -> st.SearchStrategy[tuple[list[Any], dict[str, Any]]]:
    """Positional values for the required parameters and a random subset of the optional ones;
    sometimes one argument too many or one missing."""
    ps = parameters(f)

    @st.composite
    def draw(d: Any) -> tuple[list[Any], dict[str, Any]]:
        args: list[Any] = []
        kwargs: dict[str, Any] = {}
        for p in ps:
            if p.default is p.empty and p.kind != p.KEYWORD_ONLY:
                args.append(d(arg_strategy(p.name)))
            elif d(st.booleans()):
                kwargs[p.name] = d(arg_strategy(p.name))
        shape = d(st.sampled_from(["ok", "ok", "ok", "extra", "missing"]))
        if shape == "extra":
            args.append(d(values))
        elif shape == "missing" and args:
            args.pop()
        return args, kwargs

    return draw()


def fresh_objects() -> dict[str, Any]:
    model = tg.BiasModel.none(residual_std=np.full(6, 0.1))
    return {
        "Arm": tg.Arm.mico(),
        "BiasModel": model,
        "ControllerParams": tg.ControllerParams.named("default"),
        "TactileController": tg.TactileController(model, rate_hz=100.0),
        "Sim": tg.Sim("soda_can", seed=1, control_rate_hz=100),
        "SimBatch": tg.SimBatch(2, "soda_can", control_rate_hz=100),
    }


CLASSES = [tg.Arm, tg.BiasModel, tg.ControllerParams, tg.TactileController, tg.Sim, tg.SimBatch]
# Methods that only run long with valid input (a whole grasp episode) are bounded by TAME.
METHODS = [
    (cls.__name__, name)
    for cls in CLASSES
    for name, attr in sorted(vars(cls).items())
    if callable(attr) or isinstance(attr, (staticmethod, classmethod))
    if not name.startswith("__") or name in ("__reduce__",)
]
FUNCTIONS = ["read_recording", "recording_info"]


@pytest.mark.parametrize(("cls", "name"), METHODS, ids=[f"{c}.{n}" for c, n in METHODS])
def test_methods(cls: str, name: str) -> None:
    objects = fresh_objects()
    target = getattr(objects[cls], name)

    @SETTINGS
    @given(calls_strategy(target))
    def check(call: tuple[list[Any], dict[str, Any]]) -> None:
        call_is_safe(target, *call)

    with in_tempdir():
        check()


# Arm() is left out: its constructor (crates/py/src/arm.rs, not converted yet) raises a plain
# TypeError for a non-str argument; see test_arm_constructor_gap.
CONSTRUCTORS = [tg.BiasModel, tg.ControllerParams, tg.TactileController, tg.Sim, tg.SimBatch]
SIGNATURES = {
    "ControllerParams": "(name='default')",
    "TactileController": "(bias, params=None, *, arm=None, rate_hz=1000.0)",
    "Sim": "(object=None, seed=0, control_rate_hz=1000, *, start=None)",
    "SimBatch": "(num_envs, object=None, seed=0, control_rate_hz=1000)",
}


@pytest.mark.parametrize("cls", [c for c in CONSTRUCTORS if c.__name__ in SIGNATURES], ids=lambda c: c.__name__)
def test_constructors(cls: type) -> None:
    assert str(inspect.signature(cls)) == SIGNATURES[cls.__name__]
    model = tg.BiasModel.none()
    special = {"bias": st.one_of(values, st.just(model))}

    @st.composite
    def draw(d: Any) -> tuple[list[Any], dict[str, Any]]:
        args, kwargs = [], {}
        for p in inspect.signature(cls).parameters.values():
            strat = special.get(p.name, arg_strategy(p.name))
            if p.default is p.empty:
                args.append(d(strat))
            elif d(st.booleans()):
                kwargs[p.name] = d(strat)
        return args, kwargs

    @SETTINGS
    @given(draw())
    def check(call: tuple[list[Any], dict[str, Any]]) -> None:
        call_is_safe(cls, *call)

    with in_tempdir():
        check()


@pytest.mark.parametrize("name", FUNCTIONS)
def test_functions(name: str) -> None:
    f = getattr(tg, name)

    @SETTINGS
    @given(calls_strategy(f))
    def check(call: tuple[list[Any], dict[str, Any]]) -> None:
        call_is_safe(f, *call)

    with in_tempdir():
        check()


def test_arm_constructor_converts_its_arguments() -> None:
    with pytest.raises(tg.InputTypeError):
        tg.Arm(5)  # type: ignore[arg-type]
    with pytest.raises(tg.InputError):
        tg.Arm("<robot/>")  # only some of urdf, base_link, tip_link

# --- Degenerate training data (issue 34, item 5) -------------------------------------------

_MOTIONS = ["constant", "zero", "sweep", "copy-of-first", "ramp"]
_STAMPS = ["increasing", "increasing", "increasing", "repeated", "decreasing", "swapped"]


@st.composite
def degenerate_datasets(draw: st.DrawFn) -> dict[str, Any]:
    """Six-joint free motion whose joints are constant, zero, swept, a copy of joint 1 (a
    rank-deficient pair) or a one-way ramp; rows possibly repeated; a few to 120 samples; the
    torque zero, constant or a function of q; stamps increasing, repeated, decreasing or with
    two neighbours swapped."""
    motions = draw(st.lists(st.sampled_from(_MOTIONS), min_size=6, max_size=6))
    n = draw(st.integers(2, 120))
    repeat = draw(st.integers(1, 3))
    k = np.repeat(np.arange(n, dtype=float), repeat)
    q = np.zeros((len(k), 6))
    qd = np.zeros((len(k), 6))
    for j, m in enumerate(motions):
        if m == "constant":
            q[:, j] = draw(st.floats(-3.0, 3.0))
        elif m == "sweep":
            w = draw(st.floats(0.01, 2.0))
            q[:, j], qd[:, j] = np.sin(w * k * 0.01), w * np.cos(w * k * 0.01)
        elif m == "copy-of-first":
            q[:, j], qd[:, j] = q[:, 0], qd[:, 0]
        elif m == "ramp":
            s = draw(st.floats(-0.5, 0.5))
            q[:, j], qd[:, j] = s * k * 0.01, s
    tau_mode = draw(st.sampled_from(["zero", "constant", "function"]))
    tau = {"zero": 0.0 * q, "constant": 0.0 * q + 0.4, "function": 0.3 * np.sin(q) + 0.1 * np.sign(qd)}[tau_mode]
    tau[:, [m == "zero" for m in motions]] = 0.0
    t = np.arange(len(k)) * 1e-3
    stamps = draw(st.sampled_from(_STAMPS))
    if stamps == "repeated":
        t = np.floor(np.arange(len(k)) / max(repeat, 2)) * 1e-3
    elif stamps == "decreasing":
        t = t[::-1].copy()
    elif stamps == "swapped":
        i = draw(st.integers(0, len(k) - 2))
        t[[i, i + 1]] = t[[i + 1, i]]
    still = [
        j
        for j, m in enumerate(motions)
        if m in ("constant", "zero") or (m == "copy-of-first" and motions[0] in ("constant", "zero"))
    ]
    kind = draw(st.sampled_from(["model-based", "paper-mlp", "full-state-mlp", "residual-mlp"]))
    return {"kind": kind, "q": q, "qd": qd, "tau": tau, "t": t, "still": still}


@SETTINGS
@given(degenerate_datasets())
def test_degenerate_training_data(case: dict[str, Any]) -> None:
    """Training ends in an error of the package's tree or in a model whose report is finite,
    warns with TrainingWarning for what its report warns about, and names every joint that does
    not move."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = tg.BiasModel.train(
                case["kind"], case["q"], case["qd"], case["tau"], t=case["t"], epochs=1, block_len=10, hidden=[4]
            )
        except tg.TactileGraspError as e:
            assert str(e)
            if np.any(np.diff(case["t"]) <= 0):
                # Unordered stamps are refused, unless the split or an effort no sensor reads
                # (checked first) already refused the data.
                assert any(
                    s in str(e) for s in ("do not increase", "split", "which no torque sensor reads")
                ), str(e)
            return
    assert np.all(np.diff(case["t"]) > 0), "unordered stamps trained"
    report = model.training_report
    assert report is not None
    figures = [report["train_seconds"], report["total_seconds"], report["samples_per_second"]]
    figures += report["val_rmse"] + report["residual_std"]
    for e in report["history"]:
        figures += [e["train_loss"], e["val_mse"], *e["val_rmse"]]
    assert all(np.isfinite(figures)), report
    assert np.all(np.isfinite(model.residual_std))
    training = [str(w.message) for w in caught if issubclass(w.category, tg.TrainingWarning)]
    assert training == report["warnings"]
    for j in case["still"]:
        assert any(w.startswith(f"joint {j + 1} ") and "does not move" in w for w in training), (j, training)
