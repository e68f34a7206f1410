"""Which loop makes the twisting ``DiscretizedArm`` diverge: the whole sampled loop (plant,
estimator, tip IK, ``TwistController``) linearised at a posture, its unstable modes, and the
same with one part of the loop changed at a time (issue 21's diagnosis).

The loop is run to ``--at`` seconds toward a fixed tip target (the lemniscate's start, reached
over the pipeline's 5 s blend), the target is then frozen where it is, and the one-tick map
``z_k -> z_{k+1}`` of the loop's whole state ``z`` (the plant's joint angles and rates, the
estimator's memory, the IK's ``c_d, cd_d``, the integral action's estimate) is linearised by
central differences. This is a study of a black box (the link chain, the swing-twist estimator
and the IK in series; the package's own derivatives are analytic and cover the model only), so
it reaches into the objects' state. Printed per variant: the three largest eigenvalues
``lambda`` of the map, ``s = ln(lambda) / T`` [1/s], and the mode's weight on each segment's
twist and bending joints (the sums of ``|v|`` over the plant's joints, normalised).

Variants (``--variants``): ``base``; ``noik`` (the IK's tip gains 0: ``c_d`` no longer follows
the measured tip); ``ik:KP,KD`` (other IK gains); ``nomat`` (the bend rate as measured, not
:func:`~pcc_pin.control.twist.material_bend_rate`); ``kd0`` ((17)'s ``K_D`` 0);
``novel`` (the IK's velocity term from the model, not the measured tip velocity); ``noint``
(the integral action off, with ``--feedback modal``). ``--lemniscate``: run along the
lemniscate up to ``--at``, then freeze the target (a moving state: the map at that state).

    PYTHONPATH=$PWD python scripts/twist_linearise.py [--stiffness 10] [--at 4]
        [--feedback paper] [--variants base noik ik:25,10 nomat kd0 novel]

Measured (twist stiffness 10, (17) alone, at 4 s: bends up to 1.25 rad, twists -0.2 / -3.3 /
-5.5 / -1.1 deg; the loop diverges at 4.98 s on this target, at 6.8 s on the lemniscate):
``base`` s = +9.1 +- 11.0j (twists of segments 2 and 3) and +0.14; ``noik`` +0.05 +- 0.23j
(the IK's drift alone); ``ik:25,10`` +0.61 +- 8.3j; ``nomat`` +10.3; ``kd0`` +10.5;
``novel`` +14.9. So the loop that the passive twist destabilises is the IK's tip feedback,
not (17)'s damping or its feed-forward, nor the material bend rate. ``--plant pcc`` (the
twisting model as the plant, so no model error): the same, ``base`` +11.1 +- 16.5j,
``noik`` +0.06 +- 0.2j; at stiffness 5 (at 3 s) +12.8 +- 16.3j and +0.31 +- 0.4j: the
instability is the model's own loop, which an analytic check of (17), the passive twist and
the IK together would see. Along the lemniscate at 6.3 s (``--lemniscate --at 6.3 --feedback
modal``, bends 1.85 / 0.56 / 1.97 / 1.07 rad): ``base`` +7.88 +- 15.8j (twists of segments 1
and 3), ``noik`` +2.51 +- 4.6j, ``nomat`` +310, ``kd0`` +17.5; on the model there (``--plant
pcc --no-material``) +2.40 (real) and ``noik`` +0.20 +- 0.2j: at the figure eight's bent
postures the chain's loop oscillates without the IK's tip feedback too, and the model's does
not (README, "Arms that twist", "On the link chain itself").
"""

from __future__ import annotations

import argparse

import numpy as np
from twist_effective_ik import EffectiveTipIK  # scripts/ on the path
from twist_loop import plant_and_models
from twist_lqr import LqrTwist, nominal_twisting

from pcc_pin.control.ik import TipIK
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.control.twist import TwistController
from pcc_pin.sim import PCCPlant

PERIOD = 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stiffness", type=float, default=10.0)
    parser.add_argument("--at", type=float, default=4.0, help="linearise after this [s]")
    parser.add_argument("--feedback", choices=("modal", "paper", "lqr"), default="paper",
                        help="TwistController's law, or scripts/twist_lqr.py's LQR")
    parser.add_argument("--variants", nargs="+", default=["base", "noik", "ik:25,10"])
    parser.add_argument("--lemniscate", action="store_true",
                        help="run along the lemniscate up to --at (default: a fixed target)")
    parser.add_argument("--plant", choices=("links", "pcc"), default="links",
                        help="DiscretizedArm, or a PCCPlant of the twisting model itself")
    parser.add_argument("--ik", choices=("tip", "effective", "static", "dynamic"),
                        default="tip", help="TipIK, or scripts/twist_effective_ik.py's")
    parser.add_argument("--nominal", action="store_true",
                        help="with --plant pcc: the preset arm with the twist, not identified")
    parser.add_argument("--posture", type=float, default=None,
                        help="--feedback lqr: Bryson's scale of the bends' error [rad]")
    parser.add_argument("--no-material", action="store_true",
                        help="TwistController(material_twist=False): the model's own "
                        "kinematics (for --plant pcc)")
    args = parser.parse_args()
    if args.nominal:
        links, arm = None, nominal_twisting(args.stiffness)
    else:
        links, _, arm = plant_and_models(args.stiffness, "theta_xy")
    plant = links if args.plant == "links" else PCCPlant(arm)
    lay = arm.layout
    pcc = args.plant == "pcc"
    nv = arm.nq if pcc else links.nv
    p0 = lemniscate(0.0)[0]
    fixed = lambda t: (p0, np.zeros(3), np.zeros(3))  # noqa: E731
    pipe = ControlPipeline(arm, lemniscate if args.lemniscate else fixed,
                           controller=LqrTwist(arm, PERIOD, posture=args.posture)
                           if args.feedback == "lqr"
                           else TwistController(arm, feedback=args.feedback,
                                                material_twist=not args.no_material),
                           ik=TipIK(arm) if args.ik == "tip" else type(
                               "IK", (EffectiveTipIK,), {"inverse": args.ik})(arm))
    est, ik, ctl = pipe.estimator, pipe.ik, pipe.controller
    plant.reset()

    def tick(t: float) -> None:
        tau = pipe.tick(t, plant.frames()).tau_a
        plant.apply(tau if pcc else lay.bending(tau))
        plant.step(PERIOD)

    n = int(round(args.at / PERIOD))
    for k in range(n):
        tick(k * PERIOD)
    t = n * PERIOD
    frozen = pipe._target(t - pipe._t0)[0].copy()
    ctl.frozen = True  # the LQR's gain: the one at the posture
    pipe._target = lambda s: (frozen, np.zeros(3), np.zeros(3))
    integ = ctl.integral.state if ctl.integral is not None else np.zeros(2)
    # [d | c_d | started | r]: every entry but the started flag (r, the rate's envelope,
    # holds the integral by a max: the map is only piecewise smooth there)
    m = (integ.size - 2) // 2
    keep = np.r_[0:2 * m, 2 * m + 1] if m else np.zeros(0, int)
    parts = [nv, nv, arm.nq, est._X.size, arm.nq, arm.nq, keep.size]
    cut = np.cumsum([0] + parts)

    def get() -> np.ndarray:
        q, v = (plant.q, plant.v) if pcc else plant.state()
        return np.concatenate([q, v, est.q, est._X, ik._c, ik._dc, integ[keep]])

    def step(z: np.ndarray) -> np.ndarray:
        zz = [z[cut[i]:cut[i + 1]].copy() for i in range(len(parts))]
        plant.set_state(zz[0], zz[1])
        est.q, est._X, est.t = zz[2], zz[3], t - PERIOD
        ik._c, ik._dc, ik._q, ik._dq = zz[4], zz[5], zz[4].copy(), zz[5].copy()
        integ[keep] = zz[6]  # the integral action's d, last c_d and r (in place: the kernel's)
        pipe._t_prev = t - PERIOD
        tick(t)
        return get()

    z0 = get()
    print(f"{args.ik} IK, {args.plant} plant, twist stiffness {args.stiffness:g}, feedback "
          f"{args.feedback!r}, at {t:g} s: bends "
          f"{np.round(np.hypot(*lay.pairs(est.c).T), 2).tolist()} rad, twists "
          f"{np.round(np.degrees(lay.twists(est.c)), 1).tolist()} deg\n")
    print("| variant | s [1/s] (3 largest lambda) | twist weights of the first |")
    print("|---|---|---|")
    saved = (ik.kp, ik.kd, ctl.material_twist, ctl.kd, pipe.measured_tip_velocity)
    for name in args.variants:
        if name == "noik":
            ik.kp = ik.kd = 0.0
        elif name.startswith("ik:"):
            ik.kp, ik.kd = (float(x) for x in name[3:].split(","))
        elif name == "nomat":
            ctl.material_twist = False
        elif name == "kd0":
            ctl.kd = np.zeros(2 * arm.n_segments)
        elif name == "novel":
            pipe.measured_tip_velocity = False
        elif name == "noint" and ctl._modal is not None:
            ctl._modal[1][2] = 0.0  # the compiled step's "integral on" flag
        J = np.empty((z0.size, z0.size))
        for j in range(z0.size):
            h = 1e-6 * (0.1 if cut[1] <= j < cut[2] else 1.0)
            e = np.zeros(z0.size)
            e[j] = h
            J[:, j] = (step(z0 + e) - step(z0 - e)) / (2 * h)
        w, V = np.linalg.eig(J)
        order = np.argsort(-np.abs(w))[:3]
        s = [np.log(w[i]) / PERIOD for i in order]
        v = np.abs(V[:nv, order[0]])
        weights = ([v[lay.twist_index], np.hypot(*lay.pairs(v).T)] if pcc else
                   [v[links.z_joints].sum(axis=1), v[links.x_joints].sum(axis=1)
                    + v[links.y_joints].sum(axis=1)])
        top = max(x.max() for x in weights)
        print(f"| {name} | " + ", ".join(f"{x.real:+.2f}{x.imag:+.1f}j" for x in s)
              + f" | twist {np.round(weights[0] / top, 2).tolist()}, bend "
              f"{np.round(weights[1] / top, 2).tolist()} |", flush=True)
        ik.kp, ik.kd, ctl.material_twist, pipe.measured_tip_velocity = saved[0], saved[1], \
            saved[2], saved[4]
        ctl.kd = saved[3]
        if ctl._modal is not None:
            ctl._modal[1][2] = float(ctl.integral is not None)


if __name__ == "__main__":
    main()
