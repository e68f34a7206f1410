"""The shape functions eta(theta), b(theta) and their derivatives against 40-digit arithmetic."""

import mpmath as mp
import numpy as np
import pytest

from pcc_pin.model.shapes import shape_functions, shape_functions_array

mp.mp.dps = 40


def eta(t):
    return mp.atan(2 / t - mp.cot(t / 2))


def b_over_L(t):
    return mp.sin(t / 2) / (t * mp.cos(eta(t)))


THETAS = [1e-6, 1e-3, 0.1, 0.3, 0.4999, 0.5, 0.5001, 0.8, 1.5, 2.5, 3.0]


@pytest.mark.parametrize("t", THETAS + [-x for x in THETAS])
def test_shape_functions_match_high_precision(t):
    got = shape_functions(t)
    x = mp.mpf(t)
    want = [eta(x), mp.diff(eta, x), mp.diff(eta, x, 2),
            b_over_L(x), mp.diff(b_over_L, x), mp.diff(b_over_L, x, 2)]
    # eta'' loses a few digits to cancellation just above the series' range (|t| ~ 0.5)
    tol = [1e-14, 1e-14, 5e-12, 1e-15, 1e-13, 1e-13]
    for g, w, tl in zip(got, want, tol):
        assert abs(g - float(w)) <= tl * max(abs(float(w)), 1e-3)


def test_limits_at_straight_and_array_form():
    assert shape_functions(0.0) == pytest.approx((0.0, 1 / 6, 0.0, 0.5, 0.0, -1 / 36))
    t = np.array(THETAS + [0.0] + [-x for x in THETAS])
    arr = np.array(shape_functions_array(t))
    ref = np.array([shape_functions(float(x)) for x in t]).T
    assert np.allclose(arr, ref, rtol=1e-14, atol=1e-17)


@pytest.mark.parametrize("t", [np.array([0.0, 0.1, -0.3]), np.array([0.7, -2.0, 3.0])])
def test_array_form_with_one_branch_only(t):
    arr = np.array(shape_functions_array(t))
    ref = np.array([shape_functions(float(x)) for x in t]).T
    assert np.allclose(arr, ref, rtol=1e-14, atol=1e-17)
