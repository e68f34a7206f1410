"""The kernels' views (``kernels.views``): ``shaped`` is numpy's reshape of a contiguous
array, ``unowned`` the same memory without a reference, against numpy itself."""

from __future__ import annotations

import sys

import numba as nb
import numpy as np

from pcc_pin.model.kernels.views import shaped, unowned


@nb.njit
def _shapes(x, m):
    return (shaped(x[: 3 * m * m], (3, m, m)), shaped(x[2: 2 + 6 * m], (m, 6)).T,
            shaped(x[: m], (m, 1)), shaped(shaped(x[: 4 * m], (4, m))[1:3], (2 * m,)))


@nb.njit
def _write_through(x, k, value):
    v = unowned(x)
    shaped(v[: 2 * k], (2, k))[1, 0] = value  # x[k]
    total = 0.0
    for i in range(1000):  # views of views, each one passed on
        total += np.sum(shaped(unowned(x)[i % 3: i % 3 + k], (k, 1)))
    return total


def test_shaped_is_numpys_reshape():
    rng = np.random.default_rng(11)
    for m in (1, 2, 5, 6):
        x = rng.standard_normal(4 * m * m + 6 * m + 3)
        cube, tall, column, rows = _shapes(x, m)
        assert np.array_equal(cube, x[: 3 * m * m].reshape(3, m, m))
        assert np.array_equal(tall, x[2: 2 + 6 * m].reshape(m, 6).T)
        assert np.array_equal(column, x[:m].reshape(m, 1))
        assert np.array_equal(rows, x[m: 3 * m])
        assert cube.flags.c_contiguous and np.shares_memory(cube, x)


def test_unowned_views_alias_and_hold_no_reference():
    x = np.random.default_rng(12).standard_normal(40)
    before = sys.getrefcount(x)
    total = _write_through(x, 7, 2.5)
    assert x[7] == 2.5  # written through the unowned view
    assert sys.getrefcount(x) == before
    y = x.copy()
    y[7] = 2.5
    assert np.isclose(total, sum(y[i % 3: i % 3 + 7].sum() for i in range(1000)))
