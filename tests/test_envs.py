"""The gymnasium environments: the checker, seeding, the residual mode against the package's
own closed loop, the observation against the plant's state, the actions' closed forms."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from pcc_pin import PCCPlant, SoftArm, run_closed_loop  # noqa: E402
from pcc_pin.control.controller import PccController  # noqa: E402
from pcc_pin.control.pipeline import ControlPipeline  # noqa: E402
from pcc_pin.envs import ENV_IDS, SoftArmEnv, SoftArmVectorEnv, moment_bound  # noqa: E402
from pcc_pin.envs.tasks import Track  # noqa: E402
from pcc_pin.errors import DivergenceError, InputError, ShapeError  # noqa: E402
from pcc_pin.studies import ArmRanges  # noqa: E402

RANGES3 = ArmRanges(segments=(3, 3))


def _rollout(env: SoftArmEnv, seed: int, n: int, actions_seed: int = 7
             ) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards of ``n`` steps of random actions (their own generator)."""
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(actions_seed)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(env.action_space.sample() * 0.2)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("residual", [False, True])
@pytest.mark.parametrize("action", ["moments", "pressures"])
@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env_passes(env_id: str, action: str, residual: bool) -> None:
    env = gym.make(env_id, action=action, residual=residual, duration=0.5)
    with warnings.catch_warnings():
        # the checker's advice on unbounded observations and physical action units
        warnings.filterwarnings("ignore", message=".*(infinity|normalized).*")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.action_space.shape == ((6,) if action == "moments" else (12,))


@pytest.mark.parametrize("action", ["moments", "pressures"])
def test_check_env_and_seeding_with_fixed_plant_steps(action: str) -> None:
    """``plant_fixed_step=True`` (the PCC plant in steps of exactly 1 ms), with
    ``plant_reuse_derivatives``: the checker passes, a seed repeats its episode bit for bit,
    and every period took 10 steps."""
    kw = dict(action=action, plant_method="ros2", plant_fixed_step=True,
              plant_reuse_derivatives=True, duration=0.3)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*(infinity|normalized).*")
        check_env(SoftArmEnv("track", residual=True, **kw), skip_render_check=True)
    # the paper arm: random actions drive random arms out of these steps' range (README)
    env = SoftArmEnv("track", **kw)
    a, ra = _rollout(env, seed=5, n=20)
    assert env.plant.fixed_step and env.plant.reuse_derivatives
    assert env.plant.steps == 10 * len(ra) == 200
    b, rb = _rollout(SoftArmEnv("track", **kw), seed=5, n=20)
    assert a.tobytes() == b.tobytes() and ra.tobytes() == rb.tobytes()


@pytest.mark.parametrize("action", ["moments", "pressures"])
def test_check_env_passes_on_the_discretized_plant(action: str) -> None:
    """The link-chain arm (Sec. VI's kind, 6 links per segment) behind the same frames and
    estimator: the checker passes, and a 0.2 N m moment on the first segment moves the tip
    seen as the PCC plant does (its joints carry the segment's stiffness in series)."""
    env = SoftArmEnv("reach", plant="discretized", action=action, residual=True,
                     duration=0.3)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*(infinity|normalized).*")
        check_env(env, skip_render_check=True)
    if action == "moments":
        a = np.zeros(6)
        a[1] = 0.2
        seen = []
        for plant in ("discretized", "pcc"):
            e = SoftArmEnv("reach", plant=plant, duration=2.0)
            start = e.reset(seed=0)[0][12:15]  # the tip seen at rest, from S_0 [m]
            for _ in range(e.n_ticks):
                obs, *_ = e.step(a)
            seen.append(obs[12:15])
        moved = float(np.linalg.norm(seen[1] - start))
        assert moved > 0.1 * float(np.linalg.norm(start))  # bent
        # the tip, not the curvatures: the estimator reads a link chain's bends from its
        # segment ends (chords), which spreads them between segments unlike a PCC arm's;
        # the standing 6-link arm sags under gravity ~20 % more than the PCC one; a wrong
        # sign, segment or unit would be off by far more
        np.testing.assert_allclose(seen[0], seen[1], atol=0.25 * moved)


def test_seeding_is_bit_for_bit_with_noise_latency_and_random_arms() -> None:
    kw = dict(arm=RANGES3, position_noise=1e-3, angle_noise=5e-3, latency=2, duration=0.3)
    a, ra = _rollout(SoftArmEnv("track", **kw), seed=11, n=30)
    b, rb = _rollout(SoftArmEnv("track", **kw), seed=11, n=30)
    assert a.shape == b.shape and a.tobytes() == b.tobytes() and ra.tobytes() == rb.tobytes()
    env = SoftArmEnv("track", **kw)  # the same env reset again: the same episode
    _rollout(env, seed=3, n=5)
    c, rc = _rollout(env, seed=11, n=30)
    assert c.tobytes() == a.tobytes() and rc.tobytes() == ra.tobytes()
    d, _ = _rollout(SoftArmEnv("track", **kw), seed=12, n=30)
    assert not np.array_equal(d[0], a[0])  # another seed, another arm and target


@pytest.mark.parametrize(("seed", "method", "fixed", "reuse"),
                         [(0, "ra34pw2", False, None), (1, "ra34pw2", False, None),
                          (2, "ra34pw2", False, False), (0, "ros2", False, None),
                          (3, "ros2", True, True)])
def test_residual_zero_policy_is_run_closed_loop_bit_for_bit(seed: int, method: str,
                                                              fixed: bool,
                                                              reuse: bool | None) -> None:
    """Moments mode on random arms: the zero residual holds exactly what ``run_closed_loop``
    commands, tick by tick, on a fresh plant of the same arm and the same reference (up to
    and including a divergence of the default controller, which both report at the same
    tick), the plant stepping by the env's ``plant_method`` (default ``"ra34pw2"``),
    ``plant_fixed_step`` and ``plant_reuse_derivatives`` (``PCCPlant``'s ``fixed_step``,
    ``reuse_derivatives``; by default on for RA34PW2 under error control alone, and
    ``False`` the step before)."""
    kw = ({} if method == "ra34pw2" else {"plant_method": method}) | (
        {"plant_fixed_step": True} if fixed else {}) | (
        {} if reuse is None else {"plant_reuse_derivatives": reuse})
    if reuse is None:
        reuse = method == "ra34pw2" and not fixed
    env = SoftArmEnv("reach", arm=RANGES3, residual=True, duration=1.0, **kw)
    env.reset(seed=seed)
    taus, zero = [], np.zeros(env.action_space.shape)
    for _ in range(env.n_ticks):
        _, _, term, trunc, info = env.step(zero)
        if term:
            break
        taus.append(info["tau_a"])
    assert term or trunc
    arm, ref = env.arm, env._reference
    # the residual acts on (17) alone (feedback="paper", the env's controller)
    pipe = ControlPipeline(arm, ref, rate_hz=env.rate_hz, blend_time=env.blend_time,
                           controller=PccController(arm, rate_hz=env.rate_hz,
                                                    feedback="paper"))
    plant = PCCPlant(arm, method=method, fixed_step=fixed, reuse_derivatives=reuse)
    assert env.plant.method == method and env.plant.fixed_step == fixed
    assert env.plant.reuse_derivatives == reuse
    try:
        log = run_closed_loop(plant, arm, ref, env.duration, rate_hz=env.rate_hz,
                              pipeline=pipe, progress=False)
        diverged = False
    except DivergenceError as exc:
        log, diverged = exc.log, True
    assert diverged == term
    assert np.array(taus).tobytes() == log.tau_a.tobytes()
    if not diverged:
        assert plant.q.tobytes() == env.plant.q.tobytes()
    assert np.abs(log.tau_a).max() > 1e-3  # the controller did work


def test_residual_zero_pressures_are_the_hardware_allocation() -> None:
    """Pressure mode: the zero residual is eq. (17) through ``ChamberLayout.allocate`` and the
    chambers' moments (the hardware loop's chain, written out here)."""
    env = SoftArmEnv("track", residual=True, action="pressures", duration=0.5)
    env.reset(seed=4)
    layout, arm, ref = env.layout, env.arm, env._reference
    # the residual acts on (17) alone (feedback="paper", the env's controller)
    pipe = ControlPipeline(arm, ref, rate_hz=env.rate_hz, blend_time=env.blend_time,
                           controller=PccController(arm, rate_hz=env.rate_hz,
                                                    feedback="paper"))
    plant = PCCPlant(arm, reuse_derivatives=True)  # the env's default step
    assert env.plant.reuse_derivatives
    for k in range(env.n_ticks):
        tick = pipe.tick(k * env.dt, plant.frames())
        p = layout.allocate(tick.tau_a).pressures
        plant.apply(layout.moments(p))
        plant.step(env.dt)
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        assert info["pressures"].tobytes() == p.tobytes()
    assert plant.q.tobytes() == env.plant.q.tobytes()


def test_pressure_action_is_the_chambers_closed_form() -> None:
    """Chamber ``j`` at angle gamma_j exerts ``alpha p (sin gamma_j, -cos gamma_j)`` on its
    segment (the valves' docstring); the default gain is ``tau_max / (p_max - p_min)``."""
    env = SoftArmEnv("reach", action="pressures", duration=0.1)
    env.reset(seed=0)
    arm = env.arm
    g = 9.81
    k, mu, L = arm.stiffnesses, arm.masses, arm.lengths
    tau_max = k * 0.75 * math.pi + g * np.cumsum(mu[::-1])[::-1] * np.cumsum(L[::-1])[::-1]
    p = np.zeros(12)
    p[5] = 1.3  # segment 2, chamber at 90 deg: moment toward +x
    _, _, _, _, info = env.step(p)
    alpha = tau_max[1] / 2.0
    expected = np.zeros(6)
    expected[2] = alpha * 1.3
    np.testing.assert_allclose(info["tau_a"], expected, rtol=1e-14, atol=1e-15)
    _, _, _, _, info = env.step(np.full(12, 5.0))  # beyond p_max: clipped to 2 bar
    np.testing.assert_allclose(info["pressures"], 2.0)


@pytest.mark.parametrize(("arm", "seed"), [(RANGES3, 5), (RANGES3, 6), ("katzschmann2019", 5)])
def test_observation_is_the_plants_state(arm: object, seed: int) -> None:
    """Noise-free: the estimated curvature vectors are the plant's state, the tip is its
    frames' in ``S_0``'s frame, the reward is minus the tip's distance to the target (arms
    hanging, ``S_0`` turned, and a preset standing at the world's frame)."""
    env = SoftArmEnv("reach", arm=arm, duration=0.2)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    R0, p0 = env.arm.base[:3, :3], env.arm.base[:3, 3]
    target = R0 @ obs[15:18] + p0
    bound = np.repeat(moment_bound(env.arm), 2)
    for _ in range(10):
        obs, r, _, _, info = env.step(0.3 * bound * rng.uniform(-1, 1, 6))
    np.testing.assert_allclose(obs[:6], env.plant.q, atol=1e-12)
    tip = env.plant.frames()[-1][:3, 3]
    np.testing.assert_allclose(R0 @ obs[12:15] + p0, tip, atol=1e-14)
    assert r == pytest.approx(-np.linalg.norm(tip - target), abs=1e-14)
    np.testing.assert_allclose(obs[21:24], R0.T @ np.array([0, 0, -1.0]), atol=1e-15)
    assert np.abs(obs[6:12]).max() > 1e-3  # the rates are alive


def test_latency_delays_the_frames_and_noise_has_its_spread() -> None:
    late = SoftArmEnv("reach", latency=3, duration=0.4)
    now = SoftArmEnv("reach", duration=0.4)
    a, _ = _rollout(late, seed=2, n=40)
    b, _ = _rollout(now, seed=2, n=40)
    np.testing.assert_array_equal(a[3:, :6], b[:-3, :6])  # curvatures, 3 ticks late
    np.testing.assert_array_equal(a[:, 15:18], b[:, 15:18])  # the target is not late
    sigma = 2e-3
    noisy = SoftArmEnv("reach", position_noise=sigma, duration=1.0)
    c, _ = _rollout(noisy, seed=2, n=100)
    d, _ = _rollout(SoftArmEnv("reach", duration=1.0), seed=2, n=100)
    err = (c[:, 12:15] - d[:, 12:15]).ravel()
    # the dynamics see the same moments (the policy is open loop): only the tip reads differ
    assert 0.8 * sigma < err.std() < 1.2 * sigma and abs(err.mean()) < 0.3 * sigma


def test_divergence_terminates_with_its_reason() -> None:
    """A soft arm (k = 0.01 N m/rad) pushed at its moment bound; when the plant leaves the
    model's range the episode ends with the reason and the penalty for the steps left."""
    arm = SoftArm(n_segments=2, length=0.2, mass=0.05, stiffness=0.01, damping=1e-4,
                  coordinates="theta_xy")
    env = SoftArmEnv("reach", arm=arm, duration=5.0)
    env.reset(seed=0)
    for _ in range(env.n_ticks):
        _, r, term, trunc, info = env.step(env.action_space.high)
        if term:
            break
    assert term and not trunc and "diverged" in info
    steps_left = env.n_ticks - env._k + 1  # the step that diverged counts
    assert 0 < steps_left < env.n_ticks and r == pytest.approx(-2 * 0.4 * steps_left)
    assert "past 2 pi" in info["diverged"] or "beyond" in info["diverged"]


@pytest.mark.parametrize("seen", [{}, {"position_noise": 1e-3}, {"latency": 1}])
@pytest.mark.parametrize("residual", [False, True])
@pytest.mark.parametrize("where", [(1, 0, 0), (-1, 0, 3)])  # S_1's rotation, the tip
def test_frames_not_finite_end_the_episode_with_that_reason(seen: dict, residual: bool,
                                                            where: tuple) -> None:
    """A NaN in the plant's frames, the tip finite or not, seen directly, through noise or
    late: the episode ends for that reason (not the estimator's, nor the tip's distance),
    the observation left as it was."""
    env = SoftArmEnv("reach", residual=residual, duration=0.5, **seen)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    before = env.step(zero)[0]
    frames = env.plant.frames

    def broken() -> list[np.ndarray]:
        out = frames()
        out[where[0]][where[1:]] = math.nan
        return out

    env.plant.frames = broken
    obs, r, term, trunc, info = env.step(zero)
    assert term and not trunc and info["diverged"] == "the plant's frames are not finite"
    assert np.array_equal(obs, before) and info["tip_error"] == math.inf


def test_bad_arguments_are_refused_up_front() -> None:
    with pytest.raises(InputError, match="task"):
        SoftArmEnv("press")
    with pytest.raises(InputError, match="action"):
        SoftArmEnv(action="torques")
    with pytest.raises(InputError, match=r"segments = \(1, 6\)"):
        SoftArmEnv(arm=ArmRanges())
    with pytest.raises(InputError, match="latency"):
        SoftArmEnv(latency=-1)
    with pytest.raises(InputError, match="valid names"):
        SoftArmEnv(arm="no-such-arm")
    env = SoftArmEnv(duration=0.1)
    with pytest.raises(InputError, match="reset"):
        env.step(np.zeros(6))
    env.reset(seed=0)
    with pytest.raises(ShapeError, match=r"\(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(InputError, match="duration"):
        SoftArmEnv(duration=0.0)
    with pytest.raises(InputError, match=r"plant_method must be one of \('ra34pw2', 'ros2'\)"):
        SoftArmEnv(plant_method="euler")
    # PCCPlant's step options, which the discretized plant would silently ignore
    for name in ("fixed_step", "reuse_derivatives"):
        with pytest.raises(InputError, match=rf"^{name} \(SoftArmEnv's plant_{name}\).*"
                                             r"plant='discretized'"):
            SoftArmEnv(plant="discretized", **{f"plant_{name}": True})
    assert SoftArmEnv(plant="discretized").source.plant == "discretized"  # the default runs


@pytest.mark.parametrize("arm", [RANGES3, "katzschmann2019"])
def test_vector_envs_agree_with_single_envs(arm: object) -> None:
    """The native vector env, gymnasium's Sync and Async vector envs and single envs seeded
    ``seed + i`` give the same observations bit for bit, across an autoreset (random arms,
    and a preset the native env shares between its arms)."""
    kw = dict(task="reach", arm=arm, residual=True, duration=0.05)  # 5 ticks: a reset inside
    n, steps = 3, 8
    rng = np.random.default_rng(0)
    native = SoftArmVectorEnv(n, **kw)
    actions = 0.1 * rng.uniform(-1, 1, (steps,) + native.action_space.shape) \
        * native.single_action_space.high
    runs = {}
    for name, venv in (("native", native),
                       ("registered", gym.make_vec("pcc_pin/Reach-v0", n, "vector_entry_point",
                                                   **{k: kw[k] for k in kw if k != "task"})),
                       ("sync", gym.make_vec("pcc_pin/Reach-v0", n, "sync", arm=arm,
                                             residual=True, duration=0.05)),
                       ("async", gym.vector.AsyncVectorEnv(
                           [lambda: SoftArmEnv(**kw)] * n) if isinstance(arm, str) else None)):
        if venv is None:  # processes cost seconds: once is enough
            continue
        obs, _ = venv.reset(seed=20)
        out = [obs]
        for a in actions:
            obs, r, term, trunc, _ = venv.step(a)
            out.append(obs)
        venv.close()
        runs[name] = np.array(out)
    singles = []
    for i in range(n):
        env = SoftArmEnv(**kw)
        obs, _ = env.reset(seed=20 + i)
        out = [obs]
        done = False
        for a in actions:
            if done:
                obs, _ = env.reset()
                done = False
            else:
                obs, _, term, trunc, _ = env.step(a[i])
                done = term or trunc
            out.append(obs)
        singles.append(out)
    singles = np.array(singles).transpose(1, 0, 2)
    for name, run in runs.items():
        assert run.tobytes() == singles.tobytes(), name


@pytest.mark.parametrize("seed", [0, 1])
def test_track_reference_rates_are_the_paths_derivatives(seed: int) -> None:
    """``dx = J dc`` and ``ddx = J ddc + dJ/dt dc`` of the moving target against central
    differences of its position and velocity (written here), on a random arm."""
    env = SoftArmEnv("track", arm=RANGES3, duration=0.1)
    env.reset(seed=seed)
    ref, h = env._reference, 1e-5
    for t in (0.3, 1.7):
        x, dx, ddx = ref(t)
        np.testing.assert_allclose(dx, (ref(t + h)[0] - ref(t - h)[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(ddx, (ref(t + h)[1] - ref(t - h)[1]) / (2 * h), atol=1e-6)
        assert np.linalg.norm(dx) > 1e-3  # it moves


def test_track_reference_asked_again_is_a_fresh_evaluation() -> None:
    """The moving target asked at a time again (a residual env's second call a tick), after
    another time, or after its arrays were overwritten: the bits of a first evaluation at
    that time, in arrays of the caller's own."""
    arm = SoftArm(n_segments=3, length=0.1, mass=0.1, stiffness=1.0, damping=0.05,
                  coordinates="theta_xy")
    fresh = [Track().draw(np.random.default_rng(4), arm) for _ in range(3)]
    first = fresh[0](0.25)
    for y in fresh[1](0.25):
        y[:] = np.nan  # the caller's arrays: the next answer must not share them
    fresh[2](0.25)
    fresh[2](0.8)
    for ref in fresh[1:]:  # asked again at once; asked again after another time
        for got, want in zip(ref(0.25), first):
            assert got.tobytes() == want.tobytes()
