"""The kernels' boundary: arguments converted inside numba's dispatch, off the hot path.

Every entry point of :mod:`pcc_pin.model.kernels` has one explicit signature, and numba's
dispatcher compares the types of a call's arguments with it in C on every call. A call that
matches (contiguous, writable float64 vectors, ints, floats) runs as it is: no Python-level
test of any argument's type, shape or flags (such a test cost ~0.15 us a vector, ~0.5 us of a
model call's ~4 us). A call that does not match (a list, a read-only or strided array, an
int array, an int for a float) makes the dispatcher ask for a new compilation, which
:func:`convert_on_mismatch` replaces by the conversion:

* an argument the entry point checks by status (:data:`CHECKED`) becomes a fresh contiguous
  float64 copy (:func:`~pcc_pin.validation.kernel_vector`), or an empty vector if it is not
  a vector of numbers: the kernel then reports its size or finiteness, and the front end
  raises the :class:`~pcc_pin.errors.PccPinError` naming it, before any work;
* one of the model's vectors that an earlier call has checked (:data:`VALUES`: ``q``, ``dq``
  handed on from ``k_inputs`` to the pullback, ...) is copied the same way if it is a vector
  of numbers, a float or int argument becomes a Python float or int;
* anything else stays as it is, and the call raises numba's ``TypeError`` (the front end's
  own arrays always match: such a call is a bug, not bad input).

then the entry point is called again with the converted arguments. Compilation stays off:
nothing here compiles, and a call that still does not match raises.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping

import numpy as np

from ..validation import kernel_vector

#: The arguments each entry point checks by status (size and finiteness; the slots of the
#: kernels' docstrings): a value that is not a vector of numbers reaches them empty.
CHECKED: Mapping[str, frozenset[str]] = {name: frozenset(args) for name, args in {
    "k_inputs": ("q", "dq", "ddq"),
    "e_forward": ("tau", "ext"),
    "k_plant_start": ("q", "dq"),
    "e_impedance": ("q", "w", "tau"),
    "e_solve_actuation": ("q", "u"),
    "e_actuation_blocks": ("q",),
    "k_feedforward_inputs": ("dq_des", "ddq_des"),
    "k_control_inputs": ("q", "dq", "q_des", "dq_des", "ddq_des"),
    "e_feedback": ("c", "dc", "cd", "dcd"),
    "e_clik": ("c", "dc", "p_d", "dp_d", "ddp_d", "tip", "vel"),
    "e_envelope": ("tau", "tip"),
}.items()}

#: The model's vectors that reach unchecked slots after a checked call with the same value
#: (``arm.inverse_dynamics(q, ...)``: ``k_inputs`` checks ``q``, ``k_pullback`` reads it).
VALUES = frozenset({"q", "dq", "ddq", "qdd", "tau"})

_F64 = np.dtype(np.float64)


def _exact(x: object) -> bool:
    """Whether ``x`` is what a ``float64[::1]`` argument takes as it is."""
    return (type(x) is np.ndarray and x.dtype == _F64 and x.ndim == 1
            and x.flags.c_contiguous and x.flags.writeable and x.flags.aligned)


def _checked_vector(x: object) -> object:
    return x if _exact(x) else kernel_vector(x)


def _vector(x: object) -> object:
    """``x`` converted if it is a vector of numbers, else as it is (numba's TypeError)."""
    if _exact(x):
        return x
    v = kernel_vector(x)
    return v if v.size else x  # (an empty vector would be read past its end)


def _scalar(kind: type) -> Callable[[object], object]:
    convert = operator.index if kind is int else float

    def scalar(x: object) -> object:
        try:
            return convert(x)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return x  # left to numba's TypeError
    return scalar


def _converters(name: str, dispatcher: object) -> tuple[Callable[[object], object] | None, ...]:
    """One converter per argument of the entry point ``name`` (None: passed as it is)."""
    from numba.core import types

    code = dispatcher.py_func.__code__  # type: ignore[attr-defined]
    params = code.co_varnames[: code.co_argcount]
    (signature,) = dispatcher.signatures  # type: ignore[attr-defined]
    checked = CHECKED.get(name, frozenset())
    out: list[Callable[[object], object] | None] = []
    for p, t in zip(params, signature):
        if isinstance(t, types.Array) and t.ndim == 1 and t.dtype == types.float64:
            out.append(_checked_vector if p in checked else _vector if p in VALUES else None)
        elif t == types.int64:
            out.append(_scalar(int))
        elif t == types.float64:
            out.append(_scalar(float))
        else:
            out.append(None)
    return tuple(out)


def convert_on_mismatch(name: str, dispatcher: object) -> None:
    """Make the entry point ``dispatcher`` (named ``name``) convert the arguments of a call
    that matches no signature, and call itself again with them (module docstring).

    numba's dispatcher (``numba/_dispatcher.cpp``, ``compile_and_invoke``) calls
    ``_compile_for_args(*args)`` on a miss when compiling is allowed, and calls the callable
    it returns with the same arguments; compiling itself stays impossible (``compile`` is
    never reached from here).
    """
    converters = _converters(name, dispatcher)

    def converted(*args: object) -> object:
        new = tuple(a if c is None else c(a) for a, c in zip(args, converters))
        if all(x is y for x, y in zip(new, args)):
            types = ", ".join(type(a).__name__ for a in args)
            raise TypeError(f"kernel {name}: no signature matches the arguments ({types})")
        return dispatcher(*new)  # type: ignore[operator]

    def on_mismatch(*args: object, **kws: object) -> Callable[..., object]:
        return converted

    dispatcher._compile_for_args = on_mismatch  # type: ignore[attr-defined]
    dispatcher._can_compile = True  # type: ignore[attr-defined]
