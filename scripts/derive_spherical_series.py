"""Derive (and check) the Taylor series that ``pcc_pin/spherical.py`` evaluates below
``|theta| < SERIES_BELOW``; print them as unrolled Horner expressions to paste there.

The six even functions of theta (s = theta^2 is the series variable), with
``eta = atan(2/theta - cot(theta/2))`` and ``beta = b/L = sin(theta/2) / (theta cos eta)``:

    F  = f1 = 1/2 - eta/theta        G1 = F'/theta        G2 = G1'/theta
    beta                             Cb = beta'/theta     Eb = Cb'/theta

are built from exact rational series (sympy), so the coefficients carry no rounding but the
final float conversion. The number of terms kept is the smallest that leaves a tail below
``TAIL`` relative at ``|theta| = SERIES_BELOW`` (the series converge for |theta| < ~8.3).

Usage: ``python scripts/derive_spherical_series.py [--check]``; ``--check`` also compares
``pcc_pin.model.charts.theta_xy.segment_functions`` against mpmath at 60 digits over theta in
[0, 3].
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import sympy as sp

SERIES_BELOW = 2.5
TIERS = (1.0, SERIES_BELOW)  # short series for |theta| < 1 (the common case), long below 2.5
KM_TIERS = ((0.12, 6), (2.25, 9))  # (alpha^2 bound, terms) for K and M
TAIL = 2e-16
M = 30  # coefficients computed per series (in s = theta^2)

t = sp.symbols("t")


def _mul(a: list, b: list) -> list:
    out = [sp.Integer(0)] * M
    for i, x in enumerate(a[:M]):
        if x != 0:
            for j, y in enumerate(b[: M - i]):
                out[i + j] += x * y
    return out


def base_series() -> tuple[list, list]:
    """Exact coefficients (in s = t^2) of f1 = 1/2 - eta/t and beta = b/L."""
    s = sp.series((2 / t - sp.cot(t / 2)) / t, t, 0, 2 * M + 1).removeO()
    ut = [sp.Rational(s.coeff(t, 2 * k)) for k in range(M)]  # u / t
    u2 = [sp.Integer(0)] + _mul(ut, ut)[: M - 1]  # u^2 = s (u/t)^2
    one = [sp.Integer(1)] + [sp.Integer(0)] * (M - 1)
    atanc, sq, pw = [sp.Integer(0)] * M, [sp.Integer(0)] * M, one
    for k in range(M):  # atan(u)/u and sqrt(1 + u^2) as power series in u^2
        atanc = [a + sp.Rational((-1) ** k, 2 * k + 1) * p for a, p in zip(atanc, pw)]
        sq = [a + sp.binomial(sp.Rational(1, 2), k) * p for a, p in zip(sq, pw)]
        pw = _mul(pw, u2)
    f1 = [-x for x in _mul(ut, atanc)]
    f1[0] += sp.Rational(1, 2)
    half_sinc = [sp.Rational((-1) ** k, 2 ** (2 * k + 1) * sp.factorial(2 * k + 1))
                 for k in range(M)]  # sin(t/2)/t
    return f1, _mul(half_sinc, sq)


def d_over_t(c: list) -> list:
    """Coefficients of g'(t)/t for g = sum c_k t^(2k)."""
    return [2 * (k + 1) * c[k + 1] for k in range(len(c) - 1)]


def families() -> dict[str, list]:
    f1, beta = base_series()
    return {"F": f1, "G1": d_over_t(f1), "G2": d_over_t(d_over_t(f1)),
            "beta": beta, "Cb": d_over_t(beta), "Eb": d_over_t(d_over_t(beta))}


def truncate(c: list, T: float = SERIES_BELOW, tail: float = TAIL) -> list[float]:
    """The shortest head of ``c`` whose tail at ``|theta| = T`` is below ``tail`` relative."""
    cf = [float(x) for x in c]
    val = abs(sum(x * T ** (2 * j) for j, x in enumerate(cf)))
    for n in range(1, len(cf)):
        if sum(abs(x) * T ** (2 * j) for j, x in enumerate(cf) if j >= n) < tail * val:
            return cf[:n]
    raise RuntimeError("series too short")


def horner(cf: list[float], var: str = "s") -> str:
    """``c0 + s * (c1 + s * (...))`` as Python source."""
    expr = repr(cf[-1])
    for c in reversed(cf[:-1]):
        expr = f"{c!r} + {var} * {expr}" if expr[0] != "(" and "+" not in expr else \
            f"{c!r} + {var} * ({expr})"
    return expr


def check() -> float:
    """Worst relative error of segment_functions against mpmath (60 digits), theta in [0, 3]."""
    import mpmath as mp

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pcc_pin.model.charts.theta_xy import FUNCTION_NAMES, segment_functions

    mp.mp.dps = 60
    u = 2 / t - sp.cot(t / 2)
    eta = sp.atan(u)
    beta = sp.sin(t / 2) / t * sp.sqrt(1 + u**2)
    exprs: dict[str, sp.Expr] = {}
    for tag, f in (("_a", sp.Rational(1, 2) - eta / t), ("_m", 2 * eta / t)):
        a = f * t
        s1 = sp.sin(a) / t
        s2 = (sp.diff(f, t) * t + f - sp.sin(a) / t) / t**2
        s3 = (1 - sp.cos(a)) / t**2
        exprs.update({f"qv{tag}": sp.sin(a / 2) / t, f"qs{tag}": sp.cos(a / 2),
                      f"s1{tag}": s1, f"s2{tag}": s2, f"s3{tag}": s3,
                      f"d1{tag}": sp.diff(s1, t) / t, f"d2{tag}": sp.diff(s2, t) / t,
                      f"d3{tag}": sp.diff(s3, t) / t})
    c = sp.diff(beta, t) / t
    exprs.update({"beta": beta, "c": c, "e": sp.diff(c, t) / t})
    fns = {k: sp.lambdify(t, exprs[k], "mpmath") for k in FUNCTION_NAMES}
    worst = 0.0
    grid = [0.0, 1e-8, 1e-4, 1e-3] + [0.01 * k for k in range(1, 301)] + [2.4999999, 2.5]
    for th in grid:
        got = segment_functions(th)
        x = th if th > 0 else 1e-30  # the limit at 0 (to ~1e-60)
        # d2 = s2'/theta cancels like theta^-6 in the closed form: enough digits for that
        mp.mp.dps = 60 + int(7 * max(0.0, -mp.log10(x)))
        x = mp.mpf(x)
        for k, g in zip(FUNCTION_NAMES, got):
            ref = fns[k](x)
            err = float(abs((g - ref) / ref)) if ref != 0 else abs(g)
            worst = max(worst, err)
            if err > 1e-13:
                print(f"theta={th}: {k} relative error {err:.2e}")
    print(f"worst relative error over {len(grid)} thetas: {worst:.2e}")
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    for T in TIERS:
        print(f"# --- |theta| < {T}: tails below {TAIL} relative")
        for name, c in families().items():
            cf = truncate(c, T)
            print(f"# {name}: {len(cf)} terms; exact leading coefficients {c[:3]}")
            print(f"{name} = {horner(cf)}")
    for name, start in (("K", 4), ("M", 5)):  # K = sum (-1)^j x^2j/(2j+4)!, M = -sum .../(2j+5)!
        sign = 1 if name == "K" else -1
        for a2max, n in KM_TIERS:
            cf = [sign * (-1) ** j / math.factorial(2 * j + start) for j in range(n)]
            nxt = abs(a2max ** n / math.factorial(2 * n + start) / cf[0])
            print(f"# {name}, alpha^2 < {a2max}: {n} terms, next term {nxt:.1e} relative")
            print(f"{name} = {horner(cf, 'a2')}")
    if args.check:
        check()


if __name__ == "__main__":
    main()
