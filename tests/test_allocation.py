"""Chamber model and moment allocation: exactness, range, saturation, least pressure."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear, minimize

from pcc_pin.errors import InputError, NonFiniteError, ParameterError, ShapeError
from pcc_pin.hardware.valves import ChamberLayout

RNG_SEED = 1234


def _layouts() -> dict[str, ChamberLayout]:
    rng = np.random.default_rng(RNG_SEED)
    return {
        "3x4": ChamberLayout(3),
        "3x4_gains": ChamberLayout(3, alpha=rng.uniform(0.3, 2.0, 12)),
        "3x4_rot45_bias": ChamberLayout(3, (45, 135, 225, 315), alpha=[0.5, 0.8, 1.1], bias=0.3),
        "3x3": ChamberLayout(3, (0, 120, 240)),
        "3x3_gains_bias": ChamberLayout(3, (0, 120, 240), alpha=rng.uniform(0.3, 2.0, 9),
                                        bias=0.25, p_min=0.1, p_max=1.8),
        "6@60": ChamberLayout(2, (0, 60, 120, 180, 240, 300), alpha=0.7),
        "5_irregular": ChamberLayout(2, (10, 95, 170, 250, 300), alpha=rng.uniform(0.5, 1.5, 10)),
        "mixed": ChamberLayout(3, [(0, 90, 180, 270), (0, 120, 240), (30, 150, 200, 260, 330)]),
    }


LAYOUTS = _layouts()
FAST = ["3x4", "3x4_gains", "3x4_rot45_bias", "3x3", "3x3_gains_bias"]


def _random_pressures(layout: ChamberLayout, rng: np.random.Generator, k: int) -> np.ndarray:
    return rng.uniform(layout.p_lo, layout.p_max, (k, layout.n_chambers))


def test_solver_kinds() -> None:
    assert LAYOUTS["3x4"].kinds == ["pair"] * 3
    assert LAYOUTS["3x4_rot45_bias"].kinds == ["pair"] * 3
    assert LAYOUTS["3x3"].kinds == ["tri"] * 3
    assert LAYOUTS["6@60"].kinds == ["general"] * 2
    assert LAYOUTS["mixed"].kinds == ["pair", "tri", "general"]
    assert LAYOUTS["mixed"].n_chambers == 12


def test_sign_convention() -> None:
    """Chamber at gamma pushes the bend away from itself: M = alpha p (sin g, -cos g)."""
    lay = ChamberLayout(1, alpha=2.0)
    M = lay.moment_matrix
    np.testing.assert_allclose(M, 2.0 * np.array([[0, 1, 0, -1], [-1, 0, 1, 0]]), atol=0)
    # a bend toward +x (theta > 0, phi = 0) is a moment about +y: the chamber at 180 deg
    a = lay.allocate([0.0, 1.0])
    np.testing.assert_allclose(a.pressures, [0, 0, 0.5, 0], atol=1e-15)
    a = lay.allocate([1.0, 0.0])  # about +x: bend toward -y, press the +y chamber (90 deg)
    np.testing.assert_allclose(a.pressures, [0, 0.5, 0, 0], atol=1e-15)


def test_moment_matrix_block_diagonal_and_read_only() -> None:
    lay = LAYOUTS["mixed"]
    M = lay.moment_matrix
    assert M.shape == (6, 12)
    for i in range(3):
        sl = lay.chambers_of(i)
        mask = np.ones(12, dtype=bool)
        mask[sl] = False
        assert np.all(M[2 * i:2 * i + 2, mask] == 0)
    with pytest.raises(ValueError):
        M[0, 0] = 1.0
    p = np.linspace(0, 2, 12)
    np.testing.assert_allclose(lay.moments(p), M @ p)


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_reachable_moments_are_reproduced_exactly(name: str) -> None:
    lay = LAYOUTS[name]
    rng = np.random.default_rng(RNG_SEED)
    tol = 1e-12 if name in FAST else 1e-10
    for p in _random_pressures(lay, rng, 300):
        tau = lay.moments(p)
        a = lay.allocate(tau)
        assert not a.saturated.any()
        np.testing.assert_allclose(lay.moments(a.pressures), tau, rtol=0, atol=tol)
        np.testing.assert_allclose(a.achieved, tau, rtol=0, atol=tol)
        assert np.all(np.abs(a.error) <= tol)
        assert np.all((a.pressures >= lay.p_lo) & (a.pressures <= lay.p_max))


@pytest.mark.parametrize("name", list(LAYOUTS))
@pytest.mark.parametrize("scale", [1e-3, 1.0, 10.0, 1e6, 1e150, 1e300])
def test_pressures_always_in_range_and_finite(name: str, scale: float) -> None:
    lay = LAYOUTS[name]
    rng = np.random.default_rng(7)
    for _ in range(40):
        tau = rng.standard_normal(2 * lay.n_segments) * scale
        a = lay.allocate(tau)
        assert np.all(np.isfinite(a.pressures))
        assert np.all((a.pressures >= lay.p_lo) & (a.pressures <= lay.p_max))
        assert a.pressures.shape == (lay.n_chambers,)
        assert a.saturated.shape == (lay.n_segments,)
        np.testing.assert_allclose(a.achieved, lay.moments(a.pressures))
        np.testing.assert_array_equal(a.error, tau - a.achieved)


@pytest.mark.parametrize("name", list(LAYOUTS))
@pytest.mark.parametrize("factor", [1.2, 3.0, 1e4])
def test_unreachable_moments_saturate_to_the_closest_reachable(name: str, factor: float) -> None:
    lay = LAYOUTS[name]
    rng = np.random.default_rng(11)
    M = lay.moment_matrix
    for _ in range(30):
        tau = rng.standard_normal(2 * lay.n_segments)
        tau *= factor * lay.reach.max() / np.linalg.norm(tau)  # mostly out of reach
        a = lay.allocate(tau)
        for i in range(lay.n_segments):
            rows, sl = slice(2 * i, 2 * i + 2), lay.chambers_of(i)
            ref = lsq_linear(M[rows, sl], tau[rows], bounds=(lay.p_lo, lay.p_max),
                             method="bvls", tol=1e-14)
            ref_err = np.linalg.norm(M[rows, sl] @ ref.x - tau[rows])
            err = np.linalg.norm(a.error[rows])
            if ref_err > 1e-6:
                assert a.saturated[i], "an unreachable moment must be flagged"
            assert err <= ref_err + 1e-9 * factor, f"segment {i}: {err} > reference {ref_err}"


def test_saturation_on_one_segment_only() -> None:
    lay = LAYOUTS["3x3"]
    tau = lay.moments(np.full(9, 0.5))
    tau[2:4] = [100.0, -50.0]
    a = lay.allocate(tau)
    assert a.saturated.tolist() == [False, True, False]
    np.testing.assert_allclose(a.achieved[[0, 1, 4, 5]], tau[[0, 1, 4, 5]], atol=1e-12)
    assert a.any_saturated


def _qp_reference(B: np.ndarray, t: np.ndarray, lo: float, hi: float) -> np.ndarray | None:
    """min ||p - lo||^2 s.t. B p = t, lo <= p <= hi, by SLSQP (None if it did not converge)."""
    m = B.shape[1]
    best = None
    for x0 in (np.full(m, lo), np.full(m, 0.5 * (lo + hi))):
        res = minimize(lambda p: np.sum((p - lo) ** 2), x0, jac=lambda p: 2 * (p - lo),
                       bounds=[(lo, hi)] * m, method="SLSQP", tol=1e-14,
                       constraints={"type": "eq", "fun": lambda p: B @ p - t, "jac": lambda p: B},
                       options={"maxiter": 500})
        if res.success and np.linalg.norm(B @ res.x - t) < 1e-9:
            if best is None or np.sum((res.x - lo) ** 2) < np.sum((best - lo) ** 2):
                best = res.x
    return best


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_least_pressure_against_scipy(name: str) -> None:
    """Never more than the QP reference's ||p - p_lo||_2 (and, for the fast layouts, sum(p)
    equals the LP's minimum: only the chambers on the needed side are pressed)."""
    lay = LAYOUTS[name]
    rng = np.random.default_rng(99)
    M = lay.moment_matrix
    checked = 0
    for p in _random_pressures(lay, rng, 25):
        tau = lay.moments(p)
        a = lay.allocate(tau)
        for i in range(lay.n_segments):
            rows, sl = slice(2 * i, 2 * i + 2), lay.chambers_of(i)
            B, t, mine = M[rows, sl], tau[rows], a.pressures[sl]
            ref = _qp_reference(B, t, lay.p_lo, lay.p_max)
            if ref is not None:
                checked += 1
                assert np.linalg.norm(mine - lay.p_lo) <= np.linalg.norm(ref - lay.p_lo) + 1e-7
            if name in FAST:
                lp = linprog(np.ones(B.shape[1]), A_eq=B, b_eq=t,
                             bounds=[(lay.p_lo, lay.p_max)] * B.shape[1], method="highs")
                assert lp.status == 0
                assert mine.sum() <= lp.fun + 1e-9
    assert checked > 0


def test_pair_layout_presses_one_chamber_per_opposite_pair() -> None:
    lay = LAYOUTS["3x4_gains"]
    rng = np.random.default_rng(3)
    for p in _random_pressures(lay, rng, 100):
        q = lay.allocate(lay.moments(p)).pressures.reshape(3, 4)
        assert np.all(np.minimum(q[:, 0], q[:, 2]) == 0.0)
        assert np.all(np.minimum(q[:, 1], q[:, 3]) == 0.0)


@pytest.mark.parametrize("n, rotation", [(1, 0.0), (3, 45.0), (4, -30.0)])
def test_pair_layouts_are_the_closed_form_to_the_bit(n: int, rotation: float) -> None:
    """Two orthogonal opposite pairs per segment: per pair ``t = u . tau - (a+ - a-) p_lo``,
    ``p+ = min(p_lo + max(t, 0) / a+, p_max)``, ``p- = min(p_lo + max(-t, 0) / a-, p_max)``
    (the module's closed form, vectorised over 200 requests here, reachable and not): the
    allocation's pressures are these to the last bit."""
    rng = np.random.default_rng(RNG_SEED + n)
    angles = rotation + np.array([0.0, 90.0, 180.0, 270.0])
    alpha = rng.uniform(0.3, 2.0, 4 * n)
    lay = ChamberLayout(n, tuple(angles), alpha=alpha, bias=0.2, p_min=0.1, p_max=2.5)
    g = np.deg2rad(angles)
    u = np.vstack([np.sin(g), -np.cos(g)])
    u[np.abs(u) < 1e-15] = 0.0  # sin(pi) is 0: opposite chambers exactly antiparallel
    tau = rng.normal(0.0, 1.0, (200, 2 * n)) * rng.choice([0.01, 1.0, 10.0], (200, 1))
    want = np.empty((200, 4 * n))
    lo, hi = lay.p_lo, lay.p_max
    for i in range(n):
        tx, ty = tau[:, 2 * i], tau[:, 2 * i + 1]
        for j in (0, 1):  # the pairs (0, 2) and (1, 3)
            ap, am = alpha[4 * i + j], alpha[4 * i + j + 2]
            t = u[0, j] * tx + u[1, j] * ty - (ap - am) * lo
            want[:, 4 * i + j] = np.minimum(lo + np.maximum(t, 0.0) / ap, hi)
            want[:, 4 * i + j + 2] = np.minimum(lo + np.maximum(-t, 0.0) / am, hi)
    got = np.array([lay.allocate(row).pressures for row in tau])
    assert got.tobytes() == want.tobytes()


def test_three_chambers_leave_one_at_the_floor() -> None:
    lay = LAYOUTS["3x3_gains_bias"]
    rng = np.random.default_rng(5)
    for p in _random_pressures(lay, rng, 100):
        q = lay.allocate(lay.moments(p)).pressures.reshape(3, 3)
        np.testing.assert_allclose(q.min(axis=1), lay.p_lo, atol=1e-12)


@pytest.mark.parametrize("name", ["3x4_rot45_bias", "3x3_gains_bias"])
def test_bias_is_a_floor_and_zero_moment_is_exact(name: str) -> None:
    lay = LAYOUTS[name]
    assert lay.p_lo == pytest.approx(lay.p_min + lay.bias)
    a = lay.allocate(np.zeros(2 * lay.n_segments))
    assert not a.saturated.any()
    np.testing.assert_allclose(a.achieved, 0.0, atol=1e-12)
    assert np.all(a.pressures >= lay.p_lo)
    # unequal gains: the floor's own moment does not cancel, so some chamber rises above it
    if name == "3x3_gains_bias":
        assert a.pressures.max() > lay.p_lo + 1e-3


def test_bias_with_equal_gains_holds_everything_at_the_bias() -> None:
    lay = ChamberLayout(3, bias=0.4)
    a = lay.allocate(np.zeros(6))
    np.testing.assert_allclose(a.pressures, 0.4, atol=0)
    a = lay.allocate([0.0, 0.3, 0, 0, 0, 0])  # +y moment: the 180-deg chamber rises above bias
    np.testing.assert_allclose(a.pressures[:4], [0.4, 0.4, 0.7, 0.4], atol=1e-15)


def test_allocate_rejects_bad_moments() -> None:
    lay = LAYOUTS["3x4"]
    with pytest.raises(ShapeError, match=r"tau_a must have shape \(6,\)"):
        lay.allocate(np.zeros(5))
    with pytest.raises(ShapeError):
        lay.allocate(np.zeros((3, 2)))
    with pytest.raises(NonFiniteError, match="tau_a"):
        lay.allocate([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(NonFiniteError):
        lay.allocate([0, 0, np.inf, 0, 0, 0])
    with pytest.raises(ShapeError):
        lay.allocate("abc")
    with pytest.raises(ShapeError, match="pressures_bar"):
        lay.moments(np.zeros(11))


@pytest.mark.parametrize("kwargs, match", [
    ({"n_segments": 0}, "n_segments"),
    ({"n_segments": 2.5}, "n_segments"),
    ({"angles_deg": (0,)}, "2 to 8 chambers"),
    ({"angles_deg": tuple(range(0, 360, 40))}, "2 to 8 chambers"),
    ({"angles_deg": (0, 90, 360, 270)}, "both at"),
    ({"angles_deg": (0, 90, np.nan)}, "finite"),
    ({"angles_deg": [(0, 120, 240)] * 2}, "angles_deg"),
    ({"angles_deg": "north"}, "angles_deg"),
    ({"alpha": -1.0}, "alpha"),
    ({"alpha": [1.0, 2.0]}, "alpha"),
    ({"alpha": np.nan}, "alpha"),
    ({"p_min": 1.0, "p_max": 1.0}, "p_max"),
    ({"bias": -0.1}, "bias"),
    ({"bias": 2.0}, "bias"),
    ({"p_max": np.inf}, "p_max"),
])
def test_bad_layouts_are_rejected(kwargs: dict, match: str) -> None:
    args = {"n_segments": 3, **kwargs}
    with pytest.raises(InputError, match=match):
        ChamberLayout(**args)


def test_alpha_forms() -> None:
    per_seg = ChamberLayout(3, alpha=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(per_seg.alpha, np.repeat([1.0, 2.0, 3.0], 4))
    grid = ChamberLayout(2, (0, 120, 240), alpha=[[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(grid.alpha, [1, 2, 3, 4, 5, 6])
    with pytest.raises(ParameterError, match="segment must be"):
        grid.chambers_of(2)


# ----------------------------------------------------------------- extensible: the axial row
AXIAL = {
    "3x3": ChamberLayout(3, (0.0, 120.0, 240.0), alpha=[0.1, 0.12, 0.08], axial_gain=4.0,
                         p_max=2.0),
    "2x4": ChamberLayout(2, (0.0, 90.0, 180.0, 270.0), alpha=0.1,
                         axial_gain=[[4.0, 5.0, 4.0, 3.0], [4.0, 4.0, 4.0, 4.0]], bias=0.1),
}


def test_common_mode_pressure_elongates_and_bends_nothing() -> None:
    lay = ChamberLayout(2, (0.0, 120.0, 240.0), alpha=0.1, axial_gain=[4.0, 5.0])
    assert lay.moment_matrix.shape == (6, 6)
    t = lay.moments(np.full(6, 0.5))
    np.testing.assert_allclose(t[[0, 1, 3, 4]], 0.0, atol=1e-15)
    np.testing.assert_allclose(t[[2, 5]], [3 * 4.0 * 0.5, 3 * 5.0 * 0.5])  # [N]
    a = lay.allocate(t)
    np.testing.assert_allclose(a.pressures, 0.5, atol=1e-12)  # the only exact answer


@pytest.mark.parametrize("name", list(AXIAL))
def test_axial_requests_are_reproduced_with_the_least_pressure(name: str) -> None:
    """Reachable ``(tx, ty, f)`` requests come back exactly, with no more ``||p - p_lo||``
    than the QP reference (three chambers: the unique solution)."""
    lay = AXIAL[name]
    rng = np.random.default_rng(5)
    M, checked = lay.moment_matrix, 0
    for _ in range(20):
        p = rng.uniform(lay.p_lo, lay.p_max, lay.n_chambers)
        tau = lay.moments(p)
        a = lay.allocate(tau)
        assert not a.any_saturated
        np.testing.assert_allclose(a.achieved, tau, atol=1e-9)
        for i in range(lay.n_segments):
            rows, sl = slice(3 * i, 3 * i + 3), lay.chambers_of(i)
            ref = _qp_reference(M[rows, sl], tau[rows], lay.p_lo, lay.p_max)
            if ref is not None:
                checked += 1
                assert (np.linalg.norm(a.pressures[sl] - lay.p_lo)
                        <= np.linalg.norm(ref - lay.p_lo) + 1e-7)
    assert checked > 0


@pytest.mark.parametrize("name", list(AXIAL))
def test_unreachable_axial_requests_saturate_to_the_closest_weighted(name: str) -> None:
    """Out of reach: the weighted error (force row times mean(alpha / beta) [m]) is bvls's."""
    lay = AXIAL[name]
    rng = np.random.default_rng(8)
    M = lay.moment_matrix
    for _ in range(20):
        tau = rng.standard_normal(3 * lay.n_segments) * 3 * lay.reach.max()
        tau[2::3] *= 40.0  # forces [N] ~ moments / arm
        a = lay.allocate(tau)
        for i in range(lay.n_segments):
            rows, sl = slice(3 * i, 3 * i + 3), lay.chambers_of(i)
            B = M[rows, sl]
            w = np.array([1.0, 1.0, np.mean(lay.alpha[sl] / B[2])])
            ref = lsq_linear(w[:, None] * B, w * tau[rows], bounds=(lay.p_lo, lay.p_max),
                             method="bvls", tol=1e-14)
            ref_err = np.linalg.norm(w * (B @ ref.x - tau[rows]))
            assert a.saturated[i] == (ref_err > 1e-6)
            assert np.linalg.norm(w * a.error[rows]) <= ref_err + 1e-9


def test_axial_requests_need_three_rows_per_segment() -> None:
    with pytest.raises(ShapeError, match=r"\(tx, ty, f\) per segment"):
        AXIAL["3x3"].allocate(np.zeros(6))
    with pytest.raises(ParameterError, match=r"axial_gain must be finite and > 0 \[N / bar\]"):
        ChamberLayout(1, (0.0, 120.0, 240.0), axial_gain=-1.0)
