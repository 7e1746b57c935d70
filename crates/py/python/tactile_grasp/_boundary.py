"""Puts every call into the native module under the package's exception tree, once, at import.

pyo3 converts the arguments of a binding before the binding's own code (and its checks) runs,
and raises Python's built-in errors when that fails: a ``TypeError`` for ``frame=None``, an
``OverflowError`` for ``epochs=-1``, and would raise a ``RuntimeError("Already borrowed")`` when
a second thread calls into an object whose first call released the GIL (a backstop here: the
bindings borrow their objects themselves and raise :class:`ConcurrentUseError`, getters and
``repr`` included, which this wrapper cannot reach). :func:`install` replaces every method,
static method, class method (made a static method: see :func:`_install_class`) and function of the native module by a thin wrapper that re-raises
those as :class:`InputTypeError`, :class:`InputOverflowError`, :class:`InputError` and
:class:`ConcurrentUseError` (all :class:`TactileGraspError`, and still the built-in they were).

The wrappers touch nothing on the way in; the happy path costs one Python call frame with
argument packing, about 4-5 empty Python calls (docs/PYTHON.md, "Input checking and errors"). Only errors raised by the native code itself are
converted: an exception from a user's callback (``BiasModel.train(progress=...)``) has a Python
frame under the wrapper's and propagates unchanged.

Constructors (``Sim(...)``) cannot be wrapped this way (a Python ``__new__`` on a native type
would call itself); the bindings convert their arguments with the same mapping in Rust
(``crates/py/src/errors.rs``, ``Checked``). The methods of :data:`SELF_CHECKED` bind and convert
their whole call in Rust too (``Signature`` there) and are left unwrapped: they are the ones
called at the control rate, where the wrapper's frame is a sixth of the call or more.
"""

from __future__ import annotations

import functools
import re
import types
from collections.abc import Callable
from typing import Any

from tactile_grasp.exceptions import (
    ConcurrentUseError,
    InputError,
    InputOverflowError,
    InputTypeError,
    TactileGraspError,
)

#: The methods whose binding raises the package's exceptions for any wrong call itself (an
#: argument missing, extra, of the wrong type or out of range: ``crates/py/src/errors.rs``,
#: ``Signature`` and ``extract_arg``), by class name; :func:`install` leaves them unwrapped.
#: The wrapper's frame was about 2.7 k of the 15.8 k instructions of ``TactileController.step``
#: (docs/PERFORMANCE.md, "The control tick").
SELF_CHECKED: dict[str, frozenset[str]] = {
    "TactileController": frozenset({"step", "step_into"}),
}

_NOTE = re.compile(r"while processing '([^']*)'")
_CONVERTED = (TypeError, OverflowError, ValueError, RuntimeError)


def translate(e: BaseException) -> BaseException | None:
    """The package's exception for a built-in one raised by the native module (None: keep it).

    The message names the argument when pyo3 said which one (in a ``__notes__`` entry)."""
    if isinstance(e, TactileGraspError) or not isinstance(e, _CONVERTED):
        return None
    message = str(e)
    for note in getattr(e, "__notes__", ()):
        m = _NOTE.search(note)
        if m and m.group(1) not in message:
            message = f"argument '{m.group(1)}': {message}"
    cls: type[BaseException]
    if isinstance(e, OverflowError):
        cls = InputOverflowError
    elif isinstance(e, TypeError):
        cls = InputTypeError
    elif isinstance(e, ValueError):  # e.g. a str with a NUL byte or a lone surrogate for a path
        cls = InputError
    elif "borrowed" in message:  # pyo3's PyBorrowError / PyBorrowMutError
        cls = ConcurrentUseError
        message = (
            f"{message}: this object is in use by another thread; "
            "each thread should make its own (or serialise the calls)"
        )
    else:
        return None
    return cls(message)


def _wrap(f: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(f)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return f(*args, **kwargs)
        except _CONVERTED as e:
            # Raised by native code only if no Python frame lies under this one.
            if e.__traceback__ is not None and e.__traceback__.tb_next is not None:
                raise
            new = translate(e)
            if new is None:
                raise
            raise new from None

    return call


def install(module: types.ModuleType) -> None:
    """Wraps the functions and the classes' methods of ``module`` (the native module) in place.
    Idempotent."""
    if getattr(module, "_boundary_installed", False):
        return
    for name in dir(module):
        obj = getattr(module, name)
        if isinstance(obj, types.BuiltinFunctionType):
            f = _wrap(obj)
            f.__module__ = module.__name__
            setattr(module, name, f)
        elif isinstance(obj, type) and obj.__module__ in ("tactile_grasp", module.__name__):
            _install_class(obj, module.__name__)
    module._boundary_installed = True  # type: ignore[attr-defined]


def _install_class(cls: type, module_name: str) -> None:
    self_checked = SELF_CHECKED.get(cls.__name__, frozenset())
    for name, attr in list(vars(cls).items()):
        if name in self_checked:
            continue
        if isinstance(attr, staticmethod):
            setattr(cls, name, staticmethod(_named(_wrap(attr.__func__), cls, name, module_name)))
        elif isinstance(attr, types.ClassMethodDescriptorType):
            # A static method around the method bound to the class (the native types are final,
            # so no subclass could ask for another `cls`): unlike a Python classmethod it pickles
            # by reference, also with cloudpickle (Ray), which `BiasModel.__reduce__` needs.
            setattr(cls, name, staticmethod(_named(_wrap(getattr(cls, name)), cls, name, module_name)))
        elif isinstance(attr, types.MethodDescriptorType):
            setattr(cls, name, _named(_wrap(attr), cls, name, module_name))
        # getset descriptors take no arguments; slot wrappers (__repr__, __eq__) accept any.


def _named(f: Callable[..., Any], cls: type, name: str, module_name: str) -> Callable[..., Any]:
    """Names a wrapper as the attribute it replaces, so pickle finds it by reference."""
    f.__module__ = module_name
    f.__qualname__ = f"{cls.__name__}.{name}"
    return f
