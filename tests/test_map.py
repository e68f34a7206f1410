"""The shape functions eta(theta), b(theta) and their derivatives against 40-digit arithmetic,
and the generated coefficient tables against their generator."""

import subprocess
import sys
from pathlib import Path

import mpmath as mp
import pytest

from pcc_pin.model import kernels
from pcc_pin.model.shapes import SHAPE_NAMES, shape_functions

mp.mp.dps = 40
ROOT = Path(__file__).resolve().parents[1]


def eta(t):
    return mp.atan(2 / t - mp.cot(t / 2))


def b_over_L(t):
    return mp.sin(t / 2) / (t * mp.cos(eta(t)))


T0 = kernels.PT_BELOW  # the series / closed-form switch
THETAS = [1e-6, 1e-3, 0.1, 0.3, 0.5, 0.8, T0 * (1 - 1e-9), T0, T0 * (1 + 1e-9), 1.5, 2.5, 3.0]


@pytest.mark.parametrize("t", THETAS + [-x for x in THETAS])
def test_shape_functions_match_high_precision(t):
    got = shape_functions(t)
    assert len(got) == len(SHAPE_NAMES) == 8
    x = mp.mpf(t)
    want = [mp.diff(eta, x, k) for k in range(4)] + [mp.diff(b_over_L, x, k) for k in range(4)]
    # the closed forms of the third derivatives lose a few digits just above the switch
    tol = [1e-14, 1e-14, 1e-13, 1e-12, 1e-15, 1e-14, 1e-13, 1e-12]
    for name, g, w, tl in zip(SHAPE_NAMES, got, want, tol):
        assert abs(g - float(w)) <= tl * max(abs(float(w)), 1e-3), (name, t)


def test_limits_at_straight():
    assert shape_functions(0.0) == pytest.approx((0.0, 1 / 6, 0.0, 1 / 135, 0.5, 0.0, -1 / 36,
                                                  0.0))


def test_coefficient_tables_are_what_the_generator_writes():
    """The tables in kernels/tables.py are written once, by scripts/derive_spherical_series.py
    (from two exact sympy series): the file is what the script would write now."""
    pytest.importorskip("sympy")
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "derive_spherical_series.py"),
                        "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
