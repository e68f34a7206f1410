"""Compiled kernels of the reduced dynamics in both charts (numba, cached on disk).

What is here: the map ``xi = m(q)`` with ``Jm qd``, ``Jm qdd + dJm/dt qd`` and the per-segment
blocks of ``Jm``, ``dJm/dt`` and of the third derivatives of ``m``; the pullback ``Jm^T f``;
the point-mass mass matrix from Pinocchio's joint Jacobians; the impedance and actuation
terms and their ``q``-derivatives; the assembly of the analytic inverse- and forward-dynamics
derivatives from ``pinocchio.computeRNEADerivatives``; the plant's linearly implicit step;
external wrenches' generalised force and its derivative (:mod:`.forces`);
small dense solves (Cholesky, LU); the control layer's per-tick maths for every layout
(:mod:`.estimate`: the estimator's reading of the frames; :mod:`.curvature`: the chart
conversions; :mod:`.control`: the CLIK step, eq. (17)'s PD and ``A^-1``; :mod:`.modal`: the
modal feedback law and its integral action; :mod:`.actuation`)
and the link-chain plant's (:mod:`.links`). The maths is in ``docs/model.md`` and
in the docstrings.

Why compiled: at three segments one ``pinocchio.rnea`` on the augmented robot costs 2-4 us;
the same map in plain Python cost ~9 us (19 scalar functions per segment in ``theta_xy``,
list-to-array conversions), numpy's ~1 us per call was worse. A numba call costs ~0.05 us plus
~0.07 us per array argument, so every entry point takes few arrays: the per-state work array
``W`` carries the lengths, masses, gravity, the per-segment scalars and the RNEA inputs, and
Pinocchio reads ``xi, v, a`` through views of it (no copy).

Cache: every function is compiled with ``cache=True`` (``__pycache__`` next to these files
when writable, else the user-wide cache; ``NUMBA_CACHE_DIR`` overrides). numba keys each
function's cache on its own source file only: a change in a callee or in a frozen global table
defined in another file would leave stale machine code behind (numba PRs #8396 and #9563,
"extend cache invalidation to other files", were never merged). So this package gives all its
functions one source stamp, a hash of every module in it (:func:`_install_package_stamp`): any
edit here recompiles the lot (~2 min once on 2 cores; loading from the cache takes ~0.3-1 s
per process).
The coefficient tables (:mod:`.tables`) are written by ``scripts/derive_spherical_series.py``.
The package is imported when the first ``SoftArm`` is built, never by ``import pcc_pin``.

Entry points (``k_*``, ``e_*``) carry explicit signatures: they are compiled (or loaded from
the cache) at import, and take contiguous float64 vectors; numba's dispatcher matches a
call's types in C, and a call that does not match is converted in the dispatch
(:mod:`pcc_pin.model.boundary`, installed on every entry point at the end of this module), so
the front end (:mod:`pcc_pin.model.engine`) checks nothing in Python on the hot path. Those
that check their inputs return a status, 0 or ``4 k + kind`` (:func:`~.common.status`):
argument slot ``k`` (0 q, 1 dq, 2 ddq/qdd, 3 tau/u, more where an entry says) has the wrong
size (``SIZE``), a NaN/inf (``NONFINITE``, each entry tested with ``isfinite``) or, slot 0,
an elongation ``delta_L_i <= -L_i`` (``LENGTH``); ``engine.status_error`` names it.

Work array (offsets from :func:`offsets`):
``W = [L (n) | mu (n) | g (3) | S (n NS) | xi (nqx) | v (nv) | a (nv) | L0 (n) | m_p | d | n]``
with ``L`` the current lengths (``L0 + delta_L``, written by :func:`k_inputs`; ``L0`` without
elongation), ``m_p`` the tip payload [kg], ``d`` the coordinates per segment: 2 (the chart's
bending pair) or 3 (the pair, then ``delta_L`` [m]: extensible segments, whose prismatic
joints carry ``b = (L0 + delta_L) beta(theta)``). ``q``, ``tau`` and every reduced matrix are
laid out segment by segment, ``d`` entries each.

Per-segment scalars ``S``:

* ``phi_theta`` (``NS = 8``): ``eta, eta', eta'', eta''', beta, beta', beta'', beta'''``
  (``beta = b/L``; primes d/dtheta). Series in ``s = theta^2`` below ``|theta| < PT_BELOW``,
  closed forms above: ``u = 2/t - cot(t/2)``, ``eta = atan u``,
  ``beta = (sin(t/2)/t) sqrt(1 + u^2)``, and (``w2 = 1 + u^2``)

      u'   = -2/t^2 + 1/(2 sin^2(t/2)),      u''  = 4/t^3 - cos(t/2)/(2 sin^3(t/2)),
      u''' = -12/t^4 + (1 + 2 cos^2(t/2))/(4 sin^4(t/2)),
      eta' = u'/w2,  eta'' = u''/w2 - 2 u u'^2/w2^2,
      eta''' = u'''/w2 - 6 u u' u''/w2^2 - 2 u'^3/w2^2 + 8 u^2 u'^3/w2^3,

  ``beta``'s derivatives by Leibniz from ``sin(t/2)/t`` and ``sqrt(w2)``.

* ``theta_xy`` (``NS = 26``): per joint ``exp(f w)`` (outer ``[0:11]``: ``f = f1``; middle
  ``[11:22]``: ``f = 1 - 2 f1``) ``qv, qs, s1, s2, s3, d1, d2, d3, dd1, dd2, dd3``, then
  ``beta, c, e, h``. With ``D = (1/theta) d/dtheta = 2 d/ds`` (so ``d F(s)/d theta_x =
  theta_x D F``): ``d_k = D s_k``, ``dd_k = D d_k``, ``c = D beta``, ``e = D c``, ``h = D e``.
  They are 2-jets in ``D`` of ``f, g1 = D f, g2 = D g1, g3 = D g2`` (series below
  ``|theta| < XY_BELOW``, closed forms through ``eta'''``, ``beta'''`` above) and of the entire
  functions ``S_j(x) = sum_k (-1)^k x^k / (2k + j)!`` at ``x = alpha^2 = f^2 s``
  (``S_1 = sin(alpha)/alpha``), with ``dS_j/dx = (j S_{j+2} - S_{j+1}) / 2``:

      s1 = f S_1,   s2 = g1 + f^3 S_3,   s3 = f^2 S_2,
      D x = 2 f (f + g1 s),   D^2 x = 8 f g1 + 2 s (g1^2 + f g2),
      qv = sin(alpha/2)/theta = (f/2) S_1(x/4),   qs = cos(alpha/2) = 1 - (x/4) S_2(x/4),

  so no difference of nearly equal numbers is formed, everything is exact at ``theta = 0``,
  and ``qs`` keeps its sign past ``alpha = pi`` without a trigonometric branch.
"""

from __future__ import annotations

import hashlib
import threading
from pathlib import Path

HERE = Path(__file__).resolve().parent


def package_stamp() -> str:
    """A hash of every module of this package: the source stamp of all its cached functions."""
    h = hashlib.sha256()
    for path in sorted(HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _install_package_stamp() -> None:
    """Make numba's cache locators stamp this package's functions with :func:`package_stamp`.

    numba (``numba.core.caching``) picks, per function, the first of its locator classes that
    accepts it; the source stamp a locator reports is saved in the cache index and compared
    at load (a mismatch recompiles). Subclasses of the file-backed locators, put first and
    accepting only files of this package, report the package's stamp instead of the file's.
    """
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba < 0.62
    mixin = caching._SourceFileBackedLocatorMixin
    if getattr(impl, "_pcc_pin_stamp", None):
        return
    stamp = package_stamp()

    def stamped(base: type) -> type:
        class Locator(base):  # type: ignore[misc, valid-type]
            def get_source_stamp(self) -> str:
                return stamp

            @classmethod
            def from_function(cls, py_func, py_file):  # noqa: ANN001, ANN206
                if Path(py_file).resolve().parent != HERE:
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = Locator.__qualname__ = f"PackageStamped{base.__name__}"
        return Locator

    impl._locator_classes = ([stamped(c) for c in impl._locator_classes if issubclass(c, mixin)]
                             + list(impl._locator_classes))
    impl._pcc_pin_stamp = stamp


_install_package_stamp()


def _say_compiling() -> None:
    import sys

    # a cold cache (a first install, an update) takes ~2 min here, silently otherwise; only
    # to a terminal (a captured or logged stderr keeps its lines as the caller wrote them)
    if not sys.stderr.isatty():
        return
    print("pcc-pin: compiling the model's kernels (numba; once per install, ~2 min) ...",
          file=sys.stderr, flush=True)


def _announce_slow_load(after: float = 3.0) -> threading.Timer:
    """Say so on stderr if loading the kernels takes longer than ``after`` [s] (loading them
    from the cache takes ~0.3-1 s; compiling them ~2 min)."""
    timer = threading.Timer(after, _say_compiling)
    timer.daemon = True
    timer.start()
    return timer


_timer = _announce_slow_load()

from .actuation import e_actuation_blocks, e_solve_actuation  # noqa: E402
from .common import LENGTH, NONFINITE, NQX, NS, PHI_THETA, ROWS, SIZE, TAIL, THETA_XY, offsets  # noqa: E402, E501
from .control import (  # noqa: E402
    e_clik,
    e_control,
    e_envelope,
    e_feedback,
    k_clamp,
    k_control_inputs,
)
from .curvature import k_pt_to_xy, k_rename, k_xy_to_pt  # noqa: E402
from .entries import (  # noqa: E402
    e_coriolis,
    e_forward,
    e_forward_derivatives,
    e_id_derivatives,
    e_impedance,
    e_jacobians,
    e_map_derivatives,
    e_mass,
    e_shapes,
    e_tip,
    k_feedforward_inputs,
    k_inputs,
    k_pullback,
)
from .estimate import e_estimate, e_read_frames  # noqa: E402
from .forces import e_wrenches  # noqa: E402
from .links import e_link_rhs, e_link_update  # noqa: E402
from .modal import NOT_SPD, e_integral, e_modal_control, e_modal_gains  # noqa: E402
from .plant import (  # noqa: E402
    METHOD_ERROR_ORDER,
    METHOD_NODES,
    METHOD_STAGES,
    METHODS,
    ROS2_GAMMA,
    e_plant_jacobian,
    e_plant_next,
    e_plant_reuse,
    k_plant_start,
)
from .tables import PT_BELOW, XY_BELOW  # noqa: E402
from .work import (  # noqa: E402
    BUFFER,
    PARAMS,
    PLANT_Y,
    POINT,
    START,
    TAU,
    buffer_size,
    carry_size,
    plant_work,
    work_offsets,
)

_timer.cancel()

__all__ = ["LENGTH", "METHOD_ERROR_ORDER", "METHOD_NODES", "METHOD_STAGES", "METHODS",
           "NONFINITE", "NQX", "NS", "PHI_THETA", "PLANT_Y", "BUFFER", "PARAMS", "POINT",
           "START", "TAU", "buffer_size", "carry_size",
           "plant_work", "work_offsets", "PT_BELOW", "ROS2_GAMMA", "ROWS",
           "SIZE", "TAIL", "THETA_XY", "XY_BELOW", "e_actuation_blocks", "e_clik", "e_control",
           "e_coriolis", "e_envelope", "e_estimate", "e_feedback",
           "e_read_frames", "k_clamp",
           "k_pt_to_xy", "k_rename", "k_xy_to_pt",
           "e_forward", "e_forward_derivatives", "e_id_derivatives", "e_impedance", "e_jacobians",
           "e_link_rhs", "e_link_update", "e_map_derivatives", "e_mass", "e_plant_next",
           "e_plant_jacobian", "e_plant_reuse", "e_shapes", "e_solve_actuation", "e_tip",
           "e_wrenches",
           "k_control_inputs", "k_feedforward_inputs", "k_inputs", "k_plant_start",
           "k_pullback", "offsets",
           "package_stamp", "NOT_SPD", "e_integral", "e_modal_control", "e_modal_gains"]


def _convert_on_mismatch() -> None:
    """Every entry point converts the arguments of a call that matches no signature
    (:mod:`pcc_pin.model.boundary`): installed once all of them are compiled, so no compiled
    caller sees the change."""
    from ..boundary import convert_on_mismatch

    for name in __all__:
        if name.startswith(("k_", "e_")):
            convert_on_mismatch(name, globals()[name])


_convert_on_mismatch()
