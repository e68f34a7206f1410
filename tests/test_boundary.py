"""The kernels' boundary (``pcc_pin.model.boundary``): arguments numba's dispatch does not
take as they are (lists, read-only, strided, int or float32 arrays) are converted there and
give the bit-identical result of the contiguous float64 call; bad ones raise the
PccPinError naming the argument before any Pinocchio pass; the per-tick calls with the
model's own arrays never reach the conversion; nothing is compiled on a mismatch."""

from __future__ import annotations

import numpy as np
import pytest

from pcc_pin import SoftArm
from pcc_pin.control.controller import PccController
from pcc_pin.control.ik import TipIK
from pcc_pin.errors import NonFiniteError, PccPinError, ShapeError
from pcc_pin.model import kernels

CHARTS = ("phi_theta", "theta_xy")
ENTRIES = [name for name in kernels.__all__ if name.startswith(("k_", "e_"))]


def random_arm(rng: np.random.Generator, coordinates: str, extensible: bool) -> SoftArm:
    """2-4 segments of 0.1-0.4 m, 0.05-0.3 kg (realistic ranges)."""
    n = int(rng.integers(2, 5))
    extra = {"axial_stiffness": rng.uniform(20.0, 200.0, n)} if extensible else {}
    return SoftArm(n, rng.uniform(0.1, 0.4, n), rng.uniform(0.05, 0.3, n),
                   rng.uniform(0.2, 2.0, n), rng.uniform(0.01, 0.2, n),
                   coordinates=coordinates, extensible=extensible, **extra)


def variants(x: np.ndarray) -> list[object]:
    """``x`` in the forms the dispatch does not take as they are: a list, a tuple, a
    read-only array, a strided view, a long-double array (the same numbers)."""
    read_only = x.copy()
    read_only.setflags(write=False)
    strided = np.repeat(x, 2)[::2]
    assert not strided.flags.c_contiguous
    return [x.tolist(), tuple(x), read_only, strided, np.asarray(x, dtype=np.longdouble)]


def model_calls(arm: SoftArm) -> dict:
    """The front ends with one vector argument left free (the others contiguous float64)."""
    s = arm.evaluate
    return {
        "inverse_dynamics": lambda q, x: arm.inverse_dynamics(q, x, x),
        "forward_dynamics": lambda q, x: arm.forward_dynamics(q, q, x),
        "mass_matrix": lambda q, x: arm.mass_matrix(x),
        "id_derivatives": lambda q, x: arm.inverse_dynamics_derivatives(q, x, q),
        "fd_derivatives": lambda q, x: arm.forward_dynamics_derivatives(x, q, q),
        "feedforward": lambda q, x: arm.feedforward(q, q, x, q),
        "state": lambda q, x: s(x, q).forward_dynamics(q),
        "step": lambda q, x: s(q, q).step(x, 1e-3),
        "solve_actuation": lambda q, x: s(q).solve_actuation(x, 0.01),
        "damping": lambda q, x: arm.damping_derivative(q, x),
    }


@pytest.mark.parametrize("coordinates", CHARTS)
@pytest.mark.parametrize("extensible", [False, True])
def test_converted_calls_equal_the_float64_call(coordinates: str, extensible: bool) -> None:
    rng = np.random.default_rng([19, extensible, len(coordinates)])
    arm = random_arm(rng, coordinates, extensible)
    q = arm.layout.join(rng.uniform(-1.0, 1.0, 2 * arm.n_segments))
    if extensible:
        q[arm.layout.axial_index] = rng.uniform(-0.1, 0.1, arm.n_segments) * arm.lengths
    for name, call in model_calls(arm).items():
        want = call(q, q)
        for x in variants(q):
            got = call(q, x)
            for g, w in zip(got if isinstance(got, tuple) else [got],
                            want if isinstance(want, tuple) else [want]):
                np.testing.assert_array_equal(g, w, err_msg=f"{name} of {type(x).__name__}")


@pytest.mark.parametrize("coordinates", CHARTS)
def test_bad_input_is_named_and_changes_nothing(coordinates: str) -> None:
    """Each front end names the bad argument (the shape or the value given, as
    ``validation.as_vector`` says it); the arm's results are the same afterwards."""
    rng = np.random.default_rng(7)
    arm = random_arm(rng, coordinates, False)
    m = arm.nq
    q = rng.uniform(-1.0, 1.0, m)
    bad = {"abc": (ShapeError, "vector of"), "short": (ShapeError, rf"\({m},\).*\({m - 1},\)"),
           "column": (ShapeError, rf"\({m}, 1\)"), "nan": (NonFiniteError, "finite")}
    values = {"abc": "abc", "short": q[:-1].tolist(), "column": q[:, None],
              "nan": np.r_[np.nan, q[1:]]}
    names = {"inverse_dynamics": "dq", "forward_dynamics": "tau_a", "mass_matrix": "q",
             "id_derivatives": "dq", "fd_derivatives": "q", "feedforward": "dq_des",
             "state": "q", "step": "tau_a", "solve_actuation": "u", "damping": "dq"}
    calls = model_calls(arm)
    before = {name: call(q, q) for name, call in calls.items()}
    for name, call in calls.items():
        for kind, (error, text) in bad.items():
            with pytest.raises(error, match=rf"{names[name]} .*{text}"):
                call(q, values[kind])
    for name, call in calls.items():
        got, want = call(q, q), before[name]
        for g, w in zip(got if isinstance(got, tuple) else [got],
                        want if isinstance(want, tuple) else [want]):
            np.testing.assert_array_equal(g, w, err_msg=name)


def _counting(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Record every entry point's conversion (a call its signature does not take)."""
    seen: list[str] = []
    for name in ENTRIES:
        disp = getattr(kernels, name)
        hook = disp._compile_for_args

        def counted(*args: object, _hook=hook, _name=name) -> object:
            seen.append(_name)
            return _hook(*args)
        monkeypatch.setattr(disp, "_compile_for_args", counted)
    return seen


@pytest.mark.parametrize("coordinates", CHARTS)
def test_the_per_call_paths_take_no_conversion(coordinates: str,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """With the model's arrays every call matches its signature (the conversion is off the
    hot path), and with a list it does not (so the count can be nonzero)."""
    rng = np.random.default_rng(3)
    arm = random_arm(rng, coordinates, False)
    q, dq = rng.uniform(-1.0, 1.0, arm.nq), rng.uniform(-1.0, 1.0, arm.nq)
    ctl, ik = PccController(arm, feedback="paper"), TipIK(arm)
    tip = arm.evaluate(q).tip.copy()
    seen = _counting(monkeypatch)
    for call in model_calls(arm).values():
        call(q, dq)
    ctl.torque(q, dq, q, dq, dq)
    ik.step(1e-3, tip, tip, np.zeros(3), np.zeros(3))
    assert seen == []
    arm.inverse_dynamics(q, dq.tolist(), dq)
    ctl.torque(q, dq, q.tolist(), dq, dq)
    ik.step(1e-3, tip.tolist(), tip, np.zeros(3), np.zeros(3))
    assert {"k_inputs", "k_control_inputs", "e_clik"} <= set(seen)


def test_mismatches_compile_nothing_and_misuse_is_a_type_error() -> None:
    arm = random_arm(np.random.default_rng(5), "theta_xy", False)
    arm.inverse_dynamics(*[[0.1] * arm.nq] * 3)
    for name in ENTRIES:
        assert len(getattr(kernels, name).signatures) == 1, name
    e = arm._engine
    with pytest.raises(TypeError, match="k_pullback"):
        e.k_pullback(e.chart_id, "q", np.zeros(arm.model.nv), e.W, np.empty(arm.nq))
    with pytest.raises(PccPinError):
        arm.inverse_dynamics(np.zeros(arm.nq), None, [1, 2])
