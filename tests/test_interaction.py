"""Interaction control: the momentum observer, the press-and-slide task, hybrid force control.

Forces are measured on the plant (its PointLoad, its contact record), never by the
controller's own estimate.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcc_pin import load_arm
from pcc_pin.control import feedback as fb
from pcc_pin.control.closed_loop import run_closed_loop
from pcc_pin.control.force_task import press_and_slide
from pcc_pin.control.ik import nearest_reachable
from pcc_pin.control.interaction import HybridForceControl
from pcc_pin.control.observer import ContactDetector, MomentumObserver, ObservedPipeline
from pcc_pin.control.pipeline import ControlPipeline
from pcc_pin.control.press_check import normal_inverse, normal_row
from pcc_pin.control.trajectories import lemniscate_for
from pcc_pin.errors import ContactError, InputError
from pcc_pin.sim import scene as sc
from pcc_pin.sim.forces import PointLoad
from pcc_pin.sim.pcc_plant import PCCPlant
from pcc_pin.studies.grids import ArmRanges, random_arm


def test_observer_estimates_a_tip_force_and_reads_zero_in_free_motion() -> None:
    """A random arm (3-5 segments of the settling issue's ranges) tracks its lemniscate on
    PCCPlant; a 0.2 N force in a random direction is applied at the plant's tip (a
    PointLoad: the model knows nothing of it) from t = 1 s. Before: below 0.02 N; 0.2 s
    after: within 10 % (vector error)."""
    rng = np.random.default_rng(2026)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    d = rng.normal(size=3)
    F = 0.2 * d / np.linalg.norm(d)
    t_on = 1.0
    # 0.25 ms plant steps: at 1 ms the plant's own integration error on this heavy arm (1.5 kg)
    # reads as ~0.05 N (second order: 16x less at 0.25 ms; 0.001 N on the Sec. VI arm at 1 ms)
    plant = PCCPlant(arm, max_step=2.5e-4,
                     loads=[PointLoad(force=lambda t: F * (t >= t_on - 1e-9))])
    ref = lemniscate_for(arm)
    pipe = ObservedPipeline(ControlPipeline(arm, ref, blend_time=0.5))
    run_closed_loop(plant, arm, ref, t_on + 0.25, pipeline=pipe, progress=False)
    rec = pipe.record()
    free = (rec.t > 0.3) & (rec.t < t_on)
    assert np.linalg.norm(rec.force[free], axis=1).max() < 0.02
    after = rec.t >= t_on + 0.2
    err = np.linalg.norm(rec.force[after] - F, axis=1) / 0.2
    assert err.max() < 0.1, err.max()
    assert rec.contact[after].all() and not rec.contact[free].any()


def test_observer_bandwidth_is_a_first_order_lag() -> None:
    """A lateral tip force on an upright arm released straight (no moments): the estimate
    follows ``1 - exp(-K_O t)`` of it (its lateral part: a force along a straight arm's axis
    does no work, so the axial component is unobservable there)."""
    arm = load_arm("katzschmann2019", coordinates="theta_xy")
    f = np.array([0.05, -0.03, 0.0])
    plant = PCCPlant(arm, tip_force=f)
    obs = MomentumObserver(arm, bandwidth=10.0)
    T = 1e-3
    rows = []
    for k in range(301):
        c = plant.q.copy()
        obs.update(k * T, c)
        obs.commanded(np.zeros(arm.nq))
        rows.append(obs.force().copy())
        plant.step(T)
    t = np.arange(301) * T
    # the estimate of step k covers the interval centred on t_{k-1}: its lag is 1.5 T
    expect = (1.0 - np.exp(-10.0 * np.clip(t - 1.5 * T, 0.0, None)))[:, None] * f
    assert np.abs(np.array(rows)[3:, :2] - expect[3:, :2]).max() < 0.02 * np.abs(f).max()


def test_detector_hysteresis() -> None:
    det = ContactDetector(on=0.1, off=0.04)
    seq = [det.update(x) for x in (0.05, 0.11, 0.06, 0.05, 0.03, 0.08, 0.2)]
    assert seq == [False, True, True, True, False, False, True]
    with pytest.raises(InputError):
        ContactDetector(on=0.1, off=0.1)


def test_press_and_slide_path_against_differences() -> None:
    """The task's path: its rates are the central differences of its positions, the slide
    runs at the set speed along the plane, the force profile falls from F to 0."""
    task = press_and_slide((0.3, 0.0, -0.8), (0, 0, 1), (1, 0.0, 0.3), 0.5, distance=0.05,
                           speed=0.01)
    h = 1e-5
    for t in np.linspace(0.0, task.duration, 397):
        p, dp, ddp = task.path(t)
        pp, pm = task.path(t + h)[0], task.path(t - h)[0]
        assert np.allclose((pp - pm) / (2 * h), dp, atol=1e-6)
        assert np.allclose((task.path(t + h)[1] - task.path(t - h)[1]) / (2 * h), ddp,
                           atol=1e-4)
    mid = task.path(5.0)[1]  # approach 1.5 + settle 1 + ramp 0.5: cruising
    assert np.allclose(mid, [0.01, 0.0, 0.0], atol=1e-12)
    assert task.force(0.0) == 0.5 and task.force(task.duration) == 0.0
    end = task.path(task.duration)[0]
    assert np.allclose(end, [0.35, 0.0, -0.8], atol=1e-12)
    slow = press_and_slide((0.3, 0.0, -0.8), (0, 0, 1), (1, 0.0, 0.3), 0.5, distance=0.05,
                           speed=0.01, touch_speed=0.004)
    ts = np.linspace(0.0, slow.duration, 20001)
    z = np.array([slow.path(t)[0][2] for t in ts])
    hit = np.argmax(z <= slow.level)  # the path's first point on the touching level
    assert abs(slow.path(ts[hit])[1][2] + 0.004) < 1e-9  # met at the touch speed
    assert np.all(np.abs([slow.path(t)[1][2] for t in ts[hit:hit + 500]]) <= 0.004 + 1e-12)
    assert np.allclose(slow.path(slow.duration)[0], end, atol=1e-12)
    assert abs(slow.duration - task.duration - (0.002 + 0.005) / 0.004 - 0.5) < 1e-12


def _press_run(coordinates: str, distance: float, duration: float | None = None,
               **gains: float) -> tuple[np.ndarray, np.ndarray, object, object]:
    """The Sec. VI arm pressing 0.5 N on a plane and sliding ``distance`` at 1 cm/s:
    ``(ticks, total normal force from the plant's contact record, task, record)``; ``gains``
    written to the controller's attributes after its construction."""
    arm = load_arm("katzschmann2019-sim", coordinates=coordinates)
    xy = arm.with_coordinates("theta_xy")
    p0, height = np.array([0.3, 0.0, -0.8]), 0.01
    scene = sc.Scene([sc.plane((0.0, 0.0, p0[2] - height - arm.radii[-1]))])
    plant = PCCPlant(arm, scene=scene, record_contacts=True)
    plant.set_state(nearest_reachable(xy, p0)[0], np.zeros(arm.nq))
    task = press_and_slide(p0, (0, 0, 1), (1, 0, 0), 0.5, distance=distance, speed=0.01)
    pipe = HybridForceControl(arm, task)
    for name, v in gains.items():
        setattr(pipe, name, v)
    run_closed_loop(plant, arm, task.path, duration or task.duration, pipeline=pipe,
                    progress=False)
    rec = plant.contact_record.arrays()
    ticks = rec["ticks"]
    F = np.zeros(ticks.size)
    np.add.at(F, np.searchsorted(ticks, rec["time"]), rec["normal_force"])
    assert set(rec["segment"]) <= {arm.n_segments} and set(rec["fraction"]) <= {1.0}
    return ticks, F, task, pipe.record()


def test_press_slide_lift_holds_the_normal_force() -> None:
    """0.5 N held within 5 % while the tip slides 1 cm at 1 cm/s (from the start of its
    speed ramp to the end of the stop: break-away and stopping included), no spike above 2x
    at touch-down or lift-off, the contact ends (the example slides 5 cm)."""
    ticks, F, task, rec = _press_run("theta_xy", 0.01, 6.0)  # the lift starts at 5.5 s
    slide = (ticks >= 2.5) & (ticks <= 2.5 + 1.0 + 0.5)  # approach 1.5 s, settle 1 s
    assert np.abs(F[slide] - 0.5).max() < 0.025, np.abs(F[slide] - 0.5).max()
    assert F.max() < 1.0, F.max()
    assert F[-200:].max() == 0.0  # lifted off
    assert rec.force_mode.any() and not rec.force_mode[-200:].any()


def test_the_link_chain_presses_within_ten_percent(monkeypatch: pytest.MonkeyPatch) -> None:
    """Model != plant: Sec. VI's PCC model pressing its 48-joint ``DiscretizedArm`` on a table
    (``examples/press_and_slide.py --plant discretized``, its slide shortened to 1 cm): the
    plant's summed contact force within 10 % of 0.5 N over the slide, no spike above 2x, the
    contact ended after the lift. (It read 66 % with the chord reading of the bends, whose
    split of a link chain's bends between segments biases the observer.)"""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "press_and_slide", Path(__file__).resolve().parents[1] / "examples" / "press_and_slide.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)  # type: ignore[union-attr]
    monkeypatch.setattr(ex, "DISTANCE", 0.01)
    r = ex.run("theta_xy", "discretized")
    t, F = r["t"], r["F"]
    slide = (t >= r["t_slide"]) & (t <= r["t_end"])
    assert slide.sum() > 1000
    assert np.abs(F[slide] - 0.5).max() < 0.05, np.abs(F[slide] - 0.5).max()
    assert F.max() < 1.0, F.max()
    assert F[-200:].max() == 0.0  # lifted off


def test_both_charts_press_alike() -> None:
    """The phi_theta arm's touch-down gives the theta_xy arm's contact force (the same
    physics, the same curvature-vector law)."""
    a = _press_run("theta_xy", 0.01, 1.1)[1]
    b = _press_run("phi_theta", 0.01, 1.1)[1]
    assert a.max() > 0.05
    assert np.abs(a - b).max() < 1e-6 * a.max()


def test_gains_written_after_construction_are_honoured() -> None:
    """``w_F`` and ``k_I`` written to the controller after its construction drive the force
    law at touch-down, ``k_F`` left to its default ``w_F / K_O`` (module docstring): the
    recorded command ``F_r + F_I + k_F (F_r - F_hat)`` is rebuilt here from the recorded
    estimate with those gains (the ramp from the touch-down estimate, the capped integral;
    where the detector loses the contact, the ramp again from the estimate, the integral
    from zero and held until the contact is back)."""
    w, k_i = 7.0, 3.0
    rec = _press_run("theta_xy", 0.01, 1.1, force_bandwidth=w, force_gain=k_i)[3]
    on = np.flatnonzero(rec.force_mode)
    on = on[:np.argmax(np.append(np.diff(on), 2) > 1) + 1]  # the first contact
    assert on.size > 50
    k_f = w / 50.0  # the observer's default K_O at 1 kHz
    t0 = rec.t[0]
    fn = rec.force[:, 2]  # the plane's normal is +z
    F0, tt0, F_I, touching = fn[on[0]], rec.t[on[0]] - t0, 0.0, True
    for k in on:
        tt = rec.t[k] - t0
        if touching and not rec.contact[k]:
            F0, tt0, F_I = max(fn[k], 0.0), tt, 0.0
        touching = bool(rec.contact[k])
        u = min(max((tt - tt0) / 0.3, 0.0), 1.0)  # the default ramp_time
        F_r = F0 + u ** 3 * (10 - 15 * u + 6 * u * u) * (rec.force_des[k] - F0)
        dt = rec.t[k] - rec.t[k - 1]
        if touching:
            F_I = min(max(F_I + dt * k_i * (F_r - fn[k]), -0.5 * F_r), 0.5 * F_r)
        assert abs(rec.force_cmd[k] - (F_r + F_I + k_f * (F_r - fn[k]))) < 1e-12
    assert abs(F_I) > 1e-4  # the integral acted


def test_an_unmodelled_load_is_tared_not_held_as_contact() -> None:
    """A constant 0.15 N load pushes the Sec. VI arm's tip up from the start (a PointLoad
    the model knows nothing of: what a model error reads as on DiscretizedArm or the rig).
    The detector must not fire in free motion, and the force held on the plane (its contact
    record) is the 0.5 N asked, not 0.5 N minus the load: the controller regulates its
    estimate minus the free-motion baseline."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    p0, height = np.array([0.3, 0.0, -0.8]), 0.01
    scene = sc.Scene([sc.plane((0.0, 0.0, p0[2] - height - arm.radii[-1]))])
    plant = PCCPlant(arm, scene=scene, record_contacts=True,
                     loads=[PointLoad(force=lambda t: np.array([0.0, 0.0, 0.15]))])
    plant.set_state(nearest_reachable(arm, p0)[0], np.zeros(arm.nq))
    task = press_and_slide(p0, (0, 0, 1), (1, 0, 0), 0.5, distance=0.01, speed=0.01)
    pipe = HybridForceControl(arm, task)
    run_closed_loop(plant, arm, task.path, 2.4, pipeline=pipe, progress=False)
    rec = plant.contact_record.arrays()
    ticks = rec["ticks"]
    F = np.zeros(ticks.size)
    np.add.at(F, np.searchsorted(ticks, rec["time"]), rec["normal_force"])
    touch = ticks[np.argmax(F > 0)]
    ir = pipe.record()
    assert not ir.force_mode[ir.t < touch].any()  # no contact before the touch
    held = (ticks >= 2.0) & (ticks <= 2.4)  # the settle phase: ramp over, no slide yet
    assert np.abs(F[held] - 0.5).max() < 0.025, F[held].min()


def test_normal_inverse_bent_straight_and_along_the_axis() -> None:
    """``r^T J^T = n^T`` of the projection (the static force identity) at a random bent
    posture of a random arm and at straight pressed sideways (rank-2 tip Jacobian, where a
    plain inverse of ``J K^-1 J^T`` is singular); along a straight arm's axis: a
    ContactError, not a numpy error. The Jacobian is checked against central differences
    of the tip written here, so the identity is about the arm's motion."""
    rng = np.random.default_rng(23)
    arm = random_arm(rng, ArmRanges(segments=(3, 4))).build(coordinates="theta_xy")
    Kinv = np.linalg.inv(arm.stiffness_matrix())
    c = rng.uniform(-0.6, 0.6, arm.nq)
    J, h = arm.tip_jacobian(c), 1e-6
    Jfd = np.column_stack([(arm.tip(c + h * e) - arm.tip(c - h * e))
                           / (2 * h) for e in np.eye(arm.nq)])
    np.testing.assert_allclose(J, Jfd, atol=1e-7)
    for n in rng.normal(size=(3, 3)):
        n /= np.linalg.norm(n)
        np.testing.assert_allclose(normal_inverse(J, Kinv, n) @ J.T, n, atol=1e-9)
    z = np.zeros(arm.nq)
    axis = arm.tip(z) - arm.base[:3, 3]
    axis /= np.linalg.norm(axis)
    side = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    J0 = arm.tip_jacobian(z)
    assert np.linalg.matrix_rank(J0, tol=1e-9) == 2
    np.testing.assert_allclose(normal_inverse(J0, Kinv, side) @ J0.T, side, atol=1e-9)
    with pytest.raises(ContactError, match="axis"):
        normal_inverse(J0, Kinv, axis)


def test_posture_motion_costs_no_normal_force() -> None:
    """On a random arm (per-segment ``beta / k`` differ, so ``D`` is not proportional to
    ``K``), with the posture moving at ``cd`` without normal tip rate (``J_n cd = 0``: the
    IK's motion in contact), the model's balance ``(C + D) cd + K c + G = A tau' + J^T f``
    taken along ``r`` (``r^T J^T = n^T``) gives the normal contact force ``n . f = -phi``
    whatever the settling controller's ``tau``; without the feed-forward of that motion's
    own damping the arm's damping would take ``r^T (C + D) cd`` of it (the leak the
    feed-forward removes: asserted to be large here)."""
    rng = np.random.default_rng(20261224)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    assert np.ptp(arm.dampings / arm.stiffnesses) > 0.02
    p0 = arm.frames(rng.uniform(-0.5, 0.5, arm.nq))[-1][:3, 3]
    task = press_and_slide(p0, rng.normal(size=3), rng.normal(size=3), 0.5)
    pipe = HybridForceControl(arm, task)
    n = task.normal
    c = rng.uniform(-0.6, 0.6, arm.nq)
    s = arm.evaluate(c, np.zeros(arm.nq))
    Jn = n @ s.J
    dc = rng.normal(scale=0.1, size=arm.nq)
    dc -= Jn * (Jn @ dc) / (Jn @ Jn)  # no normal tip rate
    tau, phi = rng.normal(size=arm.nq), -0.5
    s = arm.evaluate(c, dc)
    r = normal_row(s.J, s.D, s.B, n, pipe.observer.bandwidth)
    balance = (s.C + s.D) @ dc + s.K @ c + s.G
    for ff, want in ((dc, -phi), (np.zeros(arm.nq), -phi + r @ ((s.C + s.D) @ dc))):
        u = s.A @ pipe._split(c, dc, ff, tau, phi, np.inf)
        assert abs(r @ (balance - u) - want) < 1e-9 * (1 + abs(want))
    assert abs(r @ ((s.C + s.D) @ dc)) > 0.05  # N: 10 % of the set point


def test_free_loop_keeps_its_margin_with_the_velocity_filter() -> None:
    """The default estimator's low-pass (``velocity_cutoff``: 100 Hz at 1 kHz) leaves the
    settling controller's sampled free loop stable (its exact linear map, the filter's
    state included) on random arms of the settling ranges, its margin within 1e-4 of the
    raw differences'."""
    from pcc_pin.control.controller import PccController
    from pcc_pin.control.interaction import velocity_cutoff
    from pcc_pin.control.stability import LoopModel

    rng = np.random.default_rng(1798124326)
    for _ in range(3):
        arm = random_arm(rng, ArmRanges(segments=(2, 6))).build(coordinates="theta_xy")
        ctl = PccController(arm)
        ti = ctl.integral and ctl.integral.integral_time
        raw, cut = (LoopModel(arm, 1000.0, cutoff_hz=fc).with_extra(ctl.law, ti)
                    .margin(ctl.kp, ctl.kd) for fc in (None, velocity_cutoff(1000.0)))
        assert cut < 1.0 and abs(cut - raw) < 1e-4, (raw, cut)


def _press_script(monkeypatch: pytest.MonkeyPatch):  # noqa: ANN202
    """``scripts/press_random_arms.py`` as a module."""
    import importlib.util
    import sys
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "press_random_arms",
        Path(__file__).resolve().parents[1] / "scripts" / "press_random_arms.py")
    pr = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, pr)  # its dataclass looks its module up
    spec.loader.exec_module(pr)  # type: ignore[union-attr]
    return pr


def test_the_body_check_from_the_runs_start_tells_a_body_that_stays_off_the_plane(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``scripts/press_random_arms.py``'s seed 1 arm 5 (6 segments): the plan's postures (where
    the IK's null space relaxes to) put segment 4's end 7.2 mm into the plane, so the check on
    them refuses; followed from the run's start (``start``) the IK's postures keep the body off
    it, the check passes, and the run on the plant (the judge: its contact record) touches
    with the tip's ball alone and presses stably. Seed 2 arm 0, whose run pressed 9.7 N on
    segment 5 (measured without the check), is refused from its start too."""
    pr = _press_script(monkeypatch)
    d = pr.draw(1, 5)
    with pytest.raises(ContactError, match="segment 4"):
        HybridForceControl(d.arm, d.task).check_reference(d.task.duration)
    result, _, _ = pr.press(d)  # HybridForceControl(..., start=d.c0)
    assert result == "ran", result
    rec = d.plant.contact_record.arrays()
    assert set(rec["segment"].tolist()) == {6} and np.all(rec["fraction"] == 1.0)
    assert pr.verdict(*pr.plant_force(d.plant), t_slide=d.t_slide)[0] == "stable"
    d = pr.draw(2, 0)
    with pytest.raises(ContactError, match="segment 5"):
        HybridForceControl(d.arm, d.task, start=d.c0).check_reference(d.task.duration)


def test_random_arms_press_stably_or_are_refused_before_the_run(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Random arms of the settling issue's ranges (``scripts/press_random_arms.py``'s draws,
    seed 1798134361 taken from the clock, the slide shortened to 1 cm), from arm 0 on until
    two have pressed: each has no press to test (arm 1: in each of its postures the task
    leaves its reach), or is refused before its first tick by a named check (arm 0: the arm
    stiffer along the normal than the contact), or it presses stably as the script
    defines it (``verdict``): no divergence, the plant's normal force below 3x the set point
    throughout (touch-down included), within 10 % of it after the touch-down has settled and
    at every control tick of the slide (arm 3 fluttered there at 0.1-0.96 N with the contact
    mode under-damped), lifted off at the end; the tip within 3 mm of the plan along the
    slide and within 1 mm at its end."""
    pr = _press_script(monkeypatch)
    pressed = []
    for i in range(8):
        d = pr.draw(1798134361, i, distance=0.01)
        if d.plant is None:  # no posture drawn had a press to test (the script's "invalid")
            continue
        result, pipe, log = pr.press(d)
        if result.startswith("refused"):
            assert len(pipe.record().t) == 0 and log is None, result
            continue
        assert result == "ran", result
        ticks, F = pr.plant_force(d.plant)
        v = pr.verdict(ticks, F, 0.01, d.t_slide)
        assert v[0] == "stable", (i, v)
        # the tip slides with the plan (the IK's own-rate damping, the friction's
        # feed-forward): before, it stuck and overran it by 4.2-5.7 mm
        t, tip = np.asarray(log.t), np.asarray(log.tip)
        k0, k1 = np.searchsorted(t, [d.t_slide, d.t_slide + 1.5])
        p0, p1 = (d.task.path(x)[0] for x in (t[k0], t[k1]))
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        plan = np.array([d.task.path(x)[0] @ u for x in t[k0:k1 + 1]])
        lag = (tip[k0:k1 + 1] - tip[k0]) @ u - (plan - plan[0])
        assert np.abs(lag).max() < 3e-3 and abs(lag[-1]) < 1e-3, (i, lag.min(), lag.max())
        pressed.append(i)
        if len(pressed) == 2:
            break
    assert len(pressed) == 2, pressed


def test_a_slow_touch_down_is_not_taken_into_the_free_motion_tare() -> None:
    """Sec. VI's arm touching a plane at 1 mm/s (``touch_speed``): the contact force rises
    below the detector's threshold for a while, and a tare still following then would take it
    as the free reading (measured with the tare following until detection: 0.551 N held,
    10 % high). The plant's own normal force (its contact record, the judge) holds the set
    point 0.8 s into the press within 1 %."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    p0, height = np.array([0.3, 0.0, -0.8]), 0.01
    scene = sc.Scene([sc.plane((0.0, 0.0, p0[2] - height - arm.radii[-1]))])
    plant = PCCPlant(arm, scene=scene, record_contacts=True)
    plant.set_state(nearest_reachable(arm, p0)[0], np.zeros(arm.nq))
    v_t, depth = 1e-3, 1e-3
    task = press_and_slide(p0, (0, 0, 1), (1, 0, 0), 0.5, distance=0.01, touch_speed=v_t,
                           depth=depth)
    t_press = 1.5 + (0.5 * v_t + depth) / v_t + 0.5  # approach, cruise, its ramp (defaults)
    run_closed_loop(plant, arm, task.path, t_press + 0.8, pipeline=HybridForceControl(arm, task),
                    progress=False)
    rec = plant.contact_record.arrays()
    ticks = rec["ticks"]
    F = np.zeros(ticks.size)
    np.add.at(F, np.searchsorted(ticks, rec["time"]), rec["normal_force"])
    assert rec["time"][0] < t_press - 1.0  # the touch came well before the press
    assert np.abs(F[ticks > t_press + 0.6] - 0.5).max() < 0.005


def test_the_settling_integral_is_held_in_contact(monkeypatch: pytest.MonkeyPatch) -> None:
    """Static friction holds the tip in a press, so the settling controller's integral would
    wind up on the part of its error the tip cannot remove (``control/contact_mode.py``, the
    press's stored load): in force mode it stays at its value of the touch-down tick, within
    one tick's increment (``T / tau_I`` of its bound, ``INTEGRAL_SHARE`` x ``|K c_d| + |G(c)|
    + 0.1 diag K``, the bound written here from the model), read after every step of Sec.
    VI's press up to 2.8 s; with the hold removed the same run moves it by more than 10x."""
    arm = load_arm("katzschmann2019-sim", coordinates="theta_xy")
    p0, height = np.array([0.3, 0.0, -0.8]), 0.01

    def run() -> tuple[np.ndarray, np.ndarray, float]:
        scene = sc.Scene([sc.plane((0.0, 0.0, p0[2] - height - arm.radii[-1]))])
        plant = PCCPlant(arm, scene=scene)
        plant.set_state(nearest_reachable(arm, p0)[0], np.zeros(arm.nq))
        task = press_and_slide(p0, (0, 0, 1), (1, 0, 0), 0.5, distance=0.01)
        pipe = HybridForceControl(arm, task)
        ctl, seen = pipe.controller, []
        step = ctl.torque_curvature

        def recorded(c, dc, c_d, dc_d, ddc_d):  # noqa: ANN001, ANN202
            tau = step(c, dc, c_d, dc_d, ddc_d)
            limit = fb.INTEGRAL_SHARE * (np.abs(K @ c_d) + np.abs(arm.evaluate(c).G)
                                         + 0.1 * np.diag(K))
            seen.append((ctl.integral.d, limit))
            return tau

        monkeypatch.setattr(ctl, "torque_curvature", recorded)
        run_closed_loop(plant, arm, task.path, 2.8, pipeline=pipe, progress=False)
        mode = pipe.record().force_mode
        d = np.array([s[0] for s in seen])
        bound = ctl.integral.period / ctl.integral.integral_time * max(s[1].max() for s in seen)
        return d, mode, bound

    K = arm.stiffness_matrix()
    d, mode, bound = run()
    k0 = int(np.argmax(mode))
    assert mode[k0:].all() and k0 > 0  # touched once, in force mode to the run's end
    assert np.abs(d[k0:] - d[k0]).max() <= bound * (1 + 1e-9), (np.abs(d[k0:] - d[k0]).max(),
                                                                  bound)
    monkeypatch.setattr(fb.IntegralAction, "hold", lambda self, value: None)
    d, mode, bound = run()
    assert np.abs(d[k0:] - d[k0]).max() > 10 * bound, (np.abs(d[k0:] - d[k0]).max(), bound)
