"""Does ``PCCPlant``'s W (the inertial derivatives at ``qdd = 0``) cost it its steps under
jumping moments? RA34PW2 in numpy (the tableau of ``kernels.plant``, Hairer and Wanner's
transformed form as the kernels take it, the plant's error norm and step control), with

- ``W0``: the step matrix as the package builds it (``dID/dq``, ``dID/dqd`` at ``qdd = 0``;
  checked against the compiled ``ArmState.step`` here), and
- ``exact``: the exact Jacobian of ``y' = (v, a(q, v))`` at the step's start: the inertial
  derivatives at the actual acceleration ``a0`` (``ArmState.inverse_dynamics_derivatives(a0)``;
  checked against ``forward_dynamics_derivatives``), the rest the same;
- ``lagged``: ``dID/dq`` at the acceleration of the last accepted step's last stage point
  (``Y_4``, at its end), the exact ``a0`` at a period's first attempt (the moments jump
  there): what a compiled step could take at the cost of one more forward dynamics per
  period (a W-method keeps its order for any W).

Runs the paper arm (``katzschmann2019``) and random 3-segment arms (the studies' ranges) in
``theta_xy`` from straight at rest under random moments ``s * U(-bound, bound)`` (the
environments' ``moment_bound``, ``s`` = 0.3 as their benches, and 1) held 10 ms each, under
the plant's error control (steps per 10 ms period, rejections) and with fixed 1 ms steps (the
largest tip deviation at the periods' ends from a reference: the compiled plant under error
control with steps of at most 20 us; blow-ups). Also the diagnosis at the steps' starts: the
largest ``|a0|`` and ``|d(B a0)/dq| / |dR/dq|`` (2-norms) of the steps under error control.
Usage: ``python scripts/plant_exact_jacobian.py [--periods 100] [--arms 10] [--plot
step_sizes.png]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from pcc_pin import load_arm
from pcc_pin.envs import moment_bound
from pcc_pin.errors import DivergenceError
from pcc_pin.model.kernels import plant as kp
from pcc_pin.sim import pcc_plant
from pcc_pin.sim.pcc_plant import AdaptiveSteps, PCCPlant
from pcc_pin.studies.grids import ArmRanges, random_arm

PERIOD = 0.01


class NumpyPlant(AdaptiveSteps):
    """RA34PW2 in numpy under ``AdaptiveSteps``' control (the plant's), with ``jacobian``
    ``"W0"`` (the package's) or ``"exact"``."""

    error_order = 3

    def __init__(self, arm, jacobian: str, max_step: float = 1e-3, fixed_step: bool = False
                 ) -> None:
        self.arm, self.jacobian = arm.with_coordinates("theta_xy"), jacobian
        self.max_step, self.fixed_step = max_step, fixed_step
        m = self.arm.nq
        self.q, self.v, self.tau_a = np.zeros(m), np.zeros(m), np.zeros(m)
        k = np.diag(self.arm.evaluate(self.q, self.v).K)
        self.kmin = float(k[k > 0].min())
        self.diag: list[tuple[float, float]] = []
        self._a_est = self._pending = None
        self.extra = 0
        self._restart()

    def step(self, dt: float) -> None:
        self._a_est = self._pending = None  # the moments changed: a0 afresh ("lagged")
        super().step(dt)

    def _attempt(self, q, v, h, forces=None):
        try:
            return self._step(q, v, h, forces)
        except (np.linalg.LinAlgError, ValueError):  # a stage off the states (InputError)
            return q, v, math.inf, math.nan

    def _accel(self, q, v, qe=None):
        s = self.arm.evaluate(q, v)
        if qe is None:
            return np.array(s.forward_dynamics(self.tau_a))
        return np.linalg.solve(s.B, s.A @ self.tau_a - s.K @ q - s.D @ v - s.h + qe)

    def _step(self, q, v, h, forces=None):
        """One RA34PW2 step of ``h`` (``kernels.plant``'s form; the chart's inertia floor is
        zero in theta_xy, as the check against the compiled step shows); ``forces`` as
        ``PlantStepper``'s (the contacts: ``[Q | dQ/dq | dQ/dqd]`` at the start, ``Q`` at
        the later stages)."""
        m, tau, g = q.size, self.tau_a, kp.RA34PW2_GAMMA
        s = self.arm.evaluate(q, v)
        dq0, dv0, Mm = s.inverse_dynamics_derivatives(np.zeros(m))
        dQq = dQv = np.zeros((m, m))
        if forces is None:
            a0 = np.array(s.forward_dynamics(tau))
        else:
            ext = forces(q, v, 0)
            dQq, dQv = ext[m: m + m * m].reshape(m, m), ext[m + m * m:].reshape(m, m)
            a0 = np.linalg.solve(Mm, s.A @ tau - s.K @ q - s.D @ v - s.h + ext[:m])
        dqa = s.inverse_dynamics_derivatives(a0)[0]
        if self.jacobian == "lagged":  # W at the last accepted step's a(Y_4) (or exact a0)
            if self._pending is not None and not np.array_equal(q, self._pending[0]):
                self._a_est = self._pending[1]  # that step was taken
            if self._a_est is None:
                self._a_est, self.extra = a0, self.extra + 1  # one more forward dynamics
            dq1 = s.inverse_dynamics_derivatives(self._a_est)[0]
            dv1 = dv0
        elif self.jacobian == "exact":
            dq1, dv1 = dqa, s.inverse_dynamics_derivatives(a0)[1]
        else:
            dq1, dv1 = dq0, dv0
        rest = s.K + s.damping_derivative() - s.actuation_derivative(tau) - dQq
        Q, Pv = dq1 + rest, dv1 + s.D - dQv
        self.diag.append((float(np.abs(a0).max()),
                          float(np.linalg.norm(dqa - dq0, 2) / np.linalg.norm(dq0 + rest, 2))))
        gh = g * h
        Sinv = np.linalg.inv(Mm + gh * Pv + gh * gh * Q)

        def solve(rq, rv):
            zv = Sinv @ (Mm @ rv - gh * Q @ rq)
            return rq + gh * zv, zv

        A, C, Mw, E = kp._A, kp._C, kp._M, kp._E
        zs = []
        for i in range(4):
            if i == 0:
                fq, fv = v, a0
            else:
                Yq = q + h * sum(A[i, j] * zs[j][0] for j in range(i))
                Yv = v + h * sum(A[i, j] * zs[j][1] for j in range(i))
                fq, fv = Yv, self._accel(Yq, Yv, None if forces is None else forces(Yq, Yv, i))
            rq = g * (fq + sum(C[i, j] * zs[j][0] for j in range(i)))
            rv = g * (fv + sum(C[i, j] * zs[j][1] for j in range(i)))
            zs.append(solve(rq, rv))
        self._pending = (q.copy(), fv)  # a(Y_4), Y_4 at the step's end (c_4 = 1)
        q1 = q + h * sum(Mw[j] * zs[j][0] for j in range(4))
        v1 = v + h * sum(Mw[j] * zs[j][1] for j in range(4))
        eq = h * sum(E[j] * zs[j][0] for j in range(4))
        ev = h * sum(E[j] * zs[j][1] for j in range(4))
        ve = kp.velocity_error(self.kmin, np.ascontiguousarray(Mm), np.ascontiguousarray(s.D),
                               np.ascontiguousarray(ev))
        self.split = (float(np.abs(eq).max()), ve)
        err = max(float(np.abs(eq).max()), ve)
        if not (np.isfinite(q1).all() and np.isfinite(v1).all()):
            return q, v, math.inf, math.nan
        bend = float(np.linalg.norm(q1.reshape(-1, 2), axis=1).max())
        return q1, v1, err, bend


class NumpyStepper:
    """``PlantStepper``'s part in a ``PCCPlant`` (its contacts, control and stick step
    kept) taken by a :class:`NumpyPlant`'s step."""

    def __init__(self, plant: NumpyPlant) -> None:
        self.plant, self.nodes, self.error_order = plant, kp.METHOD_NODES[0], 3

    def attempts(self, tau_a, tolerance: float = 0.0):
        self.plant.tau_a = np.asarray(tau_a, dtype=float).copy()
        self.plant._a_est = self.plant._pending = None  # the moments changed
        return self.plant._attempt


def moments(arm, n: int, scale: float, seed: int) -> np.ndarray:
    """``n`` random moment vectors ``scale * U(-bound, bound)`` (theta_xy)."""
    b = np.repeat(moment_bound(arm), 2)
    rng = np.random.default_rng(seed)
    return np.array([scale * rng.uniform(-b, b) for _ in range(n)])


def run(plant, taus: np.ndarray, view: PCCPlant) -> tuple[np.ndarray, float, str]:
    """Tips [m] at each period's end, CPU seconds, and "" or the divergence."""
    plant.reset() if isinstance(plant, PCCPlant) else None
    tips, t0 = [], time.process_time()
    try:
        for tau in taus:
            plant.tau_a = np.asarray(tau, dtype=float).copy()
            plant.step(PERIOD)
            view.q = plant.q
            tips.append(np.asarray(view.frames()[-1])[:3, 3].copy())
    except DivergenceError as exc:
        return np.array(tips), time.process_time() - t0, str(exc)[:40]
    return np.array(tips), time.process_time() - t0, ""


def check_w0(arm) -> None:
    """The numpy step with ``W0`` equals the compiled one (and the exact Jacobian is the
    forward dynamics' derivatives), at a random state and moment."""
    a = arm.with_coordinates("theta_xy")
    rng = np.random.default_rng(1)
    q, v = rng.normal(0, 0.5, a.nq), rng.normal(0, 2, a.nq)
    tau = moments(a, 1, 1.0, 2)[0]
    p = NumpyPlant(a, "W0")
    p.tau_a = tau
    q1, v1, err, _ = p._step(q, v, 1e-3)
    c = a.evaluate(q, v).step(tau, 1e-3)
    s = a.evaluate(q, v)
    a0 = np.array(s.forward_dynamics(tau))
    ddq, ddv, _ = s.forward_dynamics_derivatives(tau)
    dq1, dv1, B = s.inverse_dynamics_derivatives(a0)
    Qe = dq1 + s.K + s.damping_derivative() - s.actuation_derivative(tau)
    print(f"check: |q+ - compiled| = {np.abs(q1 - c[0]).max():.2e} rad, |v+ - compiled| = "
          f"{np.abs(v1 - c[1]).max():.2e} rad/s (|v+| {np.abs(v1).max():.1e}), err "
          f"{err:.3e} vs {c[2]:.3e}; exact J: |B ddq/dq + dR/dq| / |dR/dq| = "
          f"{np.abs(B @ ddq + Qe).max() / np.abs(Qe).max():.1e}, same for dqd "
          f"{np.abs(B @ ddv + dv1 + s.D).max() / np.abs(dv1 + s.D).max():.1e}")


def diagnose(arm, scale: float) -> dict[str, np.ndarray]:
    """Why the steps: at the 6th jump of the paper arm's moments, the exact Jacobian's
    eigenvalues, each J's error estimate against ``h``, and the steps of that period (sizes,
    errors, which part of the norm sets them); returns each J's attempts ``(t, h, err,
    |e_q|, velocity error)``."""
    a = arm.with_coordinates("theta_xy")
    taus = moments(a, 6, scale, 100)
    p = NumpyPlant(a, "W0")
    for tau in taus[:5]:
        p.tau_a = tau
        p.step(PERIOD)
    q, v, tau = p.q.copy(), p.v.copy(), taus[5]
    s = a.evaluate(q, v)
    ddq, ddv, _ = s.forward_dynamics_derivatives(tau)
    m = a.nq
    lam = np.linalg.eigvals(np.block([[np.zeros((m, m)), np.eye(m)], [ddq, ddv]]))
    print(f"\nscale {scale}, the 6th jump: |v| <= {np.abs(v).max():.1f} rad/s, eig(B) "
          f"{np.linalg.eigvalsh(s.B).min():.1e}..{np.linalg.eigvalsh(s.B).max():.1e} kg m^2;"
          " eigenvalues of the exact J [1/s]: "
          + ", ".join(f"{x.real:.3g}{x.imag:+.3g}j" for x in lam[np.argsort(abs(lam))]))
    for h in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6):
        errs = []
        for jac in ("W0", "exact"):
            pj = NumpyPlant(a, jac)
            pj.tau_a = tau
            errs.append(pj._step(q, v, h)[2])
        print(f"  first step h = {1e6 * h:6.0f} us: err W0 {errs[0]:.3e}, exact {errs[1]:.3e}")
    curves = {}
    for jac in ("W0", "exact", "lagged"):
        pj = NumpyPlant(a, jac)
        pj.q, pj.v, pj.tau_a = q.copy(), v.copy(), tau
        log, own = [], pj._step

        def logged(q0, v0, h, forces=None, *, own=own, pj=pj, log=log):
            out = own(q0, v0, h, forces)
            log.append((pj.time, h, out[2], *pj.split))
            return out
        pj._step = logged
        pj.step(PERIOD)
        x = np.array(log)
        late = x[x[:, 0] > PERIOD / 2]
        short = int((x[:, 1] < 1e-4).sum())
        print(f"  {jac}: {pj.steps} steps ({pj.rejected} rejected), {short} attempts under "
              f"100 us (the jump's transient, to t = {x[x[:, 1] < 1e-4][-1, 0] * 1e3:.2f} ms);"
              f" in the period's second half h = {1e6 * late[:, 1].min():.0f}-"
              f"{1e6 * late[:, 1].max():.0f} us, err <= {late[:, 2].max():.1e}, set by the "
              f"{'angles' if (late[:, 3] >= late[:, 4]).mean() > 0.5 else 'velocities'} in "
              f"{max((late[:, 3] >= late[:, 4]).mean(), (late[:, 3] < late[:, 4]).mean()):.0%}"
              " of its steps")
        curves[jac] = x
    return curves


def plot(curves: dict[float, dict[str, np.ndarray]], path: str) -> None:
    """The attempted steps against time in the period after the jump, one panel a scale."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(curves), figsize=(11, 3.6), sharey=True)
    for ax, (scale, by) in zip(axes, curves.items()):
        for jac, x in by.items():
            ax.semilogy(1e3 * x[:, 0], 1e6 * x[:, 1], {"W0": "o-", "exact": "x--"}.get(jac, "+:"),
                        ms=3, label=f"{jac} ({len(x)} attempts)")
        ax.set_xlabel("time after a moment jump [ms]")
        ax.set_title(f"paper arm, moments {scale} of the bound", fontsize=10)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("attempted step [us]")
    fig.suptitle("RA34PW2 under PCCPlant's error control (tolerance 2e-6 rad): W0 (the "
                 "package's) vs the exact Jacobian", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def contact(seconds: float) -> None:
    """``bench_contact.py``'s sweep (4 x 0.2 m arm among a table and three obstacles, 1 ms
    periods): steps under error control and the fixed 1 ms steps' tip deviation from its
    tight reference (a 100th of the tolerance, steps of at most 0.1 ms), each J."""
    from bench_contact import reference_tips, sweep_setup, tips  # scripts/ is on the path
    arm, scene, moms = sweep_setup(seconds)
    ref = reference_tips(arm, scene, moms)
    print(f"\nbench_contact's sweep, {seconds:g} s: | J | error control: steps, rejected, "
          "tip dev [mm] | fixed 1 ms: tip dev [mm] |")
    for jac in ("compiled W0", "W0", "exact", "lagged"):
        row = []
        for fixed in (False, True):
            p = PCCPlant(arm, scene=scene, fixed_step=fixed)
            if jac != "compiled W0":
                p._stepper = NumpyStepper(NumpyPlant(arm, jac))
            try:
                dev = f"{1e3 * np.linalg.norm(tips(p, moms) - ref, axis=1).max():.3f}"
            except DivergenceError as exc:
                dev = f"BLEW UP ({str(exc)[:40]})"
            row.append(dev if fixed else f"{p.steps}, {p.rejected}, {dev}")
        print(f"| {jac} | {row[0]} | {row[1]} |", flush=True)


def cost(arm, reps: int = 2000) -> float:
    """The compiled step's CPU time and what ``exact`` would add to it: one forward dynamics
    (a later stage's passes, ``pin.rnea`` + ``computeJointJacobians`` and its kernel:
    ``(step - computeRNEADerivatives) / 3`` here); returns the ratio exact/W0 per step."""
    import pinocchio as pin

    from pcc_pin.model.stepper import PlantStepper
    a = arm.with_coordinates("theta_xy")
    rng = np.random.default_rng(3)
    q, v = rng.normal(0, 0.3, a.nq), rng.normal(0, 1, a.nq)
    attempt = PlantStepper(a).attempts(moments(a, 1, 0.3, 4)[0])
    e = a._engine
    z = (np.zeros(e.model.nq), np.zeros(e.model.nv), np.zeros(e.model.nv))
    step = derivs = 0.0
    for _ in range(5):  # alternated blocks
        c0 = time.process_time()
        for _ in range(reps):
            attempt(q, v, 1e-4)
        step += time.process_time() - c0
        c0 = time.process_time()
        for _ in range(reps):
            pin.computeRNEADerivatives(e.model, e.data, *z)
        derivs += time.process_time() - c0
    step, derivs = step / (5 * reps), derivs / (5 * reps)
    stage = (step - derivs) / 3
    print(f"\ncost (CPU, load {os.getloadavg()[0]:.1f}): compiled step {1e6 * step:.1f} us, of "
          f"which computeRNEADerivatives {1e6 * derivs:.1f} us; one forward dynamics ~"
          f"{1e6 * stage:.1f} us: exact ~{(step + stage) / step:.2f}x W0's step, lagged "
          f"~{(step + stage / 40) / step:.2f}x at 40 steps a period")
    return (step + stage) / step


def tolerances(arm, periods: int, scale: float) -> None:
    """What sets the steps instead: the compiled plant's steps per period and tip deviation
    from the reference against its tolerance (``STEP_TOLERANCE`` scaled), same moments."""
    taus = moments(arm.with_coordinates("theta_xy"), periods, scale, 100)
    view = PCCPlant(arm)
    rt = run(PCCPlant(arm, max_step=2e-5), taus, view)[0]
    tol = pcc_plant.STEP_TOLERANCE
    print(f"\ncompiled W0 on the paper arm, moments {scale} of the bound, against the tolerance:")
    try:
        for f in (1.0, 10.0, 100.0):
            pcc_plant.STEP_TOLERANCE = tol * f
            p = PCCPlant(arm)
            t, cpu, msg = run(p, taus, view)
            print(f"  tolerance {tol * f:.0e} rad: {p.steps / periods:.1f} steps/period, tip "
                  f"{1e3 * np.linalg.norm(t - rt[:len(t)], axis=1).max():.4f} mm off {msg}")
    finally:
        pcc_plant.STEP_TOLERANCE = tol


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=100)
    parser.add_argument("--arms", type=int, default=10)
    parser.add_argument("--contact", type=float, default=2.0,
                        help="simulated seconds of the contact sweep (0: none)")
    parser.add_argument("--plot", default=None, help="PNG of the step sizes after a jump")
    args = parser.parse_args()
    cost(load_arm("katzschmann2019"))
    tolerances(load_arm("katzschmann2019"), args.periods, 0.3)
    curves = {x: diagnose(load_arm("katzschmann2019"), x) for x in (0.3, 1.0)}
    if args.plot:
        plot(curves, args.plot)
    if args.contact > 0:
        contact(args.contact)
    arms = [("paper", load_arm("katzschmann2019"), 0)]
    arms += [(f"random {i}", random_arm(np.random.default_rng(i), ArmRanges(segments=(3, 3)))
              .build(), i) for i in range(args.arms)]
    check_w0(arms[0][1])
    print("| arm | scale | J | steps/period | rejected/period | CPU s | max |a0| | max "
          "|d(B a0)/dq|/|dR/dq| | fixed 1 ms: tip dev [mm] | error control: tip dev "
          "[mm] |\n|---|---|---|---|---|---|---|---|---|---|")
    for name, arm, seed in arms:
        for scale in (0.3, 1.0):
            taus = moments(arm.with_coordinates("theta_xy"), args.periods, scale, 100 + seed)
            view = PCCPlant(arm)
            ref = PCCPlant(arm, max_step=2e-5)
            rt, _, rmsg = run(ref, taus, view)
            comp = PCCPlant(arm)
            ct, ccpu, cmsg = run(comp, taus, view)
            print(f"| {name} | {scale} | compiled W0 | {comp.steps / len(taus):.1f} | "
                  f"{comp.rejected / len(taus):.1f} | {ccpu:.2f} | | | | "
                  f"{1e3 * np.linalg.norm(ct - rt[:len(ct)], axis=1).max():.4f} {cmsg} |")
            for jac in ("W0", "exact", "lagged"):
                p = NumpyPlant(arm, jac)
                t, cpu, msg = run(p, taus, view)
                n = len(taus)
                dev = 1e3 * np.linalg.norm(t - rt[:len(t)], axis=1).max() if len(t) else math.nan
                diag = np.array(p.diag)
                pf = NumpyPlant(arm, jac, fixed_step=True)
                tf, _, fmsg = run(pf, taus, view)
                k = min(len(tf), len(rt))
                fdev = 1e3 * np.linalg.norm(tf[:k] - rt[:k], axis=1).max() if k else math.nan
                print(f"| {name} | {scale} | {jac} | {p.steps / n:.1f} | {p.rejected / n:.1f} | "
                      f"{cpu:.1f} | {diag[:, 0].max():.2e} | {diag[:, 1].max():.2e} | "
                      f"{fdev:.3f}{' BLEW UP ' + fmsg if fmsg else ''} | {dev:.4f}"
                      f"{' ' + msg if msg else ''}{' ref: ' + rmsg if rmsg else ''} |",
                      flush=True)


if __name__ == "__main__":
    main()
