"""A discrete LQR on the twisting arm's linearised dynamics (issue 21's follow-up): the bends,
the passive twists and their rates as the state, the chambers through the bending columns of
``A`` only, the tip error as the output weight; a prototype controller for
``scripts/twist_linearise.py --feedback lqr`` and short runs.

At the posture ``c0`` (the measured one, gains refreshed every ``refresh`` ticks) with the
moments ``tau0`` that hold it, the model's forward dynamics are linearised analytically
(``SoftArm.forward_dynamics_derivatives``: ``K``, ``D``, ``A`` and gravity included)::

    d/dt [dc; dc'] = [[0, I], [dqdd/dq, dqdd/dv]] [dc; dc'] + [0; dqdd/dtau_b] dtau_b

discretised at the control period with a zero-order hold (``scipy.linalg.expm`` of the
augmented matrix), and ``K_lqr`` solves the discrete Riccati equation
(``scipy.linalg.solve_discrete_are``) with Bryson's weights from the arm::

    Q = J_x^T J_x / e_max^2 + [[0, 0], [0, J_x^T J_x]] (T_b / e_max)^2,   R = I / tau_max^2
    e_max = 1e-3 L  (L the arm's length),  tau_max = k_b pi / 2  (the moment bending a
    segment by pi / 2 against its spring),  T_b = sqrt(m L^2 / (3 k_b)) (the bending time)

(``J_x`` the tip Jacobian in theta_xy, psi's columns included, so a twist that moves the tip
costs as a bend that does). The command::

    tau_b = A_bb^-1 (ID_b(x_d) + K_bb c_d + D_bb dc_d) - K_lqr (x - x_d)

with ``x_d`` the IK's bends and rates and the twist at its equilibrium under them
(``psi_d`` by Newton on :func:`~pcc_pin.control.twist.twist_statics`, ``psi_d' = dpsi_eq/dc_b
dc_d``), so the twist's error is fed back with the bends' instead of being copied from the
measurement.

    PYTHONPATH=$PWD python scripts/twist_lqr.py [--stiffness 5 10 20 30]

prints, per twist stiffness, the spectral radius of the closed loop of the PCC twist model's
discretised linearisation at the rest posture reached under the IK at 4 s.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from pcc_pin.control.twist import twist_statics
from pcc_pin.model.arm import SoftArm

TIP_SCALE = 1e-3  # e_max / L


def bryson(arm: SoftArm) -> tuple[float, float, float]:
    """``(e_max [m], tau_max [N m], T_b [s])`` of the module docstring."""
    L = float(np.sum(arm.lengths))
    k = float(np.min(arm.stiffnesses))
    m = float(np.sum(arm.masses))
    return TIP_SCALE * L, k * np.pi / 2, float(np.sqrt(m * L ** 2 / (3 * k)))


def hold(arm: SoftArm, c: np.ndarray) -> np.ndarray:
    """The moments (nq, psi's 0) whose bending rows hold ``c`` at rest."""
    lay = arm.layout
    b = lay.bend_index
    A, K, G = arm.actuation_matrix(c), arm.stiffness_matrix(), arm.gravity(c)
    return lay.join(np.linalg.solve(A[np.ix_(b, b)], G[b] + K[np.ix_(b, b)] @ c[b]))


def discrete_model(arm: SoftArm, c: np.ndarray, period: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)``: the twisting theta_xy ``arm`` linearised at rest at ``c`` under the hold
    moments, state ``(c, dc)`` (2 nq), input the bending moments (2n), zero-order hold."""
    n, b = arm.nq, arm.layout.bend_index
    tau = hold(arm, c)
    fq, fv, ft = arm.forward_dynamics_derivatives(c, np.zeros(n), tau)
    Ac = np.block([[np.zeros((n, n)), np.eye(n)], [fq, fv]])
    Bc = np.vstack([np.zeros((n, b.size)), ft[:, b]])
    M = np.zeros((2 * n + b.size,) * 2)
    M[:2 * n, :2 * n], M[:2 * n, 2 * n:] = Ac * period, Bc * period
    E = sla.expm(M)
    return E[:2 * n, :2 * n], E[:2 * n, 2 * n:]


def nominal_twisting(twist_stiffness: float) -> SoftArm:
    """Sec. VI's preset arm with ``DiscretizedArm(twist_stiffness=...)``'s torsion in series
    (as ``twist_loop.plant_and_models``, without identifying the bending)."""
    from pcc_pin.model.presets import load_arm
    from pcc_pin.sim import DiscretizedArm

    plant = DiscretizedArm(twist_stiffness=twist_stiffness)
    n = plant.links_per_segment
    return load_arm("katzschmann2019-sim", coordinates="theta_xy").replace(
        twist=True, torsional_stiffness=plant.twist_stiffness / n,
        torsional_damping=plant.twist_damping / n,
        polar_inertia=0.5 * plant.masses * plant.radius ** 2)


def weights(arm: SoftArm, c: np.ndarray, posture: float | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's ``(Q, R)`` at ``c`` (module docstring; ``posture`` [rad]: a weight
    ``1 / posture^2`` on the bends' own error too)."""
    e_max, tau_max, tb = bryson(arm)
    J = arm.tip_jacobian(c)
    JJ = J.T @ J
    n, nb = arm.nq, arm.layout.bend_index.size
    Q = np.zeros((2 * n, 2 * n))
    Q[:n, :n], Q[n:, n:] = JJ / e_max ** 2, JJ * (tb / e_max) ** 2
    if posture is not None:
        b = arm.layout.bend_index
        Q[b, b] += 1.0 / posture ** 2
    return Q, np.eye(nb) / tau_max ** 2


def lqr_gain(arm: SoftArm, c: np.ndarray, period: float, posture: float | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(K, P, Ad, Bd)``: the discrete LQR gain (2n, 2 nq) at ``c``, the Riccati solution."""
    Ad, Bd = discrete_model(arm, c, period)
    Q, R = weights(arm, c, posture)
    P = sla.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    return K, P, Ad, Bd


def twist_equilibrium(arm: SoftArm, c: np.ndarray, iterations: int = 3
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``(c with psi at its equilibrium under the hold of c's bends, dpsi_eq/dc_b)``."""
    lay = arm.layout
    s, b = lay.twist_index, lay.bend_index
    c = np.array(c, float)
    for _ in range(iterations):
        F, S = twist_statics(arm, c)
        c[s] -= np.linalg.solve(S[:, s], F)
    F, S = twist_statics(arm, c)
    return c, -np.linalg.solve(S[:, s], S[:, b])


class LqrTwist:
    """The module docstring's command, ``torque_curvature`` as ``TwistController``'s."""

    def __init__(self, arm: SoftArm, period: float = 1e-3, refresh: int = 20,
                 posture: float | None = None) -> None:
        self.arm, self.period, self.refresh = arm, float(period), int(refresh)
        self.posture = posture
        self.K: np.ndarray | None = None
        # what scripts/twist_linearise.py's variants touch (none apply to this law)
        self.integral, self._modal, self.material_twist, self.kd = None, None, False, None
        self.frozen = False
        self._n = 0

    def reset(self) -> None:
        self.K, self._n = None, 0

    def torque_curvature(self, c: np.ndarray, dc: np.ndarray, c_des: np.ndarray,
                         dc_des: np.ndarray, ddc_des: np.ndarray) -> np.ndarray:
        arm, lay = self.arm, self.arm.layout
        b, s = lay.bend_index, lay.twist_index
        if self.K is None or (not self.frozen and self._n % self.refresh == 0):
            self.K = lqr_gain(arm, np.array(c, float), self.period, self.posture)[0]
        self._n += 1
        cd, slope = twist_equilibrium(arm, np.where(np.isin(np.arange(arm.nq), s), c, c_des))
        dcd = np.array(dc_des, float)
        dcd[s] = slope @ dcd[b]
        ddcd = np.array(ddc_des, float)
        ddcd[s] = 0.0
        A, K = arm.actuation_matrix(cd), arm.stiffness_matrix()
        D = arm.damping_matrix(cd)
        rhs = arm.inverse_dynamics(cd, dcd, ddcd) + K @ cd + D @ dcd
        tau_b = np.linalg.solve(A[np.ix_(b, b)], rhs[b])
        tau_b -= self.K @ np.concatenate([c - cd, dc - dcd])
        return lay.join(tau_b)


def main() -> None:
    import argparse

    from twist_loop import plant_and_models  # scripts/ on the path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stiffness", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0])
    parser.add_argument("--run", type=float, default=None,
                        help="run the lemniscate on DiscretizedArm for this long [s]")
    parser.add_argument("--ik-gains", type=float, nargs=2, default=(100.0, 20.0))
    parser.add_argument("--tip-scale", type=float, default=TIP_SCALE, help="e_max / L")
    parser.add_argument("--posture", type=float, default=None)
    args = parser.parse_args()
    globals()["TIP_SCALE"] = args.tip_scale
    if args.run is not None:
        from pcc_pin.control.closed_loop import run_closed_loop
        from pcc_pin.control.ik import TipIK
        from pcc_pin.control.pipeline import ControlPipeline
        from pcc_pin.control.trajectories import lemniscate
        from pcc_pin.errors import DivergenceError
        for kt in args.stiffness:
            plant, _, arm = plant_and_models(kt, "theta_xy")
            pipe = ControlPipeline(arm, lemniscate, controller=LqrTwist(
                arm, posture=args.posture), ik=TipIK(arm, kp=args.ik_gains[0],
                                                     kd=args.ik_gains[1]))
            try:
                log = run_closed_loop(plant, arm, lemniscate, args.run, pipeline=pipe,
                                      progress=False)
                e = log.tip_error[log.window(min(10.0, 0.5 * args.run))]
                print(f"{kt:g}: tip RMS {1e3 * np.sqrt(np.mean(e ** 2)):.3f} mm, max "
                      f"{1e3 * e.max():.3f} mm", flush=True)
            except DivergenceError as exc:
                print(f"{kt:g}: {exc}", flush=True)
        return
    for kt in args.stiffness:
        arm = plant_and_models(kt, "theta_xy")[2]
        c = twist_equilibrium(arm, arm.layout.join(np.array([0.6, 0.3, -0.8, 0.5, 0.9, -0.4,
                                                             0.2, 0.7])))[0]
        K, P, Ad, Bd = lqr_gain(arm, c, 1e-3)
        rho = np.abs(np.linalg.eigvals(Ad - Bd @ K)).max()
        print(f"{kt:g}: open {np.abs(np.linalg.eigvals(Ad)).max():.6f}, closed {rho:.6f}")


if __name__ == "__main__":
    main()
