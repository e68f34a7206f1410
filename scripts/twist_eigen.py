"""The tip IK's loop gains around the passive twist, in closed form, at the postures the IK
takes along the lemniscate (issue 21): per twist stiffness and per inverse ``W`` the IK may
use, the eigenvalues of

- ``J_eff W`` (quasi-static: the bend command held until the twist settles; ``J_eff = J_b +
  J_s dpsi_eq/dc_b``, ``dpsi_eq/dc_b = -S_ss^-1 S_sb`` from ``control.twist.twist_statics``):
  the tip's settled response to the IK's correction, ``I`` when the IK's model is right;
  a negative one reverses the correction;
- ``J_s bt^-1 W_d W`` [s] (the twist's damping regime, the segments' twists being overdamped:
  a bend acceleration ``ddc`` loads the twist by ``W_d ddc``, ``W_d = A_sb A_bb^-1 B_bb -
  B_sb`` through the computed-torque moments and the inertial coupling, and the twist's rate
  ``bt^-1 W_d ddc`` moves the tip at once): times the IK's ``kd``, the part of the IK's own
  velocity feedback that returns through the twist within a period; ``|kd lambda| >~ 1`` is
  where the loop measured unstable.

Inverses: ``tip`` (``TipIK``, ``J_b^+``), ``effective`` (``J_eff^+``), ``static`` (bends that
do not change the twist's quasi-static load, ``S_sb W = 0``; ``twist_effective_ik.py``'s
``neutral_inverse``), ``dynamic`` (bends
whose accelerations do not load it, ``W_d W = 0``). Postures: the IK (``TipIK``'s step on the
model, the twist at its equilibrium each 10 ms) along the lemniscate's first ``--duration`` s
after the pipeline's 5 s blend from straight; printed at every ``--every`` s.

    PYTHONPATH=$PWD python scripts/twist_eigen.py [--stiffness 30 20 10 5] [--every 2.5]
"""

from __future__ import annotations

import argparse

import numpy as np
from twist_effective_ik import neutral_inverse, twist_loads  # scripts/ on the path
from twist_loop import plant_and_models

from pcc_pin.control.ik import PINV_DAMPING_RATIO, TipIK
from pcc_pin.control.trajectories import blend, lemniscate
from pcc_pin.control.twist import twist_statics
from pcc_pin.model.arm import SoftArm


def settle(arm: SoftArm, c: np.ndarray, iterations: int = 20) -> np.ndarray:
    """``c`` with the twist at its equilibrium under the holding moments (Newton on
    ``twist_statics``' ``F`` with its ``S_ss``)."""
    s = arm.layout.twist_index
    c = c.copy()
    for _ in range(iterations):
        F, S = twist_statics(arm, c)
        if np.abs(F).max() < 1e-12:
            break
        c[s] -= np.linalg.solve(S[:, s], F)
    return c


def gains(arm: SoftArm, c: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per inverse, the eigenvalues of ``J_eff W`` and ``J_s bt^-1 W_d W`` at ``c``."""
    lay = arm.layout
    b, s = lay.bend_index, lay.twist_index
    S = twist_statics(arm, c)[1]
    _, Sb, Wd = twist_loads(arm, c)
    J = arm.tip_jacobian(c)
    Jb, Js = J[:, b], J[:, s]
    Jeff = Jb - Js @ np.linalg.solve(S[:, s], Sb)
    lam2 = (PINV_DAMPING_RATIO * float(arm.lengths.sum())) ** 2
    inverses = {"tip": neutral_inverse(Jb, 0.0 * Sb, lam2)[0],
                "effective": neutral_inverse(Jeff, 0.0 * Sb, lam2)[0],
                "static": neutral_inverse(Jb, Sb, lam2)[0],
                "dynamic": neutral_inverse(Jb, Wd, lam2)[0]}
    fast = Js @ (Wd / arm.torsional_dampings[:, None])
    return {k: (np.linalg.eigvals(Jeff @ W), np.linalg.eigvals(fast @ W))
            for k, W in inverses.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stiffness", type=float, nargs="+", default=[30.0, 20.0, 10.0, 5.0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--every", type=float, default=2.5)
    args = parser.parse_args()
    print("| twist stiffness | t [s] | bends [rad] | psi_eq [deg] | W | eig J_eff W (min) | "
          "eig J_s bt^-1 W_d W [s] (max abs) |")
    print("|---|---|---|---|---|---|---|")
    period, blend_time = 1e-3, 5.0
    for kt in args.stiffness:
        arm = plant_and_models(kt, "theta_xy")[2]
        ik = TipIK(arm)
        c = np.zeros(arm.nq)
        ik.reset(c)
        target = blend(lemniscate, arm.tip(c), blend_time)
        n, every = int(round((blend_time + args.duration) / period)), int(round(args.every /
                                                                                  period))
        for k in range(1, n + 1):
            t = k * period
            c_d = ik.c.copy()
            if k % 10 == 1:
                c = settle(arm, c_d)
            c[arm.layout.bend_index] = c_d[arm.layout.bend_index]
            ik.follow_twist(c, np.zeros(arm.nq))
            ik.step(period, arm.tip(c), *target(t))
            if k % every == 0 and t >= blend_time:
                c = settle(arm, ik.c)
                bends = np.hypot(*arm.layout.pairs(c).T)
                psi = np.degrees(arm.layout.twists(c))
                for name, (slow, fast) in gains(arm, c).items():
                    print(f"| {kt:g} | {t - blend_time:g} | {np.round(bends, 2).tolist()} | "
                          f"{np.round(psi, 1).tolist()} | {name} | {slow.real.min():+.2f} | "
                          f"{fast[np.abs(fast).argmax()].real:+.3f} |", flush=True)


if __name__ == "__main__":
    main()
