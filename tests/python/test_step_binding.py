"""`TactileController.step` and `step_into` bind and convert their own call in Rust and are left
out of the Python error wrapper (`tactile_grasp/_boundary.py`, `SELF_CHECKED`): every wrong
call still raises the package's exception, with the message pyo3's own binding would give and
the argument named as the wrapper names it, and leaves the controller untouched."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import pytest

import tactile_grasp as tg
from tactile_grasp import _boundary


def test_the_self_checked_methods_are_native_and_listed() -> None:
    assert _boundary.SELF_CHECKED == {"TactileController": frozenset({"step", "step_into"})}
    for cls_name, names in _boundary.SELF_CHECKED.items():
        cls = getattr(tg, cls_name)
        for name in names:
            method = inspect.getattr_static(cls, name)
            assert not hasattr(method, "__wrapped__"), f"{cls_name}.{name} is wrapped"
            assert type(method).__name__ == "method_descriptor"
    # Its neighbours still go through the wrapper.
    assert hasattr(inspect.getattr_static(tg.TactileController, "reset"), "__wrapped__")


def test_the_signatures_are_the_declared_ones() -> None:
    assert str(inspect.signature(tg.TactileController.step)) == (
        "(self, /, q, qd, tau_s, *, t=None, finger_closure=0.0)"
    )
    assert str(inspect.signature(tg.TactileController.step_into)) == (
        "(self, /, q, qd, tau_s, out, *, t=None, finger_closure=0.0)"
    )
    assert tg.TactileController.step.__doc__ and "One control tick" in tg.TactileController.step.__doc__


Z = np.zeros(6)
STEP = "TactileController.step()"
WRONG_CALLS: list[tuple[tuple[Any, ...], dict[str, Any], type[Exception], str]] = [
    ((Z, Z), {}, tg.InputTypeError, f"{STEP} missing 1 required positional argument: 'tau_s'"),
    ((Z,), {}, tg.InputTypeError, f"{STEP} missing 2 required positional arguments: 'qd' and 'tau_s'"),
    ((), {}, tg.InputTypeError, f"{STEP} missing 3 required positional arguments: 'q', 'qd', and 'tau_s'"),
    ((Z, Z, Z, Z), {}, tg.InputTypeError, f"{STEP} takes 3 positional arguments but 4 were given"),
    ((Z, Z, Z), {"speed": 1.0}, tg.InputTypeError, f"{STEP} got an unexpected keyword argument 'speed'"),
    ((Z, Z, Z), {"qd": Z}, tg.InputTypeError, f"{STEP} got multiple values for argument 'qd'"),
    ((Z, Z, Z), {"t": "soon"}, tg.InputTypeError, "argument 't': must be real number, not str"),
    (
        (Z, Z, Z),
        {"finger_closure": None},
        tg.InputTypeError,
        "argument 'finger_closure': must be real number, not NoneType",
    ),
    ((Z, Z, Z), {"t": 10**400}, tg.InputOverflowError, "argument 't': int too large to convert to float"),
    ((Z, Z, None), {}, tg.InputError, "argument 'tau_s' must be a float64 numpy array, got NoneType"),
]


@pytest.mark.parametrize(("args", "kwargs", "cls", "message"), WRONG_CALLS)
def test_wrong_calls_raise_the_packages_errors(
    home: np.ndarray, args: tuple[Any, ...], kwargs: dict[str, Any], cls: type[Exception], message: str
) -> None:
    ctrl = tg.TactileController(tg.BiasModel.none())
    ctrl.step(home, Z, Z)
    t = ctrl.t
    with pytest.raises(cls) as info:
        ctrl.step(*args, **kwargs)
    assert str(info.value) == message
    assert isinstance(info.value, tg.TactileGraspError)
    assert ctrl.t == t and ctrl.status == "approaching"


def test_keywords_bind_as_positionals_do(home: np.ndarray) -> None:
    a = tg.TactileController(tg.BiasModel.none())
    b = tg.TactileController(tg.BiasModel.none())
    tau = np.full(6, 0.5)
    qd_a, finger_a = a.step(home, Z, tau, t=0.25, finger_closure=0.1)
    qd_b, finger_b = b.step(tau_s=tau, q=home, qd=Z, finger_closure=0.1, t=0.25)
    assert np.array_equal(qd_a, qd_b) and finger_a == finger_b
    assert a.t == b.t == 0.25
    out = np.full(6, np.nan)
    finger = b.step_into(home, Z, tau, out=out, t=0.5)
    qd, finger_ref = a.step(home, Z, tau, t=0.5)
    assert np.array_equal(out, qd) and finger == finger_ref


def test_step_into_refuses_a_wrong_call_and_leaves_out_untouched(home: np.ndarray) -> None:
    ctrl = tg.TactileController(tg.BiasModel.none())
    out = np.full(6, 7.0)
    with pytest.raises(tg.InputTypeError, match=r"step_into\(\) missing 1 required positional argument: 'out'"):
        ctrl.step_into(home, Z, Z)  # type: ignore[call-arg]
    with pytest.raises(tg.InputTypeError, match="argument 't'"):
        ctrl.step_into(home, Z, Z, out, t="x")  # type: ignore[arg-type]
    with pytest.raises(tg.InputError, match="argument 'out'"):
        ctrl.step_into(home, Z, Z, np.zeros(5))
    assert np.array_equal(out, np.full(6, 7.0)) and ctrl.t == 0.0
