"""The order of PCCPlant's step, RA34PW2, and of its error estimate, measured.

The tableau (the published coefficients, ``kernels.plant``) is run here in Hairer and Wanner's
untransformed form on a problem with a closed-form solution, with the exact Jacobian and with
other matrices ``W`` (a W-method keeps its order for any): global error ratios of ~8 for the
third-order solution, ~4 for the embedded second-order one. The compiled step is then run at
fixed steps on a random arm against scipy's DOP853 (rtol 1e-13) on ``arm.forward_dynamics``
(checked against a point-mass Lagrangian elsewhere).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from pcc_pin.model.arm import SoftArm
from pcc_pin.model.kernels import plant as tableau
from pcc_pin.model.presets import hanging_base


def rosenbrock_w(f, W: np.ndarray, y0: np.ndarray, T: float, n: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(y(T), y^(T))``: ``n`` steps of RA34PW2 and, from the same starts, of its embedded
    solution (each step from the third-order one), ``(I - h g W) k_i = h f(Y_i) + h W sum_{j<i}
    gamma_ij k_j``, ``W`` constant."""
    al, ga, b, bh = (tableau.RA34PW2_ALPHA, tableau.RA34PW2_GAMMAS, tableau.RA34PW2_B,
                     tableau.RA34PW2_BHAT)
    h = T / n
    lhs = np.eye(y0.size) - h * ga[0, 0] * W
    y, embedded = y0.copy(), np.zeros_like(y0)
    for _ in range(n):
        k: list[np.ndarray] = []
        for i in range(4):
            Y = y + sum((al[i, j] * k[j] for j in range(i)), np.zeros_like(y))
            r = h * f(Y) + h * W @ sum((ga[i, j] * k[j] for j in range(i)), np.zeros_like(y))
            k.append(np.linalg.solve(lhs, r))
        embedded = embedded + sum(
            (c * kj for c, kj in zip(bh - b, k)), np.zeros_like(y))  # y^ - y+ of each step
        y = y + sum(c * kj for c, kj in zip(b, k))
    return y, embedded


def test_the_tableau_is_third_order_for_any_w_and_its_embedded_pair_second():
    """``x' = -r^2 y``, ``y' = r^2 x`` (``r = |(x, y)|`` stays, the angle turns at ``r^2``):
    the error at ``T`` falls ~8-fold per halving of ``h`` with the Jacobian at the start (kept
    for every step), with none
    (``W = 0``: an explicit Runge-Kutta method) and with an arbitrary ``W``; the embedded
    solution's local errors, summed, ~4-fold (order 2 globally). The error is computed
    against the closed form, not the method."""
    r0, T = 1.3, 1.0
    y0 = np.array([r0, 0.0])

    def f(y: np.ndarray) -> np.ndarray:
        r2 = y @ y
        return np.array([-r2 * y[1], r2 * y[0]])

    exact = r0 * np.array([math.cos(r0 ** 2 * T), math.sin(r0 ** 2 * T)])
    jac = np.array([[0.0, -r0 ** 2], [3 * r0 ** 2, 0.0]])  # the Jacobian at y0, frozen
    for W in (jac, np.zeros((2, 2)), np.array([[0.3, -1.0], [2.0, 0.1]])):
        errs, est = [], []
        for n in (40, 80, 160):
            y, e = rosenbrock_w(f, W, y0, T, n)
            errs.append(np.abs(y - exact).max())
            est.append(np.abs(e).max())
        for a, b in zip(errs, errs[1:]):
            assert 6.5 < a / b < 9.5, errs  # 8: third order
        for a, b in zip(est, est[1:]):
            assert 3.2 < a / b < 4.8, est  # 4: the embedded pair's second order
        assert errs[-1] < 1e-5


def test_the_tableau_meets_the_order_conditions():
    """Hairer and Wanner's conditions (IV.7, Table 7.1) to order 3 for ``b`` and 2 for
    ``b^``, with ``beta = alpha + gamma`` below the diagonal, and stiff accuracy (``b`` is
    the last row of ``alpha + gamma``: the step ends on its last stage's point)."""
    al, ga = tableau.RA34PW2_ALPHA, tableau.RA34PW2_GAMMAS
    g = tableau.RA34PW2_GAMMA
    beta = np.tril(al + ga, -1)
    bp, a2 = beta.sum(1), al.sum(1) ** 2
    for w, order in ((tableau.RA34PW2_B, 3), (tableau.RA34PW2_BHAT, 2)):
        third = (abs(w @ a2 - 1 / 3), abs(w @ beta @ bp - (1 / 6 - g + g * g)))
        assert abs(w.sum() - 1) < 1e-14 and abs(w @ bp - (0.5 - g)) < 1e-14
        assert max(third) < 1e-14 if order == 3 else max(third) > 1e-3, third
    assert np.abs(al[3] + ga[3] - tableau.RA34PW2_B).max() < 1e-15


def _errors_by_step(seed: int, hs: tuple[float, ...], stepper) -> tuple[list, list, list]:
    """A 3-segment arm drawn on ``seed`` (hanging, ``theta_xy``) under constant moments from a
    drawn state, stepped at each fixed ``h`` of ``hs`` to 20 ms by ``stepper(arm, tau)``'s
    ``(q, v, h) -> (q, v, error estimate)``: the largest errors in ``q`` and ``qd`` against
    DOP853 (rtol 1e-13) and the median per-step estimate, one per ``h``."""
    rng = np.random.default_rng(seed)
    n = 3
    k = rng.uniform(0.5, 5.0, n)
    arm = SoftArm(n, rng.uniform(0.08, 0.3, n), rng.uniform(0.05, 0.4, n), k,
                  rng.uniform(0.02, 0.3, n) * k, base=hanging_base(), coordinates="theta_xy")
    q0, v0 = rng.normal(0.0, 0.6, arm.nq), rng.normal(0.0, 1.0, arm.nq)
    tau = rng.normal(0.0, 0.1, arm.nq)
    T, m = 0.02, arm.nq

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[m:], arm.forward_dynamics(x[:m], x[m:], tau)])

    ref = solve_ivp(f, (0.0, T), np.concatenate([q0, v0]), method="DOP853", rtol=1e-13,
                    atol=1e-14).y[:, -1]
    step = stepper(arm, tau)
    eq, ev, est = [], [], []
    for h in hs:
        q, v, errs = q0, v0, []
        for _ in range(int(round(T / h))):
            q, v, err = step(q, v, h)
            errs.append(err)
        eq.append(np.abs(q - ref[:m]).max())
        ev.append(np.abs(v - ref[m:]).max())
        est.append(np.median(errs))
    return eq, ev, est


def test_the_plants_step_and_its_estimate_are_third_order_on_a_random_arm():
    """The compiled step (``ArmState.step``) at fixed ``h`` on a 3-segment arm drawn at
    random, both charts' physics in ``theta_xy``, under constant moments from a drawn state:
    the error at 20 ms against DOP853 falls more than 4.4-fold per halving of ``h`` in ``q`` and
    ``qd``, more so at the smaller steps (ROS2, the step before, gave ~4): order 3 approached
    from below, as the stiff light modes (``b / beta`` to ~1e-6 s) reduce a Rosenbrock
    method's order at steps above their time scale (Hairer and Wanner IV.15); the per-step
    estimate falls ~8-fold (local ``h^3``). On the smoother arm of ``test_pcc_plant.py`` the
    ratios are ~8-9."""
    eq, ev, est = _errors_by_step(
        2607, (1e-4, 5e-5, 2.5e-5),
        lambda arm, tau: lambda q, v, h: arm.evaluate(q, v).step(tau, h)[:3])
    for series in (eq, ev):  # measured 5.8, 6.3 (q) and 4.6, 5.2 (qd): rising towards 8
        r1, r2 = series[0] / series[1], series[1] / series[2]
        assert 4.4 < r1 < r2 < 9, series
    for a, b in zip(est, est[1:]):
        assert 6 < a / b < 10, est


def test_ros2_is_second_order_for_any_w():
    """ROS2 (``PCCPlant(method="ros2")``, Verwer et al.'s form, as ``tests/test_plant_step.py``'s
    reference, which the compiled step equals) on the closed-form problem above: the error at
    ``T`` falls ~4-fold per halving of ``h`` with the frozen Jacobian, none and an arbitrary
    ``W`` (a W-method of order 2); its estimate against the embedded linearly implicit Euler
    solution, summed, ~2-fold (order 1 globally)."""
    r0, T, g = 1.3, 1.0, 1.0 - 1.0 / math.sqrt(2.0)
    y0 = np.array([r0, 0.0])

    def f(y: np.ndarray) -> np.ndarray:
        r2 = y @ y
        return np.array([-r2 * y[1], r2 * y[0]])

    exact = r0 * np.array([math.cos(r0 ** 2 * T), math.sin(r0 ** 2 * T)])
    jac = np.array([[0.0, -r0 ** 2], [3 * r0 ** 2, 0.0]])
    for W in (jac, np.zeros((2, 2)), np.array([[0.3, -1.0], [2.0, 0.1]])):
        errs, est = [], []
        for n in (80, 160, 320):
            h, y, e = T / n, y0.copy(), np.zeros(2)
            lhs = np.eye(2) - g * h * W
            for _ in range(n):
                k1 = np.linalg.solve(lhs, f(y))
                k2 = np.linalg.solve(lhs, f(y + h * k1) - 2.0 * k1)
                e, y = e + 0.5 * h * (k1 + k2), y + h * (1.5 * k1 + 0.5 * k2)
            errs.append(np.abs(y - exact).max())
            est.append(np.abs(e).max())
        for a, b in zip(errs, errs[1:]):
            assert 3.5 < a / b < 4.5, errs
        for a, b in zip(est, est[1:]):
            assert 1.7 < a / b < 2.3, est


def test_the_ros2_step_and_its_estimate_are_second_order_on_a_random_arm():
    """``PCCPlant(method="ros2")``'s compiled step (``PlantStepper(arm, "ros2")``, the exact
    Jacobian each step) at fixed ``h`` on a 3-segment arm drawn at random, under constant
    moments from a drawn state: the per-step estimate falls 4-fold per halving of ``h``
    (local ``h^2``; RA34PW2's falls 8-fold) and the error at 20 ms against DOP853 at least
    ~4-fold in ``q`` and ``qd`` (measured 5.6-8.9 in ``q``, 5.5-7.9 in ``qd``: as for RA34PW2,
    the stiff light modes' transient sets the global error at these steps, unevenly)."""
    from pcc_pin.model.stepper import PlantStepper

    def ros2(arm: SoftArm, tau: np.ndarray):
        attempt = PlantStepper(arm, "ros2").attempts(tau)
        return lambda q, v, h: attempt(q, v, h)[:3]

    eq, ev, est = _errors_by_step(2611, (4e-4, 2e-4, 1e-4), ros2)
    for series in (eq, ev):
        for a, b in zip(series, series[1:]):
            assert a / b > 3.6, series
    for a, b in zip(est, est[1:]):
        assert 3.7 < a / b < 4.3, est
