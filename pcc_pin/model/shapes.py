"""The shape functions of a PCC segment's augmented joints: ``eta(theta)`` and ``b(theta)``.

Table I's joints carry ``theta/2 - eta``, ``b`` and ``eta``, with the smooth, stable choices
(eqs. 7-8 as printed jump as theta crosses 0, see ``docs/model.md``):

    eta(theta) = arctan(2/theta - cot(theta/2))        odd,  theta/6 + theta^3/810 + ...
    b(theta)   = L sin(theta/2) / (theta cos(eta))     even, L/2 - L theta^2/72 + ...

The compiled kernels (:mod:`pcc_pin.model.kernels`) evaluate both with their first three
derivatives: below ``|theta| < kernels.PT_BELOW`` (1 rad) from Taylor series with exact
rational coefficients (the closed forms cancel there; ``scripts/derive_spherical_series.py``
writes them), above from the closed forms of the kernels' docstring. The derivatives give
``Jm = dm/dq``, ``dJm/dt`` and the analytic derivatives of the dynamics: nothing here
differentiates numerically.
"""

from __future__ import annotations

#: Order of :func:`shape_functions`'s output (``beta = b/L``; primes are d/dtheta).
SHAPE_NAMES = ("eta", "eta'", "eta''", "eta'''", "beta", "beta'", "beta''", "beta'''")


def shape_functions(t: float) -> tuple[float, ...]:
    """:data:`SHAPE_NAMES` at ``theta = t`` [rad]; exact at 0 (the kernels' evaluation)."""
    from . import kernels

    return tuple(kernels.e_shapes(kernels.PHI_THETA, float(t)).tolist())
