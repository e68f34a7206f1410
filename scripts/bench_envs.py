"""Environment steps per second per core: one arm, the native vector env of 16 and 64 arms,
gymnasium's SyncVectorEnv, AsyncVectorEnv on 2 processes; beside the bare plant and the bare
Pinocchio calls of its step, and where an env step's time goes.

The 3-segment paper arm (``katzschmann2019``) at 100 Hz control with 1 ms plant steps (an env
step = 10 PCCPlant steps + frames + estimator + observation). Rates are per core: env steps
over the process's CPU time (the machine is shared: the environments' rows take turns in
slices of one run with the bare plant, each against one arm in the same mode and the bare
plant in the same slices, the arms of a vector environment spread over the episode; for the
2-process run, over the CPU time of both workers, and its wall-clock rate too). The
environments take zero actions (a fixed arm in moments mode, the default controller in
residual mode); a first table gives
``plant.step(10 ms)`` of every PCC plant step (method; under error control or in fixed 1 ms
steps; reusing inertial derivatives or not), in turns, under those and under random
moments (0.3 of the bound, redrawn every tick: a fresh policy's exploration), where the
error control takes more steps. An env step's own part is timed twice: with its plant's step
a no-op (the state held still, the caches warm) and inside whole episodes (the step less its
plant's step, timed within it: with the caches that 0.3 ms of compiled work leaves, ~1.4-1.9x
the warm figure, a real cost of every step). Usage: ``python
scripts/bench_envs.py [--seconds 2] [--plant pcc] [--method ros2] [--fixed-step]
[--reuse | --no-reuse]`` (``--method``: the PCC plant's step, ``SoftArmEnv``'s
``plant_method``; ``--fixed-step``: its ``plant_fixed_step``; ``--reuse`` / ``--no-reuse``:
its ``plant_reuse_derivatives``, by default the env's).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pinocchio as pin

from pcc_pin.envs import SoftArmEnv, SoftArmVectorEnv
from pcc_pin.sim.pcc_plant import METHODS

TARGET = 3000.0  # env steps/s per core (issue 25)


def per_core(step, n_per_call: int, seconds: float) -> float:  # noqa: ANN001
    """Env steps per CPU second of ``step()`` (``n_per_call`` env steps each)."""
    step()
    calls, c0 = 0, time.process_time()
    while time.process_time() - c0 < seconds:
        step()
        calls += 1
    return calls * n_per_call / (time.process_time() - c0)


def take_turns(steps: list[tuple[Callable[[], object], int]], seconds: float,
               rounds: int = 10) -> list[float]:
    """Env steps per CPU second of each ``(step, env steps per call)``, the steps taking turns
    in ``rounds`` slices of ``seconds / rounds`` each (on a shared machine every row sees the
    same load: their ratios are the figures to compare)."""
    for step, _ in steps:
        step()
    calls, cpu = [0] * len(steps), [0.0] * len(steps)
    for _ in range(rounds):
        for k, (step, _) in enumerate(steps):
            c0 = time.process_time()
            while time.process_time() - c0 < seconds / rounds:
                step()
                calls[k] += 1
            cpu[k] += time.process_time() - c0
    return [c * n / t for c, (_, n), t in zip(calls, steps, cpu)]


def spread(envs: list) -> None:
    """Step arm ``i`` of ``N`` alone ``i / N`` of an episode ahead (zero actions): a vector
    environment's call then meets every part of an episode, as one arm's steps over whole
    episodes do (in residual mode the approach costs the plant more steps than the hold)."""
    for i, env in enumerate(envs):
        zero = np.zeros(env.action_space.shape)
        for _ in range(i * env.unwrapped.n_ticks // len(envs)):
            env.step(zero)


def fresh_share(plant, dt: float, periods: int = 300) -> float:  # noqa: ANN001
    """The share of ``periods`` more of ``plant``'s periods' steps that take the inertial
    derivatives afresh (``computeRNEADerivatives``; the others reuse them), as it steps in
    the timed rows (counted on its stepper's stages, restored after)."""
    stepper = plant._stepper
    stages, count = stepper._stages, [0, 0]

    def counted(q, dq, h, forces, reuse, carry):  # noqa: ANN001, ANN202
        count[reuse] += 1
        return stages(q, dq, h, forces, reuse, carry)

    stepper._stages = counted
    try:
        for _ in range(periods):
            plant.step(dt)
    finally:
        stepper._stages = stages
    return count[0] / max(1, sum(count))


def own_us(kw: dict, residual: bool, action: str, seconds: float) -> float:
    """CPU us of an env step less its plant's step (replaced by a no-op after 30 steps: the
    state then holds still), zero actions: frames, estimator, (residual) the default
    controller and allocation, observation, reward, checks and the Python around them."""
    env = SoftArmEnv(**{**kw, "duration": 1e6}, residual=residual, action=action)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    for _ in range(30):
        env.step(zero)
    env.plant.step = lambda dt: None
    return cpu_us(lambda: env.step(zero), seconds)


def own_in_episodes(kw: dict, residual: bool, action: str, seconds: float) -> float:
    """CPU us of an env step less its plant's step, both timed inside every step of whole
    episodes (zero actions, resets included): the environment's own part as it runs, with
    the caches its plant's step left (:func:`own_us` times it warm, on a state held still).
    Less the timer's own cost: a wrapped no-op's CPU time beyond what it records. (This
    thread's CPU time throughout: the process's would count other threads' too.)"""
    env = SoftArmEnv(**kw, residual=residual, action=action)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    inner = [0.0]
    clock = time.thread_time

    def timed(f):  # noqa: ANN001, ANN202
        def g(dt: float) -> None:
            t = clock()
            f(dt)
            inner[0] += clock() - t
        return g

    def unrecorded(f, seconds: float) -> float:  # noqa: ANN001
        """CPU us per call of ``f()`` beyond what the timer recorded meanwhile."""
        inner[0], calls, c0 = 0.0, 0, clock()
        while clock() - c0 < seconds:
            f()
            calls += 1
        return 1e6 * (clock() - c0 - inner[0]) / calls

    probe, bare = timed(lambda dt: None), lambda dt: None
    overhead = unrecorded(lambda: probe(0.0), seconds / 4) - unrecorded(lambda: bare(0.0),
                                                                         seconds / 4)
    env.plant.step = timed(env.plant.step)  # a fixed arm: the plant stays across episodes

    def step() -> None:
        if any(env.step(zero)[2:4]):
            env.reset()

    return unrecorded(step, seconds) - overhead


def cpu_us(f, seconds: float) -> float:  # noqa: ANN001
    """CPU microseconds per call of ``f()``."""
    return 1e6 / per_core(f, 1, seconds)


def _worker(n: int, seconds: float, kw: dict) -> tuple[int, float, float]:
    """(env steps, CPU s, wall s) of a native vector env of ``n`` arms run ``seconds``."""
    venv = SoftArmVectorEnv(n, **kw)
    venv.reset(seed=0)
    spread(venv.envs)
    z = np.zeros(venv.action_space.shape)
    venv.step(z)
    calls, c0, w0 = 0, time.process_time(), time.perf_counter()
    while time.process_time() - c0 < seconds:
        venv.step(z)
        calls += 1
    return calls * n, time.process_time() - c0, time.perf_counter() - w0


def children_cpu() -> float:
    t = os.times()
    return t.children_user + t.children_system


def describe(method: str, fixed: bool, reuse: bool) -> str:
    """A PCC plant step's name: its method, error control or fixed steps, the reuse."""
    default = method == "ra34pw2" and not fixed and reuse
    return (f"{method}, {'fixed 1 ms steps' if fixed else 'error control'}"
            + (", reuse_derivatives" if reuse else "") + (" (default)" if default else ""))


def plant_steps(seconds: float, rounds: int = 10) -> None:
    """``plant.step(10 ms)`` [CPU us] and the steps it takes, every PCC plant step, under the
    environments' zero action and under random moments; the plants take turns, ``rounds``
    slices of ``seconds / rounds`` each (on a shared machine the rows see the same load),
    and each row's rate against the step before the environments' default (ra34pw2, error
    control, no reuse) in the same slices."""
    print("| PCC plant step | plant.step(10 ms), zero action [CPU us] (steps) | "
          "random moments [CPU us] (steps) | vs ra34pw2 without reuse, zero / random |\n"
          "|---|---|---|---|")
    steps = [(method, fixed, False) for method in METHODS for fixed in (False, True)]
    steps += [("ra34pw2", False, True), ("ros2", False, True), ("ros2", True, True)]
    periods, counts = [], []
    for method, fixed, reuse in steps:
        for random in (False, True):
            env = SoftArmEnv("reach", plant_method=method, plant_fixed_step=fixed,
                             plant_reuse_derivatives=reuse)
            env.reset(seed=0)
            plant, rng = env.plant, np.random.default_rng(0)
            hi = env.action_space.high
            acts = [0.3 * rng.uniform(-hi, hi) if random else np.zeros(hi.shape)
                    for _ in range(300)]
            count = [0, 0]  # periods, steps of the plant's earlier runs

            def period(p=plant, a=acts, k=count) -> None:  # noqa: ANN001
                p.apply(a[k[0] % len(a)])
                p.step(0.01)
                k[0] += 1
                if k[0] % len(a) == 0:  # a new run from rest: the same moments again
                    k[1] += p.steps
                    p.reset()
            period()
            periods.append((period, plant, count))
            counts.append([0, 0.0])  # calls, CPU s
    for _ in range(rounds):
        for (period, _, _), c in zip(periods, counts):
            c0 = time.process_time()
            while time.process_time() - c0 < seconds / rounds:
                period()
                c[0] += 1
            c[1] += time.process_time() - c0
    us = [1e6 * t / n for n, t in counts]
    for i, (method, fixed, reuse) in enumerate(steps):
        row = []
        for j in (2 * i, 2 * i + 1):
            _, plant, count = periods[j]
            row.append(f"{us[j]:.0f} ({(count[1] + plant.steps) / count[0]:.1f})")
        print(f"| {describe(method, fixed, reuse)} | " + " | ".join(row)
              + f" | {us[0] / us[2 * i]:.2f} / {us[1] / us[2 * i + 1]:.2f} |", flush=True)
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="CPU seconds per figure")
    parser.add_argument("--plant", default="pcc", choices=("pcc", "discretized"))
    parser.add_argument("--method", default="ra34pw2", choices=METHODS,
                        help="the PCC plant's step (SoftArmEnv's plant_method)")
    parser.add_argument("--fixed-step", action="store_true",
                        help="the PCC plant in steps of exactly 1 ms (plant_fixed_step)")
    parser.add_argument("--reuse", action="store_const", const=True, default=None,
                        help="the PCC plant's reuse_derivatives (plant_reuse_derivatives; "
                        "by default on for ra34pw2 under error control)")
    parser.add_argument("--no-reuse", dest="reuse", action="store_const", const=False,
                        help="without it (the step before, for ra34pw2 under error control)")
    args = parser.parse_args()
    if args.reuse is None:  # SoftArmEnv's default
        args.reuse = args.plant == "pcc" and args.method == "ra34pw2" and not args.fixed_step
    s = args.seconds
    kw = dict(task="reach", plant=args.plant, plant_method=args.method,
              plant_fixed_step=args.fixed_step, plant_reuse_derivatives=args.reuse)
    mode = describe(args.method, args.fixed_step, args.reuse) if args.plant == "pcc" else ""
    if args.plant == "pcc":
        plant_steps(s)

    # where an env step's time goes (the parts, each timed alone)
    env = SoftArmEnv(**kw, residual=True)
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(6))
    plant, est, pipe = env.plant, env._estimator, env._pipe
    tau = env.step(np.zeros(6))[4]["tau_a"]
    plant.apply(tau)
    frames = np.asarray(plant.frames())
    clock = [env._t]

    def tick() -> None:
        clock[0] += env.dt
        pipe.tick(clock[0], frames)

    def estimate() -> None:
        clock[0] += env.dt
        est.update(clock[0], frames)

    parts = {"plant.step(10 ms) = 10 steps of 1 ms": cpu_us(lambda: plant.step(env.dt), s),
             "plant.frames()": cpu_us(plant.frames, s),
             "estimator update": cpu_us(estimate, s),
             "default controller tick (estimator, IK, eq. 17)": cpu_us(tick, s),
             "allocation (3 x 4 chambers)": cpu_us(lambda: env.layout.allocate(tau), s)}
    for residual, action in ((False, "moments"), (True, "moments"), (True, "pressures")):
        mode_name = f"{'residual ' if residual else ''}{action}"
        parts[f"the environment's own part of a step, {mode_name} (its plant's step a "
              "no-op)"] = own_us(kw, residual, action, s)
        parts[f"the environment's own part of a step, {mode_name} (inside episodes: the "
              "step less its plant's step)"] = own_in_episodes(kw, residual, action, s)
    print(f"plant {args.plant} ({mode}), 3 segments, 100 Hz control, 1 ms plant steps; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print("| part of an env step | CPU us |\n|---|---|")
    for name, us in parts.items():
        print(f"| {name} | {us:.1f} |")
    if args.plant == "pcc":
        e = plant.arm._engine
        z = (np.zeros(e.model.nq), np.zeros(e.model.nv), np.zeros(e.model.nv))
        rd = cpu_us(lambda: pin.computeRNEADerivatives(e.model, e.data, *z), s)
        rn = cpu_us(lambda: pin.rnea(e.model, e.data, *z), s)
        jj = cpu_us(lambda: pin.computeJointJacobians(e.model, e.data, z[0]), s)
        # the plant step's compiled kernels alone, on the plant's own work array at its
        # state (what PlantStepper's stages run around the Pinocchio passes: the start, the
        # first stage after computeRNEADerivatives, each later stage after an rnea and the
        # joint Jacobians at its point)
        K, q, v, stepper = e.kernels, plant.q, plant.v, plant._stepper
        method, PW = stepper.method, stepper._PW
        stepper.attempts(plant.tau_a)  # the moments into the work array
        o = K.work_offsets(e.chart_id, e.n, e.d)
        xi, vs, acc = e.views(PW[o[K.START]: o[K.POINT]])
        ks = cpu_us(lambda: K.k_plant_start(e.chart_id, q, v, PW, stepper._carry), s)
        pin.computeRNEADerivatives(e.model, e.data, xi, vs, acc)
        jac = (e.chart_id, method, 1e-3, e.tau, e.Rq1, e.Rv1, e.MT1, PW, stepper._carry, e.none)
        kj = cpu_us(lambda: K.e_plant_jacobian(*jac), s)
        pin.rnea(e.model, e.data, xi, vs, acc)
        pin.computeJointJacobians(e.model, e.data, xi)
        reu = (e.chart_id, method, 1e-3, e.tau, e.J1, PW, e.none)
        kr = cpu_us(lambda: K.e_plant_reuse(*reu), s)
        out = np.empty(2 * e.m + 2)
        stages = K.METHOD_STAGES[method] - 1
        fin = (e.chart_id, method, stages, 1e-3, e.tau, e.J1, PW, e.none, out)
        kf = cpu_us(lambda: K.e_plant_next(*fin), s)
        share = fresh_share(plant, env.dt) if args.reuse else 1.0
        # the other steps: an rnea and the joint Jacobians instead
        rd, kj = share * rd + (1 - share) * (rn + jj), share * kj + (1 - share) * kr
        rn, jj, kf = stages * rn, stages * jj, stages * kf
        first = "computeRNEADerivatives" + (
            f" (in {100 * share:.1f} % of the steps; else rnea + computeJointJacobians)"
            if args.reuse else "")
        print(f"| bare Pinocchio in one 1 ms step: {first} {rd:.1f} + {stages} "
              f"rnea {rn:.1f} + {stages} computeJointJacobians {jj:.1f} | {rd + rn + jj:.1f} |")
        step = parts["plant.step(10 ms) = 10 steps of 1 ms"] / 10
        label = "e_plant_jacobian" + (f" (in {100 * share:.1f} %; else e_plant_reuse)"
                                      if args.reuse else "")
        print(f"| compiled in one 1 ms step: k_plant_start {ks:.1f} + {label} {kj:.1f} + "
              f"{stages} e_plant_next {kf:.1f} | {ks + kj + kf:.1f} |")
        # the parts timed alone sum to more than a step takes (their call overheads, colder
        # caches), so the Python around them is not their difference: the step as a whole
        print(f"| one 1 ms step as it runs (plant.step(10 ms) / 10; the parts above timed alone "
              f"sum to {rd + rn + jj + ks + kj + kf:.1f}) | {step:.1f} |")
        floor = 10 * (rd + rn + jj)
        print(f"\nbare Pinocchio floor of an env step (10 plant steps): {floor:.0f} us = "
              f"{1e6 / floor:.0f} env steps/s per core at most")
    bare = 1e6 / parts["plant.step(10 ms) = 10 steps of 1 ms"]
    print(f"bare plant: {bare:.0f} env-step equivalents/s per core "
          f"({bare / 100:.1f}x real time)\n")

    print("| environment | env steps/s per core | vs bare plant | vs 1 arm, same mode |\n"
          "|---|---|---|---|")
    # the bare plant takes its turns with the environments: "vs bare plant" in the same slices
    names, steps = [], [(lambda: plant.step(env.dt), 1)]
    for residual in (False, True):
        kind = "residual (eq. 17 + a)" if residual else "moments"
        one = SoftArmEnv(**kw, residual=residual)
        one.reset(seed=0)
        zero = np.zeros(one.action_space.shape)

        def single(e: SoftArmEnv = one, z: np.ndarray = zero) -> None:
            if any(e.step(z)[2:4]):
                e.reset()

        names.append(f"SoftArmEnv, 1 arm, {kind}")
        steps.append((single, 1))
        for n in (16, 64):
            venv = SoftArmVectorEnv(n, **kw, residual=residual)
            venv.reset(seed=0)
            spread(venv.envs)
            za = np.zeros(venv.action_space.shape)
            names.append(f"SoftArmVectorEnv, {n} arms, {kind}")
            steps.append((lambda v=venv, z=za: v.step(z), n))
        sync = gym.vector.SyncVectorEnv([lambda r=residual: SoftArmEnv(**kw, residual=r)] * 16)
        sync.reset(seed=0)
        spread(sync.envs)
        za = np.zeros(sync.action_space.shape)
        names.append(f"gymnasium SyncVectorEnv, 16 arms, {kind}")
        steps.append((lambda v=sync, z=za: v.step(z), 16))
    bare, *rates = take_turns(steps, s)
    rows = list(zip(names, rates))
    for k, (name, rate) in enumerate(rows):
        first = rates[0 if k < len(rows) // 2 else len(rows) // 2]
        print(f"| {name} | {rate:.0f} | {rate / bare:.2f} | {rate / first:.2f} |", flush=True)
    print(f"| bare plant, plant.step(10 ms), taking its turns with the environments | "
          f"{bare:.0f} | 1.00 | |")

    # two worker processes, each stepping a native vector env of 32 arms
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        out = pool.starmap(_worker, [(32, s, kw)] * 2)
    steps, cpu, wall = (np.array(x) for x in zip(*out))
    print(f"| 2 processes x SoftArmVectorEnv of 32 arms | {steps.sum() / cpu.sum():.0f} "
          f"(together {steps.sum() / wall.max():.0f} env steps/s of wall time) | "
          f"{steps.sum() / cpu.sum() / bare:.2f} |")
    asy = gym.vector.AsyncVectorEnv([lambda: SoftArmEnv(**kw)] * 2)
    asy.reset(seed=0)
    za = np.zeros(asy.action_space.shape)
    asy.step(za)
    c0, w0, calls = children_cpu(), time.perf_counter(), 0
    while time.perf_counter() - w0 < s:
        asy.step(za)
        calls += 1
    wall_a = time.perf_counter() - w0
    asy.close()  # the workers' CPU time is counted once they are joined
    print(f"| gymnasium AsyncVectorEnv, 2 arms in 2 processes | "
          f"{2 * calls / max(children_cpu() - c0, 1e-9):.0f} (together "
          f"{2 * calls / wall_a:.0f} env steps/s of wall time) | |")
    # issue 25's two figures, read off their own rows (not the best row of the table)
    rate = dict(rows)
    one, many = rate["SoftArmEnv, 1 arm, moments"], rate["SoftArmVectorEnv, 64 arms, moments"]
    print(f"\n1 arm, moments: {one:.0f} env steps/s per core, plant {args.plant} ({mode}), zero "
          f"actions (target >= {TARGET:g}): {'met' if one >= TARGET else 'MISSED'}")
    for kind in ("moments", "residual (eq. 17 + a)"):
        ratio = (rate[f"SoftArmVectorEnv, 64 arms, {kind}"]
                 / rate[f"SoftArmEnv, 1 arm, {kind}"])
        print(f"64 arms against 1 arm, {kind}: {ratio:.2f} (target >= 1): "
              f"{'met' if ratio >= 1.0 else 'MISSED'}")
    print(f"64 arms, moments: {many:.0f} env steps/s per core (>= {TARGET:g}: "
          f"{'met' if many >= TARGET else 'MISSED'})")


if __name__ == "__main__":
    main()
