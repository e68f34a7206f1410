"""Estimator, controller (17), CLIK and the closed loop on simulated plants."""

import math

import numpy as np
import pytest
from conftest import chain

from pcc_pin import PccPinError, SoftArm, load_arm
from pcc_pin.control.closed_loop import Log, run_closed_loop
from pcc_pin.control.controller import PccController
from pcc_pin.control.estimation import ConfigurationEstimator, estimate_configuration
from pcc_pin.control.ik import TipIK
from pcc_pin.control.metrics import segment_rms
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.trajectories import lemniscate, posture_reference
from pcc_pin.errors import DivergenceError, InputError, NonFiniteError, ParameterError, ShapeError
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant

RNG = np.random.default_rng(3)


def test_estimator_inverts_forward_kinematics():
    lengths = [0.1, 0.2, 0.15]
    for _ in range(50):
        q = np.empty(6)
        q[0::2] = RNG.uniform(-math.pi, math.pi, 3)
        q[1::2] = RNG.uniform(1e-3, math.pi - 1e-3, 3)
        frames = chain(q, lengths, np.eye(4))  # the test's own arcs
        est = estimate_configuration(frames)
        assert np.allclose(est[1::2], q[1::2], atol=1e-9)
        dphi = (est[0::2] - q[0::2] + math.pi) % (2 * math.pi) - math.pi
        assert np.abs(dphi).max() < 1e-7
        xy = estimate_configuration(frames, "theta_xy")
        assert np.allclose(xy[0::2], q[1::2] * np.cos(q[0::2]), atol=1e-9)
        assert np.allclose(xy[1::2], q[1::2] * np.sin(q[0::2]), atol=1e-9)


def test_estimator_is_continuous_through_straight():
    """A segment swinging through straight in a fixed plane: theta changes sign, phi holds."""
    est = ConfigurationEstimator(2, cutoff_hz=None)
    t = np.linspace(0.1, 0.1 + 2 * math.pi, 2001)  # starts bent: phi is defined
    qs = []
    for tk in t:
        q = np.array([0.7, 0.8 * math.sin(tk), -2.0, 0.5 * math.cos(tk)])
        qs.append(est.update(tk, chain(q, [0.1, 0.1], np.eye(4)))[0])
    qs = np.array(qs)
    jumps = np.abs(np.diff(qs, axis=0)).max(axis=0)
    assert jumps.max() < 0.01  # no pi or 2 pi jumps anywhere
    # the estimate is the same shape under one continuous name: phi fixed, theta signed
    assert np.allclose(qs[:, 1], 0.8 * np.sin(t) * np.sign(qs[10, 1] / 0.8 / np.sin(t[10])),
                       atol=1e-7)
    assert np.ptp(qs[:, 0]) < 1e-6 and np.ptp(qs[:, 2]) < 1e-6


@pytest.mark.parametrize("coordinates", ["theta_xy", "phi_theta"])
def test_estimator_cutoff_zero_is_raw_differences(coordinates):
    """``cutoff_hz=0`` (the TOML's "raw differences") gives the curvature vectors' backward
    differences, written here from the closed-form arcs; a negative cutoff is refused."""
    rng = np.random.default_rng(2026)
    n = 4
    est = ConfigurationEstimator(n, coordinates, cutoff_hz=0.0)
    lengths = rng.uniform(0.05, 0.3, n)
    t = np.cumsum(rng.uniform(1e-3, 1e-2, 6))
    qs = [np.ravel([(rng.uniform(-3, 3), rng.uniform(0.1, 1.5)) for _ in range(n)])
          for _ in t]
    for tk, q in zip(t, qs):
        est.update(tk, chain(q, lengths, np.eye(4)))
    c = [np.ravel([(q[2 * i + 1] * math.cos(q[2 * i]), q[2 * i + 1] * math.sin(q[2 * i]))
                   for i in range(n)]) for q in qs[-2:]]
    assert np.allclose(est.dc, (c[1] - c[0]) / (t[-1] - t[-2]), rtol=1e-9, atol=1e-9)
    with pytest.raises(ParameterError, match="cutoff_hz"):
        ConfigurationEstimator(n, coordinates, cutoff_hz=-1.0)


def constant(q):
    q = np.asarray(q, float)
    return lambda t: (q, np.zeros_like(q), np.zeros_like(q))


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_controller_drives_pcc_plant_to_a_constant_target(coordinates):
    arm = load_arm("katzschmann2019", coordinates=coordinates)
    q_star = np.array([0.5, 0.3, -0.5, 0.4, 1.0, 0.2])
    if coordinates == "theta_xy":
        q_star = np.ravel([[t * math.cos(p), t * math.sin(p)] for p, t in q_star.reshape(3, 2)])
    # moderate gains on every coordinate: (23) leaves theta to the arm's light damping
    ctrl = PccController(arm, kp=np.full(6, 0.5), kd=np.full(6, 0.02))
    pipe = ControlPipeline(arm, constant(q_star), controller=ctrl)
    log = run_closed_loop(PCCPlant(arm), arm, None, duration=3.0, pipeline=pipe, progress=False)
    frames_star = arm.frames(q_star)
    assert np.linalg.norm(log.tip[-1] - frames_star[-1][:3, 3]) < 1e-4
    assert np.abs(log.q[-1] - q_star).max() < 1e-3


def test_controller_tracks_the_posture_trajectory_on_pcc_plant():
    arm = load_arm("katzschmann2019")
    log = run_closed_loop(PCCPlant(arm), arm, posture_reference, duration=4.0, progress=False)
    rms = segment_rms(log, after=2.0)
    assert np.all(rms < 0.02), rms  # rad; the feed-forward is exact on this plant


def test_tip_tracking_on_pcc_plant_converges():
    arm = load_arm("katzschmann2019-sim")
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, duration=8.0, progress=False)
    late = log.window(6.0)
    assert np.sqrt(np.mean(log.tip_error[late] ** 2)) < 2e-3
    assert np.all(np.isfinite(log.q))


class Overdamped:
    """A third-party plant: c qd = A tau - K q - G(q), in curvature-vector coordinates."""

    def __init__(self, arm, c=0.05):
        self.arm = arm.replace(coordinates="theta_xy")
        self.n_segments = arm.n_segments
        self.c = c
        self.reset()

    def reset(self):
        self.q = np.zeros(self.arm.nq)
        self.tau = np.zeros(self.arm.nq)
        self.time = 0.0

    def frames(self):
        return self.arm.frames(self.q)

    def apply(self, tau_a):
        self.tau = np.array(tau_a, float)

    def step(self, dt):
        a = self.arm
        f = (a.actuation_matrix(self.q) @ self.tau - a.stiffness_matrix() @ self.q
             - a.gravity(self.q))
        self.q = self.q + dt * f / self.c
        self.time += dt


def test_loop_accepts_a_minimal_third_party_plant(tmp_path):
    arm = load_arm("katzschmann2019")
    plant = Overdamped(arm)
    ref = constant([0.3, 0.2, 0.3, 0.2, 0.3, 0.2])
    # (17) alone: the modal law damps the model's inertial modes, which this plant lacks (in
    # it every direction is quasi-static, and the added damping breaks (QS) at 200 Hz)
    pipe = ControlPipeline(arm, ref, rate_hz=200,
                           controller=PccController(arm, rate_hz=200, feedback="paper"))
    log = run_closed_loop(plant, arm, ref, duration=0.5, rate_hz=200, pipeline=pipe,
                          progress=False)
    assert log.q.shape == (100, 6) and log.tip.shape == (100, 3) and log.tau_a.shape == (100, 6)
    assert np.all(np.isfinite(log.tau_a))
    back = Log.load(log.save(tmp_path / "log.npz"))
    assert np.array_equal(back.tip, log.tip) and back.n_segments == 3


class NaNFrames(Overdamped):
    def frames(self):
        f = super().frames()
        if self.time > 0.05:
            f[2] = f[2] * np.nan
        return f


def test_nan_frames_stop_the_loop_with_a_clear_error():
    arm = load_arm("katzschmann2019")
    with pytest.raises(NonFiniteError, match="frames") as info:
        run_closed_loop(NaNFrames(arm), arm, constant(np.full(6, 0.2)), duration=0.5,
                        rate_hz=100, progress=False)
    assert info.value.log.t.size >= 5  # what ran before is kept


def test_a_plant_with_another_base_is_refused():
    arm = load_arm("katzschmann2019")
    plant = PCCPlant(SoftArm(3, 0.11, 0.15, 0.626, 0.029, base=hanging_base()))
    with pytest.raises(InputError, match="S_0"):
        run_closed_loop(plant, arm, constant(np.zeros(6)), duration=0.01, progress=False)


def test_bad_references_and_shapes():
    arm = load_arm("katzschmann2019")
    plant = PCCPlant(arm)
    with pytest.raises(ShapeError, match="shape"):
        run_closed_loop(plant, arm, lambda t: (np.zeros(4),) * 3, duration=0.01, progress=False)
    with pytest.raises(InputError, match="segments"):
        run_closed_loop(PCCPlant(SoftArm(2, 0.1, 0.1)), arm, constant(np.zeros(6)),
                        duration=0.01, progress=False)
    with pytest.raises(ShapeError):
        estimate_configuration(np.zeros((3, 3, 3)))
    with pytest.raises(PccPinError):
        run_closed_loop(plant, arm, constant(np.zeros(6)), duration=-1.0, progress=False)


def test_divergence_is_caught():
    arm = load_arm("katzschmann2019")
    with pytest.raises(DivergenceError, match="diverged at t"):
        run_closed_loop(PCCPlant(arm), arm, constant(np.full(6, 0.3)), duration=1.0,
                        progress=False, max_moment=0.01)


def test_online_phi_theta_conversions_match_a_known_path():
    """phi(t), theta(t) -> c(t) by the formula; the chart's regularised rates and
    accelerations come back (to (eps/theta)^2)."""
    from pcc_pin.model.charts import PhiThetaChart

    t, h = 0.7, 1e-4

    def path(t):
        return np.array([0.3 + 0.5 * t * t, 0.4 * np.sin(t) + 0.2])

    def c(t):
        p, th = path(t)
        return th * np.array([np.cos(p), np.sin(p)])

    q = path(t)
    dq = (path(t + h) - path(t - h)) / (2 * h)
    ddq = (path(t + h) - 2 * path(t) + path(t - h)) / h**2
    dc = (c(t + h) - c(t - h)) / (2 * h)
    ddc = (c(t + h) - 2 * c(t) + c(t - h)) / h**2
    back, dback, ddback = PhiThetaChart().from_curvature(c(t), dc, ddc, previous=q + 0.01)
    assert np.allclose(back, q, atol=1e-12)
    assert np.allclose(dback, dq, atol=1e-6)
    assert np.allclose(ddback, ddq, atol=1e-4)


@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_pcc_plant_energy_behaves(damping):
    """Unactuated, from a bent state: with damping the energy never rises; without, the
    semi-implicit step (trapezoidal springs, explicit Coriolis) only loses a little of it."""
    arm = SoftArm(2, 0.2, 0.2, 1.0, damping, base=hanging_base())
    plant = PCCPlant(arm)
    plant.set_state(np.array([0.4, 0.2, -0.3, 0.5]), np.array([0.5, 0.0, 0.0, -1.0]))
    rest = PCCPlant(arm)
    e_rest = rest.energy()  # hanging straight at rest: the minimum
    energies = [plant.energy()]
    for _ in range(1000):
        plant.step(1e-3)
        energies.append(plant.energy())
    e = np.array(energies) - e_rest
    assert e.min() > -1e-9
    if damping:
        assert np.all(np.diff(e) <= 1e-9 * e[0]) and e[-1] < 0.8 * e[0]
    else:
        assert e[-1] > 0.9 * e[0]  # 1 s of undamped swinging keeps > 90 % of it


def test_estimator_differentiates_on_the_frame_stamps():
    """Motion capture at 100 Hz, loop at 1 kHz: frames repeat for ten ticks. The tip velocity
    must come from the frames' own times, not jump tenfold on each new frame."""
    from pcc_pin.control.estimation import ConfigurationEstimator

    est = ConfigurationEstimator(1)
    v = 0.3  # theta rate [rad/s]
    speeds = []
    for k in range(200):
        t_frame = 0.01 * (k // 10)  # a new frame every tenth tick
        q = np.array([0.2, 0.5 + v * t_frame])
        est.update(t_frame, chain(q, [0.2], np.eye(4)))
        speeds.append(np.linalg.norm(est.tip_velocity))
    h = 1e-6
    want = np.linalg.norm((chain(np.array([0.2, 0.5 + v * (1.0 + h)]), [0.2], np.eye(4))[-1]
                           - chain(np.array([0.2, 0.5 + v * (1.0 - h)]), [0.2], np.eye(4))[-1])
                          [:3, 3]) / (2 * h)
    assert max(speeds[20:]) < 1.1 * want and min(speeds[20:]) > 0.8 * want


def test_estimator_reads_the_bend_through_twist():
    """Arcs whose ends are also turned about their own axis (z) by psi: the estimate is the
    arc's curvature exactly and psi is reported; log3 of the relative rotation would mix the
    twist into the bend."""
    import pinocchio as pin
    from conftest import arc_transform, rz

    from pcc_pin.control.estimation import curvature_from_frames, twist_from_frames

    rng = np.random.default_rng(8)
    for _ in range(20):
        q = np.empty(6)
        q[0::2], q[1::2] = rng.uniform(-np.pi, np.pi, 3), rng.uniform(1e-3, 2.5, 3)
        psi = rng.uniform(-1.0, 1.0, 3)
        frames, T = [np.eye(4)], np.eye(4)
        for i in range(3):
            twist = np.eye(4)
            twist[:3, :3] = rz(psi[i])
            T = T @ arc_transform(q[2 * i], q[2 * i + 1], 0.1) @ twist
            frames.append(T.copy())
        c = curvature_from_frames(frames)
        want = np.ravel([[t * np.cos(p), t * np.sin(p)] for p, t in q.reshape(3, 2)])
        np.testing.assert_allclose(c, want, atol=1e-9)
        np.testing.assert_allclose(twist_from_frames(frames), psi, atol=1e-9)
        w = pin.log3(frames[0][:3, :3].T @ frames[1][:3, :3])
        assert abs(w[1] - want[0]) + abs(-w[0] - want[1]) > 1e-3 * abs(psi[0])
    # the end rotations' reading (positions=True reads the bends in the untwisted arcs' frames)
    est = ConfigurationEstimator(3, "theta_xy", positions=False)
    est.update(0.0, frames)
    np.testing.assert_allclose(est.c, want, atol=1e-9)
    np.testing.assert_allclose(est.twist, psi, atol=1e-9)


def _ik_run(ik, duration: float, dt: float = 0.01) -> dict[int, np.ndarray]:
    """The IK alone on the lemniscate, the 'measured' tip off the model's by a bend-dependent
    2 mm (a mismatched plant): its c_d every 10 s."""
    from pcc_pin.control.trajectories import blend

    arm = ik.arm
    ref = blend(lemniscate, arm.tip(np.zeros(arm.nq)), 5.0)
    snaps = {}
    for k in range(int(round(duration / dt)) + 1):
        t = k * dt
        tip = arm.tip(ik.c) + 0.002 * np.array([np.sin(ik.c[0]), 0.0, 0.0])
        ik.update(dt, tip, *ref(t))
        assert np.hypot(ik.c[0::2], ik.c[1::2]).max() <= ik.theta_max + 1e-12
        if k % int(round(10 / dt)) == 0:
            snaps[round(t)] = ik.c.copy()
    return snaps


def test_ik_does_not_drift_along_the_redundancy():
    """Without the null-space pull toward rest, the configuration creeps every period (the
    issue's 48-joint arm: segment 2 from 0.87 to 1.10 rad); with it, it settles."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    free = _ik_run(TipIK(arm, rest_stiffness=0.0), 50.0)
    theta2 = {t: float(np.hypot(*c[2:4])) for t, c in free.items()}
    assert theta2[50] - theta2[10] > 0.4
    held = _ik_run(TipIK(arm), 50.0)
    assert np.abs(held[50] - held[40]).max() < 0.5 * np.abs(held[20] - held[10]).max()


def test_ik_keeps_the_curvature_limit_and_the_reach_is_checked():
    from pcc_pin.control.ik import check_reach

    arm = load_arm("katzschmann2019-sim", coordinates="phi_theta")
    near_base = arm.base[:3, 3] + np.array([0.05, 0.0, -0.1])  # needs the arm curled up
    ik = TipIK(arm, theta_max=1.2)
    for _ in range(3000):
        ik.update(1e-3, arm.tip(ik.q), near_base, np.zeros(3), np.zeros(3))
    c = arm.chart.to_curvature(ik.q)
    assert np.hypot(c[0::2], c[1::2]).max() <= 1.2 + 1e-12
    with pytest.raises(InputError, match=r"out of reach at t = 0.00 s: .* the arm reaches 1 m"):
        check_reach(arm, lambda t: (arm.base[:3, 3] + [0, 0, -1.5], np.zeros(3), np.zeros(3)),
                    1.0)
    with pytest.raises(InputError, match=r"at t = 0.50 s: .*nearest tip the arm reaches with "
                                         r"\|theta_i\| <= 1.2 rad"):
        check_reach(arm, lambda t: (lemniscate(t)[0] if t < 0.49 else near_base,
                                    np.zeros(3), np.zeros(3)), 1.0, theta_max=1.2)
    check_reach(arm, lemniscate, 20.0)  # (22) is within reach of its own arm


def test_configuration_references_beyond_the_limit_are_refused_before_the_run():
    arm = load_arm("katzschmann2019")
    bent = np.array([0.0, 0.3, 0.0, 2.5, 0.0, 0.3])
    with pytest.raises(InputError, match="bends segment 2 to 2.5 rad at t = 0.00 s"):
        run_closed_loop(PCCPlant(arm), arm, constant(bent), duration=0.5, progress=False)


class FixedMoments:
    """A pipeline of its own (only ``tick``): zero moments, the measured tip."""

    def __init__(self, arm):
        from pcc_pin.control.pipeline import Tick

        self.arm, self.Tick = arm, Tick

    def tick(self, t, frames):
        z = np.zeros(self.arm.nq)
        tip = np.asarray(frames[-1])[:3, 3]
        return self.Tick(z, z, z, z, z, tip, tip, z)


def test_any_object_with_tick_runs_as_the_pipeline():
    """run_closed_loop asks a pipeline only for tick(t, frames); the rate and reference checks
    and the divergence diagnosis apply where it has the package's controller and IK."""
    arm = load_arm("katzschmann2019")
    log = run_closed_loop(PCCPlant(arm), arm, None, 0.05, pipeline=FixedMoments(arm),
                          progress=False)
    assert log.t.size == 50
    with pytest.raises(DivergenceError, match="not a PccController pipeline"):
        run_closed_loop(PCCPlant(arm), arm, None, 0.05, pipeline=FixedMoments(arm),
                        progress=False, max_tip_distance=0.01)
