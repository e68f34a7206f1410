"""Prototypes, not in the package: tip IKs on a twisting arm that account for the passive
twist, each a :class:`~pcc_pin.control.ik.TipIK` whose step (21) (damped pseudo-inverse, null
space, in numpy; no curvature clamp: the lemniscate stays below it) resolves the pairs'
accelerations with another inverse ``W`` (issue 21's leads; all measured worse than or no
better than ``TipIK`` below ``twist_stiffness`` 20, see the docstrings' figures).

``--inverse effective``: the tip Jacobian the bends have once the passive twist has settled,
``J_eff = J_b + J_s Psi``, ``Psi = d psi_eq / dc_b = -S_ss^-1 S_sb`` (``S`` from
:func:`~pcc_pin.control.twist.twist_statics`, closed form). On ``DiscretizedArm``, the default
controller, 60 s, tip RMS over [10, 60] s, machine loaded, IK gains ``50, 14``:
``twist_stiffness`` 30 0.633 mm, 20 0.807 mm (``TipIK``: 1.55 mm at the same gains, 2.18 mm
at its default 100, 20), 10 and 5 still diverge (6.82 s, 4.67 s).

``--inverse static`` / ``dynamic``: the tip first, then, in its null space, bends that do not
change the twist's load (:func:`neutral_inverse` with ``S_sb``: the quasi-static load, pulled
to 0 with the rest posture's gains) or whose accelerations do not load it (with ``W_d = A_sb
A_bb^-1 B_bb - B_sb``, the computed-torque moments' and the inertial coupling's load), the
rest posture in what remains. The static one makes ``J_eff W = I`` and the twist's zero
dynamics its own (``S_ss``), and yet diverges sooner (theta_xy, default controller, 20 s, loaded
machine): ``DiscretizedArm`` at 10 and 5 at 4.80 s and 4.11 s (``TipIK``: 6.9 s, 4.8 s),
twists to 120-160 deg; on the twisting PCC model itself (``kt`` = 5/6 per segment) 4.07 s
(without the pull to 0: 4.10 s; ``TipIK`` 6.68 s); the dynamic one 3.07 s there (2.98 s at
10/6, where ``TipIK`` tracks at 1.48 mm for 10 s). The neutral bends move the tip less per
radian (smallest singular value of ``J_b`` on ``S_sb``'s null space 0.05-0.09 against
0.2-0.24, ``|W|`` up to 4x ``|J_b^+|``), so the same tip feedback asks for larger bend
accelerations, which load the twist dynamically.

    PYTHONPATH=$PWD python scripts/twist_effective_ik.py [--inverse effective] [--stiffness 20]
        [--ik-gains 50 14] [--duration 60]
"""

from __future__ import annotations

import argparse

import numpy as np
from twist_loop import plant_and_models, run  # scripts/ on the path

from pcc_pin.control.ik import PINV_DAMPING_RATIO, TipIK
from pcc_pin.control.twist import twist_statics
from pcc_pin.model.arm import SoftArm


def _damped(M: np.ndarray, lam2: float) -> np.ndarray:
    """``M^T (M M^T + lam2 I)^-1``."""
    return np.linalg.solve(M @ M.T + lam2 * np.eye(M.shape[0]), M).T


def neutral_inverse(J: np.ndarray, S: np.ndarray, lam2: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``ddc_b = W a + W_s a_s + N z``: the tip's ``a`` first, ``S ddc_b = a_s`` in its null
    space, ``z`` in both (``J`` (3, 2n), ``S`` (n, 2n), ``lam2`` the tip's damping)::

        J^+ = J^T (J J^T + lam2 I)^-1,   N_1 = I - J^+ J,   M = S N_1,
        W_s = M^T (M M^T + lambda_s^2 I)^-1,   lambda_s = PINV_DAMPING_RATIO |S|_2,
        W = (I - W_s S) J^+,   N = N_1 - W_s M        (S = 0: TipIK's J^+, N_1)"""
    Jp = _damped(J, lam2)
    N = np.eye(J.shape[1]) - Jp @ J
    scale = float(np.linalg.norm(S, 2))
    if scale == 0.0:
        return Jp, np.zeros(S.T.shape), N
    M = S @ N
    Ws = _damped(M, (PINV_DAMPING_RATIO * scale) ** 2)
    return Jp - Ws @ (S @ Jp), Ws, N - Ws @ M


def twist_loads(arm: SoftArm, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(F - K_ss psi, S_sb, W_d)`` of the twisting theta_xy ``arm`` at ``c``: minus the
    moments twisting the segments [N m], their quasi-static and their dynamic (per bend
    acceleration) sensitivities (module docstring)."""
    lay = arm.layout
    b, s = lay.bend_index, lay.twist_index
    F, S = twist_statics(arm, c)
    B, A = arm.mass_matrix(c), arm.actuation_matrix(c)
    Wd = A[np.ix_(s, b)] @ np.linalg.solve(A[np.ix_(b, b)], B[np.ix_(b, b)]) - B[np.ix_(s, b)]
    return F - arm.torsional_stiffnesses * c[s], S[:, b], Wd


class EffectiveTipIK(TipIK):
    """:class:`TipIK` (theta_xy, twisting arm) stepping with another inverse (module
    docstring; ``inverse`` the class attribute)."""

    inverse = "effective"

    def _advance(self, dt, tip, p_d, dp_d, ddp_d, tip_velocity):  # noqa: ANN001, ANN202
        arm, lay = self._xy_arm, self.arm.layout
        b, s = lay.bend_index, lay.twist_index
        c, dc = self._c.copy(), self._dc.copy()
        J, bias = arm.tip_kinematics(c, dc)
        load, Sb, Wd = twist_loads(arm, c)
        Jb = J[:, b]
        if self.inverse == "effective":
            Jb = Jb - J[:, s] @ np.linalg.solve(twist_statics(arm, c)[1][:, s], Sb)
        v = Jb @ dc[b] if tip_velocity is None else tip_velocity
        a = ddp_d + self.kd * (dp_d - v) + self.kp * (p_d - tip) - bias
        task = {"effective": 0.0 * Sb, "static": Sb, "dynamic": Wd}[self.inverse]
        W, Ws, N = neutral_inverse(Jb, task, self.pinv_damping ** 2)
        a_s = -self.null_damping * (task @ dc[b])
        if self.inverse == "static":  # the load pulled to 0 with the rest posture's gain
            a_s = a_s - self.rest_stiffness * load
        z = -self.null_damping * dc[b] - self.rest_stiffness * (c[b] - self.c_rest[b])
        ddc = np.zeros(arm.nq)
        ddc[b] = W @ a + Ws @ a_s + N @ z
        dc = dc + dt * ddc
        c = c + dt * dc
        self._c, self._dc, self.ddc, self._q, self._dq = c, dc, ddc, c.copy(), dc.copy()
        return np.concatenate([c, dc, ddc, c, dc, ddc, c, dc])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inverse", choices=("effective", "static", "dynamic"),
                        default="effective")
    parser.add_argument("--stiffness", type=float, nargs="+", default=[20.0])
    parser.add_argument("--ik-gains", type=float, nargs=2, default=(50.0, 14.0))
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    ik = type("IK", (EffectiveTipIK,), {"inverse": args.inverse})
    print(f"inverse {args.inverse}, IK gains {args.ik_gains}\n")
    print("| twist stiffness | tip RMS [mm] | max [mm] | peak moment [N m] | max twist [deg] |")
    print("|---|---|---|---|---|")
    for kt in args.stiffness:
        plant, _, arm = plant_and_models(kt, "theta_xy")
        cells, worst = run(plant, arm, args.duration, ik_gains=tuple(args.ik_gains),
                           ik_class=ik)
        print(f"| {kt:g} | {cells} | {worst:.1f} |", flush=True)


if __name__ == "__main__":
    main()
