"""A discrete LQR on the twisting arm's linearised dynamics (issue 21's follow-up, a prototype
outside the package): bends, passive twists and their rates as the state, the chambers
through the bending columns of ``A`` only, the tip error as the output weight; judged by the
spectral radius of the whole sampled loop (twisting PCC plant, estimator, ``TipIK``, this
law), then by short ``DiscretizedArm`` runs. **It does not meet the bar** (figures below).

At the posture ``c0`` (the measured one; the gain is recomputed every ``refresh`` ticks) under
the moments ``tau0`` that hold it, the model is linearised analytically
(``SoftArm.forward_dynamics_derivatives``: ``K``, ``D``, ``A`` and gravity in it)::

    d/dt [dc; dc'] = [[0, I], [dqdd/dq, dqdd/dv]] [dc; dc'] + [0; dqdd/dtau_b] dtau_b

discretised at the control period with a zero-order hold (``scipy.linalg.expm`` of the
augmented matrix), and ``K_lqr`` solves ``scipy.linalg.solve_discrete_are`` with Bryson's
weights from the arm::

    Q = [[J^T J / e_max^2 + E_b / theta_s^2, 0], [0, w J^T J (T_b / e_max)^2]]
    R = I / tau_max^2
    e_max = s_tip L  (L the arm's length; --tip-scale, 1e-3),  theta_s the bends' own error
    (--posture [rad], 0.1), tau_max = k_b pi / 2 (the moment bending a segment by pi / 2
    against its spring), T_b = sqrt(m L^2 / (3 k_b)) (the bending time), w = 1 or 0 (--no-rate)

(``J`` the tip Jacobian, psi's columns included; ``E_b`` the bends' diagonal). The command::

    tau_b = A_bb^-1 (ID(x_d) + K c_d + D c_d')_b - K_lqr (x - x_d)

with ``x_d`` the IK's bends and rates and the twist at its equilibrium under them (Newton on
``twist_statics``, ``psi_d' = dpsi_eq/dc_b c_d'``), so the twist's error is fed back with the
bends' instead of being copied from the estimate.

    PYTHONPATH=$PWD python scripts/twist_lqr.py [--stiffness 5 10 20 30] [--tip-scale 1e-3]
        [--posture 0.1] [--no-rate] [--run 15 [--identified]]

Without ``--run``: per twist stiffness, on the twisting PCC model as the plant (Sec. VI's arm,
``DiscretizedArm``'s torsion in series), the loop is run 4 s toward the lemniscate's start with
(17) and ``TipIK`` (defaults), then started at rest at that posture (its twist at equilibrium)
and the one-tick map of the whole loop is linearised by central differences; printed the
spectral radius and ``s = ln(rho) / T`` for this law, (17) alone and the default modal law.
Measured (loaded machine; ``TipIK`` 100, 20):

| kt [N m/rad] | LQR (1e-3, 0.1) | LQR (1e-2, 0.1, no rate) | (17) | modal (default) |
|---|---|---|---|---|
| 5 | +34.6 /s | +4.57 /s | +53.6 /s | +47.3 /s |
| 10 | **-0.06** | **-0.10** | +13.8 | +10.8 |
| 20 | -0.07 | -0.11 | +0.41 | -0.11 |
| 30 | -0.08 | -0.10 | -0.10 | -0.10 |

(``scripts/twist_linearise.py --plant pcc --nominal --feedback lqr [--posture 0]`` at 10, at
its own 4 s posture: without the bend weight (``--posture 0``) ``+2.19 +- 2.1j``; with it
``+0.14`` (the IK's drift; ``ik:25,10`` ``-0.17``); ``TipIK`` with (17) ``+11.27 +- 16.4j``;
on the identified model without the bend weight ``+2.26 +- 1.9j``.) So on the model the LQR
removes the IK's oscillatory mode at 10 and 20 and keeps the twist under 0.2 deg, not at 5.

``--run``: the lemniscate (22) at 1 kHz on ``DiscretizedArm(twist_stiffness=...)`` with the
nominal twisting model (``--identified``: ``twist_loop.plant_and_models``'s). Every variant
diverges, earlier than the default loop (6.9 s at 10, 4.8 s at 5), near the hanging posture
during the blend (|tau_a| > 100 N m): 10 N m/rad: (1e-3, 0.1) at 0.52 s (identified model
0.52 s; IK 25, 10: 0.59 s; without the bend weight, identified, 0.57 s), (1e-2, 0.1) 0.69 s,
(3e-2, 0.3) 1.83 s, (1e-1, 1) 1.92 s, (1e-2, 0.1, no rate) 2.80 s (bounded over 2 s at 1.28 mm);
5 N m/rad: (1e-3, 0.1) 0.52 s, (1e-2, 0.1, no rate) 1.01 s. The material bend rate
(``control.twist.material_bend_rate``) instead of the measured one: same times. The gentler
the gains, the later: the law is far more aggressive than (17) (straight arm, (1e-3, 0.1):
position gains up to 29 N m/rad, rate gains up to 6.8 N m s/rad against (17)'s 5 and 0.25),
and its model (the PCC twist) is not the links' (the twist turns the measured bend by half
itself on ``DiscretizedArm``, docs/model.md "Twisting segments").
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from pcc_pin.control.twist import twist_statics
from pcc_pin.model.arm import SoftArm

PERIOD = 1e-3  # the control period [s]
TIP_SCALE = 1e-3  # e_max / L
POSTURE: float | None = 0.1  # theta_s [rad]
RATE = True  # weigh the tip's rate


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
            ) -> tuple[np.ndarray, np.ndarray]:  # posture None: POSTURE
    """Bryson's ``(Q, R)`` at ``c`` (module docstring; ``posture`` [rad]: a weight
    ``1 / posture^2`` on the bends' own error too)."""
    e_max, tau_max, tb = bryson(arm)
    J = arm.tip_jacobian(c)
    JJ = J.T @ J
    n, nb = arm.nq, arm.layout.bend_index.size
    Q = np.zeros((2 * n, 2 * n))
    posture = POSTURE if posture is None else posture
    Q[:n, :n], Q[n:, n:] = JJ / e_max ** 2, float(RATE) * JJ * (tb / e_max) ** 2
    if posture:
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


def spectral_radius(arm: SoftArm, bends: np.ndarray, controller: object) -> float:
    """The whole sampled loop's one-tick map (PCC plant, estimator, ``TipIK``,
    ``controller``) started at rest at ``bends`` (twist at equilibrium), tip target held, 40
    ticks in; its largest ``|lambda|`` by central differences (it reaches into the objects'
    state, as ``twist_linearise.py``)."""
    from pcc_pin.control.ik import TipIK
    from pcc_pin.control.pipeline import ControlPipeline
    from pcc_pin.sim import PCCPlant

    c = twist_equilibrium(arm, arm.layout.join(bends))[0]
    plant = PCCPlant(arm)
    plant.set_state(c, np.zeros(arm.nq))
    p0 = arm.tip(c)
    pipe = ControlPipeline(arm, lambda t: (p0, np.zeros(3), np.zeros(3)),
                           controller=controller, ik=TipIK(arm))
    est, ik = pipe.estimator, pipe.ik

    def tick(t: float) -> None:
        plant.apply(pipe.tick(t, plant.frames()).tau_a)
        plant.step(PERIOD)

    for k in range(40):
        tick(k * PERIOD)
    t = 40 * PERIOD
    if isinstance(controller, LqrTwist):
        controller.frozen = True  # the gain at the posture
    cut = np.cumsum([0, arm.nq, arm.nq, arm.nq, est._X.size, arm.nq, arm.nq])

    def get() -> np.ndarray:
        return np.concatenate([plant.q, plant.v, est.q, est._X, ik._c, ik._dc])

    def step(z: np.ndarray) -> np.ndarray:
        q, v, eq, X, ic, idc = (z[cut[i]:cut[i + 1]].copy() for i in range(6))
        plant.set_state(q, v)
        est.q, est._X, est.t = eq, X, t - PERIOD
        ik._c, ik._dc, ik._q, ik._dq = ic, idc, ic.copy(), idc.copy()
        pipe._t_prev = t - PERIOD
        tick(t)
        return get()

    z0 = get()
    J = np.column_stack([(step(z0 + 1e-6 * e) - step(z0 - 1e-6 * e)) / 2e-6
                         for e in np.eye(z0.size)])
    return float(np.abs(np.linalg.eigvals(J)).max())


def posture(arm: SoftArm) -> np.ndarray:
    """The bends (2n) the default loop reaches on the PCC model in 4 s toward the
    lemniscate's start ((17), ``TipIK``)."""
    from pcc_pin.control.ik import TipIK
    from pcc_pin.control.pipeline import ControlPipeline
    from pcc_pin.control.trajectories import lemniscate
    from pcc_pin.control.twist import TwistController
    from pcc_pin.sim import PCCPlant

    plant = PCCPlant(arm)
    plant.reset()
    p0 = lemniscate(0.0)[0]
    pipe = ControlPipeline(arm, lambda t: (p0, np.zeros(3), np.zeros(3)),
                           controller=TwistController(arm, feedback="paper"), ik=TipIK(arm))
    for k in range(4000):
        plant.apply(pipe.tick(k * PERIOD, plant.frames()).tau_a)
        plant.step(PERIOD)
    return arm.layout.bending(pipe.estimator.c)


def main() -> None:
    import argparse

    from twist_loop import plant_and_models  # scripts/ on the path

    from pcc_pin.control.twist import TwistController

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stiffness", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0])
    parser.add_argument("--run", type=float, default=None,
                        help="run the lemniscate on DiscretizedArm for this long [s]")
    parser.add_argument("--identified", action="store_true",
                        help="--run: the model identified from the plant (slow)")
    parser.add_argument("--ik-gains", type=float, nargs=2, default=(100.0, 20.0))
    parser.add_argument("--tip-scale", type=float, default=TIP_SCALE, help="e_max / L")
    parser.add_argument("--posture", type=float, default=POSTURE, help="theta_s [rad]")
    parser.add_argument("--no-rate", action="store_true", help="no weight on the tip's rate")
    args = parser.parse_args()
    globals().update(TIP_SCALE=args.tip_scale, POSTURE=args.posture, RATE=not args.no_rate)
    if args.run is not None:
        from pcc_pin.control.closed_loop import run_closed_loop
        from pcc_pin.control.ik import TipIK
        from pcc_pin.control.pipeline import ControlPipeline
        from pcc_pin.control.trajectories import lemniscate
        from pcc_pin.errors import DivergenceError
        from pcc_pin.sim import DiscretizedArm
        for kt in args.stiffness:
            if args.identified:
                plant, _, arm = plant_and_models(kt, "theta_xy")
            else:
                plant, arm = DiscretizedArm(twist_stiffness=kt), nominal_twisting(kt)
            plant.reset()
            pipe = ControlPipeline(arm, lemniscate, controller=LqrTwist(arm), ik=TipIK(
                arm, kp=args.ik_gains[0], kd=args.ik_gains[1]))
            try:
                log = run_closed_loop(plant, arm, lemniscate, args.run, pipeline=pipe,
                                      progress=False)
                e = log.tip_error[log.window(min(10.0, 0.5 * args.run))]
                print(f"{kt:g}: tip RMS {1e3 * np.sqrt(np.mean(e ** 2)):.3f} mm, max "
                      f"{1e3 * e.max():.3f} mm", flush=True)
            except DivergenceError as exc:
                print(f"{kt:g}: {exc}", flush=True)
        return
    print("| kt [N m/rad] | bends | LQR | (17) | modal |\n|---|---|---|---|---|")
    for kt in args.stiffness:
        arm = nominal_twisting(kt)
        bends = posture(arm)
        cells = []
        for ctl in (LqrTwist(arm), TwistController(arm, material_twist=False, feedback="paper"),
                    TwistController(arm, material_twist=False)):
            rho = spectral_radius(arm, bends, ctl)
            cells.append(f"{rho:.6f} (s {np.log(rho) / PERIOD:+.2f})")
        print(f"| {kt:g} | {np.round(np.hypot(*bends.reshape(-1, 2).T), 2).tolist()} | "
              + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
