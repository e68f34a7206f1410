"""A prototype, not in the package: the tip IK on a twisting arm with the tip Jacobian the bends
actually have once the passive twist has settled (issue 21's lead for the next step).

The twist the hold moments load, ``psi_eq(c)`` (the psi rows of the statics under (17)'s hold
moment ``A_bb tau = G_b + K_bb c_b``), moves the tip too, so a bend command moves the tip
through ``J_eff = J_b + J_psi Psi``, ``Psi = d psi_eq / dc_b = -S_psi,psi^-1 S_psi,b``::

    S = (K + dG/dc - d(A tau)/dc)[psi rows] - M ((dG/dc - d(A tau)/dc)[b rows] + [K_bb 0]),
    M = A_psi,b A_bb^-1

(analytic: ``inverse_dynamics_derivatives``, ``actuation_derivative``). The IK
(:class:`~pcc_pin.control.ik.TipIK`'s step (21), its damped pseudo-inverse and null space,
written here in numpy with ``J_eff`` for ``J_b``; no curvature clamp: the lemniscate stays
below it) then sees the tip's quasi-static response to its own bends; ``TipIK`` assumes
``J_b``, and on ``DiscretizedArm(twist_stiffness=10)`` at the lemniscate's bends the product
``J_eff J_b^+`` has an eigenvalue of 0.36 (-0.16 at 5). Measured (the default controller,
60 s, tip RMS over [10, 60] s, machine loaded), IK gains ``50, 14``: ``twist_stiffness`` 30
0.633 mm, 20 0.807 mm (``TipIK``: 1.55 mm at the same gains, 2.18 mm at its default 100,
20), 10 and 5 still diverge (6.82 s, 4.67 s); gains ``25, 10`` at 20: 1.54 mm. It costs a
Python step per tick (about 4x the loop's time).

    PYTHONPATH=$PWD python scripts/twist_effective_ik.py [--stiffness 20] [--ik-gains 50 14]
"""

from __future__ import annotations

import argparse

import numpy as np
from twist_loop import plant_and_models, run  # scripts/ on the path

from pcc_pin.control.ik import TipIK
from pcc_pin.model.arm import SoftArm


def twist_response(arm: SoftArm, c: np.ndarray) -> np.ndarray:
    """``Psi = d psi_eq / dc_b`` (n, 2n) of the twisting theta_xy ``arm`` at ``c`` (docstring)."""
    lay = arm.layout
    b, s = lay.bend_index, lay.twist_index
    A, K, G = arm.actuation_matrix(c), arm.stiffness_matrix(), arm.gravity(c)
    Abb = A[np.ix_(b, b)]
    tau = lay.join(np.linalg.solve(Abb, G[b] + K[np.ix_(b, b)] @ c[b]))
    zero = np.zeros(arm.nq)
    dG = np.array(arm.inverse_dynamics_derivatives(c, zero, zero)[0])
    dS = dG - np.array(arm.actuation_derivative(c, tau))
    hold = dS[b].copy()
    hold[:, b] += K[np.ix_(b, b)]
    S = (K + dS)[s] - A[np.ix_(s, b)] @ np.linalg.solve(Abb, hold)
    return -np.linalg.solve(S[:, s], S[:, b])


class EffectiveTipIK(TipIK):
    """:class:`TipIK` (theta_xy, twisting arm) stepping with ``J_eff`` (module docstring)."""

    def _advance(self, dt, tip, p_d, dp_d, ddp_d, tip_velocity):  # noqa: ANN001, ANN202
        arm, lay = self._xy_arm, self.arm.layout
        b, s = lay.bend_index, lay.twist_index
        c, dc = self._c.copy(), self._dc.copy()
        J, bias = arm.tip_kinematics(c, dc)
        Jb = J[:, b] + J[:, s] @ twist_response(arm, c)
        v = Jb @ dc[b] if tip_velocity is None else tip_velocity
        a = ddp_d + self.kd * (dp_d - v) + self.kp * (p_d - tip) - bias
        inv = np.linalg.inv(Jb @ Jb.T + self.pinv_damping ** 2 * np.eye(3))
        z = -self.null_damping * dc[b] - self.rest_stiffness * (c[b] - self.c_rest[b])
        ddc = np.zeros(arm.nq)
        ddc[b] = Jb.T @ (inv @ (a - Jb @ z)) + z
        dc = dc + dt * ddc
        c = c + dt * dc
        self._c, self._dc, self.ddc, self._q, self._dq = c, dc, ddc, c.copy(), dc.copy()
        return np.concatenate([c, dc, ddc, c, dc, ddc, c, dc])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stiffness", type=float, nargs="+", default=[20.0])
    parser.add_argument("--ik-gains", type=float, nargs=2, default=(50.0, 14.0))
    parser.add_argument("--duration", type=float, default=60.0)
    args = parser.parse_args()
    import twist_loop

    twist_loop.TipIK = EffectiveTipIK  # run() builds its IK from this name
    print("| twist stiffness | tip RMS [mm] | max [mm] | peak moment [N m] | max twist [deg] |")
    print("|---|---|---|---|---|")
    for kt in args.stiffness:
        plant, _, arm = plant_and_models(kt, "theta_xy")
        cells, worst = run(plant, arm, args.duration, ik_gains=tuple(args.ik_gains))
        print(f"| {kt:g} | {cells} | {worst:.1f} |", flush=True)


if __name__ == "__main__":
    main()
