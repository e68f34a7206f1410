"""Why the twisting ``DiscretizedArm`` loop diverges at low torsional stiffness, on the link
chain itself (issue 21's fifth round): is the plant unstable under held moments, does the
twisting PCC model predict the chain's twist, does the estimate's twist bias matter, does the
loop fail on the model itself. A study of black boxes (the chain is linearised by central
differences); the package's own derivatives are analytic and cover the model only.

Sections (``--section``):

``held``: the default loop (``TipIK``, ``TwistController``, lemniscate, 1 kHz) for ``--at``
seconds, then the last moments held for ``--hold`` seconds: the chain's twist (the sum of each
segment's twist joints) and the estimator's psi, the largest joint rate.

``statics``: under the moments ``TAU`` (those the default loop, then the stiff rule, applied at
4 s at 10 N m/rad, rounded), the chain's equilibrium (Newton on ``tau_m(q) - K q - g(q)``,
central differences) and the model's (Newton on ``K c + G(c) - A(c) tau``, analytic), reached
by a homotopy in the moments; the static gains ``dpsi/dtau`` (the estimate's, the chain's true
twist, the model's) and ``dtip/dtau``; then both linearised open loops at that equilibrium (the
chain's ``[[0, I], [M^-1 dr/dq, -M^-1 D]]``, the model's with ``B``,
``K + dG/dc - d(A tau)/dc``, ``D``): their least damped modes. ``--stiffness none``: the chain
without twist joints and the bending model.

``loop``: the default loop on the lemniscate for ``--duration`` seconds with one thing
changed (``--variant``): ``default``; ``true`` (the controller and the IK take the chain's
true twist and its rate, not the estimate's); ``model`` (the plant is the twisting model
itself, ``PCCPlant``, so no model error: ``material_twist=False``). Tip RMS over [10, end] s.

    PYTHONPATH=$PWD python scripts/twist_diagnose.py --section statics --stiffness 5 10 none
    PYTHONPATH=$PWD python scripts/twist_diagnose.py --section held --stiffness 5 --at 3.5
    PYTHONPATH=$PWD python scripts/twist_diagnose.py --section loop --variant model

Measured (theta_xy; machine loaded by other sessions; the stiff rule, the default before the
compliant one; README, "Arms that twist", has the rest): held moments settle at 10 and 5 N
m/rad (joint rates 0.066 -> 0.0017 rad/s over 5 s at 10, twists 31.2 / 14.2 deg; 56.8 / 20.5
deg at 5): the plant is not unstable open loop. Its least damped open-loop mode (a pendulum
swing with twist, 4.4-4.9 rad/s) has ``Re s`` -1.23 / -1.12 / -0.94 / -0.66 / -0.35 /s on the
chain without twist / at 30 / 20 / 10 / 5 N m/rad, -1.56 / -1.55 / -1.38 / -1.14 / -0.98 on the
model (1.3x too damped without twist, 2.8x at 5). Static gains, model against chain, at 10: tip
9.6 %, the chain's true twist 8.7 %, its estimate 19 % (the estimate 3.4 deg below the true
twist of segment 3). ``loop``, 10 N m/rad: ``true`` diverges at 6.42 s (the estimate: 6.87 s);
``model`` is bounded, 24.9 mm RMS.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin
from twist_loop import plant_and_models  # scripts/ on the path

from pcc_pin.control.estimation import estimate_configuration
from pcc_pin.control.ik import TipIK
from pcc_pin.control.pipeline import ControlPipeline, blend
from pcc_pin.control.trajectories import lemniscate
from pcc_pin.control.twist import TwistController
from pcc_pin.errors import DivergenceError
from pcc_pin.identification import identify_from_steps
from pcc_pin.model.arm import SoftArm
from pcc_pin.model.presets import load_arm
from pcc_pin.sim import DiscretizedArm, PCCPlant

PERIOD = 1e-3
#: The moments [N m] the default loop (then the stiff rule) applied at 4 s at 10 N m/rad
#: (theta_xy), rounded.
TAU = np.array([-4.718, -0.633, -0.751, -1.294, 1.18, -2.484, 0.7, -1.236])


def models(stiffness: float | None) -> tuple[DiscretizedArm, SoftArm]:
    """The chain and the controller's model (with the twist, or without: ``None``)."""
    if stiffness is not None:
        links, _, arm = plant_and_models(stiffness, "theta_xy")
        return links, arm
    links = DiscretizedArm()
    nominal = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    arm = identify_from_steps(links, nominal, gain=1.0).arm
    links.reset()
    return links, arm


def _jacobian(f, x: np.ndarray, h: float = 1e-7) -> np.ndarray:  # noqa: ANN001
    """Central differences of ``f`` at ``x``."""
    J = np.empty((x.size, x.size))
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = h
        J[:, j] = (f(x + e) - f(x - e)) / (2 * h)
    return J


def chain_residual(links: DiscretizedArm, tau: np.ndarray):  # noqa: ANN201
    """``q -> tau_m(q) - K q - g(q)``, the chain's static residual under ``tau``."""
    data = links.model.createData()

    def r(q: np.ndarray) -> np.ndarray:
        links.set_state(q, np.zeros(links.nv))
        g = pin.computeGeneralizedGravity(links.model, data, q)
        return links.moment_torques(tau) - links.joint_stiffness * q - g
    return r


def chain_rest(links: DiscretizedArm, tau: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The chain's equilibrium under ``tau`` by Newton from ``q``."""
    r = chain_residual(links, tau)
    for _ in range(30):
        f = r(q)
        if np.abs(f).max() < 1e-11:
            break
        q = q - np.linalg.solve(_jacobian(r, q), f)
    links.set_state(q, np.zeros(links.nv))
    return q


def model_stiffness(arm: SoftArm, c: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``K + dG/dc - d(A tau)/dc`` at rest (analytic)."""
    z = np.zeros(arm.nq)
    return (arm.stiffness_matrix() + np.array(arm.inverse_dynamics_derivatives(c, z, z)[0])
            - arm.actuation_derivative(c, tau))


def model_rest(arm: SoftArm, tau: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The model's equilibrium under the bending moments ``tau`` by Newton from ``c``."""
    t = arm.layout.join(tau) if arm.twist else tau
    for _ in range(50):
        f = arm.stiffness_matrix() @ c + arm.gravity(c) - arm.actuation_matrix(c) @ t
        if np.abs(f).max() < 1e-12:
            break
        c = c - np.linalg.solve(model_stiffness(arm, c, t), f)
    return c


def reading(links: DiscretizedArm, arm: SoftArm, q: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(the estimate's c, tip, the true twists)`` of the chain at ``q``."""
    links.set_state(q, np.zeros(links.nv))
    F = links.frames()
    c = estimate_configuration(F, "theta_xy", twist=arm.twist)
    true = q[links.z_joints].sum(axis=1) if arm.twist else np.zeros(arm.n_segments)
    return c, np.asarray(F[-1])[:3, 3].copy(), true


def _modes(A: np.ndarray, count: int = 4) -> str:
    w = np.linalg.eigvals(A)
    w = w[np.argsort(-w.real)][:count]
    return ", ".join(f"{x.real:+.3f}{x.imag:+.2f}j" for x in w)


def statics(stiffness: float | None) -> None:
    """The ``statics`` section at one stiffness."""
    links, arm = models(stiffness)
    lay = arm.layout
    q, c = np.zeros(links.nv), np.zeros(arm.nq)
    for s in np.linspace(0.1, 1.0, 10):
        q, c = chain_rest(links, s * TAU, q), model_rest(arm, s * TAU, c)
    cc, tip_c, true = reading(links, arm, q)
    print(f"\n### twist stiffness {stiffness}\n")
    print(f"- tip: chain {np.round(1e3 * tip_c, 1)} mm, model {np.round(1e3 * arm.tip(c), 1)} "
          f"mm ({1e3 * np.linalg.norm(tip_c - arm.tip(c)):.1f} mm apart)")
    if arm.twist:
        print(f"- twist [deg]: chain {np.round(np.degrees(true), 2)}, its estimate "
              f"{np.round(np.degrees(lay.twists(cc)), 2)}, model "
              f"{np.round(np.degrees(lay.twists(c)), 2)}")
        gains = {k: np.empty((7, TAU.size)) for k in ("chain", "true", "model")}
        for j in range(TAU.size):
            e = np.zeros(TAU.size)
            e[j] = 0.05
            out = []
            for sign in (1.0, -1.0):
                c2, tip2, true2 = reading(links, arm, chain_rest(links, TAU + sign * e, q))
                cm = model_rest(arm, TAU + sign * e, c)
                out.append((np.r_[lay.twists(c2), tip2], np.r_[true2, tip2],
                            np.r_[lay.twists(cm), arm.tip(cm)]))
            for k, (p, m) in zip(gains, zip(*out)):
                gains[k][:, j] = (p - m) / 0.1
        g, t, m = gains["chain"], gains["true"], gains["model"]
        rel = lambda a, b: np.linalg.norm(a - b) / np.linalg.norm(a)  # noqa: E731
        print(f"- static gains, model against chain: tip {rel(g[4:], m[4:]):.1%}, twist "
              f"(estimate) {rel(g[:4], m[:4]):.1%}, twist (true) {rel(t[:4], m[:4]):.1%}")
        with np.printoptions(precision=3, suppress=True, linewidth=150):
            print(f"- dpsi/dtau [rad/(N m)], estimate:\n{g[:4]}\n  model:\n{m[:4]}")
    r = chain_residual(links, TAU)
    n = q.size
    M = pin.crba(links.model, links.model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    Ac = np.block([[np.zeros((n, n)), np.eye(n)],
                   [np.linalg.solve(M, _jacobian(r, q)),
                    -np.linalg.solve(M, np.diag(links.joint_damping))]])
    t = lay.join(TAU) if arm.twist else TAU
    B, m = arm.mass_matrix(c), arm.nq
    Am = np.block([[np.zeros((m, m)), np.eye(m)],
                   [-np.linalg.solve(B, model_stiffness(arm, c, t)),
                    -np.linalg.solve(B, arm.damping_matrix(c))]])
    print(f"- open loop under TAU, least damped s [1/s]: chain {_modes(Ac)}; model "
          f"{_modes(Am)}")


def held(stiffness: float, at: float, hold: float) -> None:
    """The ``held`` section."""
    links, arm = models(stiffness)
    lay = arm.layout
    pipe = ControlPipeline(arm, lemniscate, controller=TwistController(arm), ik=TipIK(arm))
    links.reset()
    for k in range(int(round(at / PERIOD))):
        tau = lay.bending(pipe.tick(k * PERIOD, links.frames()).tau_a)
        links.apply(tau)
        links.step(PERIOD)
    print(f"twist stiffness {stiffness:g}, moments held from {at:g} s: {np.round(tau, 3)}\n")
    print("| held for [s] | twist, chain [deg] | largest joint rate [rad/s] |\n|---|---|---|")
    for k in range(int(round(hold / PERIOD)) + 1):
        if k % 500 == 0:
            q, v = links.state()
            print(f"| {k * PERIOD:.1f} | {np.round(np.degrees(q[links.z_joints].sum(1)), 2)} "
                  f"| {np.abs(v).max():.3g} |", flush=True)
        links.step(PERIOD)


def loop(stiffness: float, duration: float, variant: str) -> str:
    """The ``loop`` section: ``"RMS | max"`` [mm] or where it diverged."""
    links, arm = models(stiffness)
    lay, s = arm.layout, arm.layout.twist_index
    plant = PCCPlant(arm) if variant == "model" else links
    ctl = TwistController(arm, material_twist=variant != "model")
    pipe = ControlPipeline(arm, lemniscate, controller=ctl, ik=TipIK(arm))
    est_, ik = pipe.estimator, pipe.ik
    plant.reset()
    errors = []
    for k in range(int(round(duration / PERIOD))):
        t = k * PERIOD
        est = est_.estimate(t, plant.frames())
        if k == 0:
            ik.reset(est.q)
            ctl.reset()
            target = blend(lemniscate, est.tip, pipe.blend_time)
        if variant == "true":  # the chain's own twist instead of the estimate's
            q, v = links.state()
            c, dc = est.c.copy(), est.dc.copy()
            c[s], dc[s] = q[links.z_joints].sum(axis=1), v[links.z_joints].sum(axis=1)
            est = est._replace(c=c, dc=dc)
        x, dx, ddx = target(t)
        ik.follow_twist(est.c, est.dc)
        step = ik.hold() if k == 0 else ik.step(PERIOD, est.tip, x, dx, ddx,
                                                est.tip_velocity)
        tau = ctl.torque_curvature(est.c, est.dc, step.c, step.dc, step.ddc)
        errors.append(float(np.linalg.norm(est.tip - x)))
        try:
            plant.apply(tau if variant == "model" else lay.bending(tau))
            plant.step(PERIOD)
        except DivergenceError:
            return f"diverged at {t:.2f} s"
        if errors[-1] > 0.5:
            return f"diverged at {t:.2f} s (tip error {errors[-1]:.2f} m)"
    e = np.array(errors[int(min(10.0, duration / 2) / PERIOD):])
    return f"{1e3 * np.sqrt(np.mean(e ** 2)):.3f} mm | {1e3 * e.max():.2f} mm"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--section", choices=("statics", "held", "loop"), default="statics")
    parser.add_argument("--stiffness", nargs="+", default=["10"],
                        help="twist stiffnesses [N m/rad] ('none': no twist joints, statics)")
    parser.add_argument("--at", type=float, default=4.0, help="held: hold from [s]")
    parser.add_argument("--hold", type=float, default=5.0, help="held: for [s]")
    parser.add_argument("--duration", type=float, default=20.0, help="loop [s]")
    parser.add_argument("--variant", choices=("default", "true", "model"), default="default")
    args = parser.parse_args()
    for value in args.stiffness:
        stiffness = None if value == "none" else float(value)
        start = time.process_time()
        if args.section == "statics":
            statics(stiffness)
        elif args.section == "held":
            held(float(value), args.at, args.hold)
        else:
            print(f"| {value} | {args.variant} | {loop(float(value), args.duration, args.variant)}"
                  f" | {time.process_time() - start:.0f} s CPU |", flush=True)


if __name__ == "__main__":
    main()
