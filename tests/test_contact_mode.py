"""The contact mode's damping direction (control.contact_mode) on a random arm: against the
projection and the mass matrix built here, and the contact law's slope by differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pcc_pin.control.contact_mode import (
    FRICTION_CREEP,
    approach_posture,
    drive_damping,
    friction_feed_forward,
    mode_damping,
    mode_direction,
    mode_touch_speed,
    planned_touch_speed,
    touch_speed,
)
from pcc_pin.control.controller import PccController
from pcc_pin.control.force_task import press_and_slide
from pcc_pin.control.ik import TipIK
from pcc_pin.control.press_check import (
    check_normal_stiffness,
    contact_stiffness,
    normal_inverse,
)
from pcc_pin.errors import ContactError
from pcc_pin.sim.contact import ContactModel
from pcc_pin.studies.grids import ArmRanges, random_arm


def test_mode_direction_is_the_projections_free_direction_and_spares_the_tip() -> None:
    """At a random bent posture of a random arm, for a random normal: ``w`` (rebuilt from
    ``g``) is the direction the projected closed loop ``P S`` does not resist (``P`` from
    ``normal_inverse`` here), with ``J_n w = 1``; ``g`` gives the tip no normal acceleration
    (``J_n B^-1 g = 0``) and is a unit damping in the force law's normal row ``r^T``
    (``r^T g = 1``); ``m_w`` is the arm's inertia along ``w`` and above the tip's own
    ``(J_n B^-1 J_n^T)^-1``."""
    rng = np.random.default_rng(1798143000)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    c = rng.uniform(-0.6, 0.6, arm.nq)
    s = arm.evaluate(c, np.zeros(arm.nq))
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    Jn = n @ s.J
    S = PccController(arm).joint_stiffness(c)
    r = normal_inverse(s.J, np.linalg.inv(arm.stiffness_matrix()), n)
    g, m_w, lam = mode_direction(s.B, Jn, S, r)
    P = np.eye(arm.nq) - np.outer(Jn, r)
    _, sv, Vt = np.linalg.svd(P @ S)
    w = Vt[-1] / (Jn @ Vt[-1])  # the null direction of P S, J_n w = 1
    assert sv[-1] < 1e-9 * sv[0]
    acc = np.linalg.solve(s.B, g)  # the posture's acceleration per unit of the force
    assert abs(Jn @ acc) < 1e-9 * np.abs(Jn) @ np.abs(acc)
    assert abs(r @ g - 1.0) < 1e-9  # a unit tip damping in the force law's normal row
    assert abs(m_w - w @ s.B @ w) < 1e-9 * m_w
    assert abs(lam - 1.0 / (Jn @ np.linalg.inv(s.B) @ Jn)) < 1e-9 * lam
    assert m_w > lam


def test_contact_stiffness_is_the_laws_slope_and_damping_reaches_critical() -> None:
    """``k_c`` is ``dF/ddelta`` of ``F = k delta^e`` (central differences at the penetration
    that gives the force); ``mode_damping`` tops the damping up to ``2 sqrt(k_c m)`` and
    adds nothing to a mode already past it."""
    model = ContactModel.for_weight(3.0, 0.01)
    F = 0.5
    d0, h = (F / model.stiffness) ** (1.0 / model.exponent), 1e-9
    slope = model.stiffness * ((d0 + h) ** model.exponent - (d0 - h) ** model.exponent) / (2 * h)
    k_c = contact_stiffness(model, F)
    assert abs(k_c - slope) < 1e-6 * slope
    m = 0.4
    assert abs(mode_damping(k_c, m, 3.0) + 3.0 - 2.0 * np.sqrt(k_c * m)) < 1e-9
    assert mode_damping(k_c, m, 3.0 * np.sqrt(k_c * m)) == 0.0


def test_touch_speed_peaks_at_the_asked_force() -> None:
    """A mass meeting the undissipated Hertz law at :func:`touch_speed` peaks at the asked
    force: the impact integrated here (semi-implicit Euler, 1 us) against the closed form; a
    faster touch-down peaks higher, as ``v^(2e/(e+1))``."""
    law = ContactModel(stiffness=2.0e5, dissipation=0.0)
    m, F = 0.8, 0.5

    def peak(v: float) -> float:
        x, dx, top, dt = 0.0, v, 0.0, 1e-6
        while dx > 0.0 or x > 0.0:
            f = law.stiffness * max(x, 0.0) ** law.exponent
            top = max(top, f)
            dx -= f / m * dt
            x += dx * dt
            if x < 0.0:
                break
        return top

    for ratio in (1.0, 2.0):
        v = touch_speed(law, F, m, ratio)
        assert abs(peak(v) - ratio * F) < 2e-3 * ratio * F
    v1 = touch_speed(law, F, m)
    assert abs(peak(3.0 * v1) / F - 3.0 ** (2 * 1.5 / 2.5)) < 1e-2


def test_touch_speed_with_a_drive_bounds_the_peak() -> None:
    """A mass driven against a damper at the touch speed (the drive ``d v`` held on after the
    touch, as the settling controller's feed-forward of the arm's own damping is until the
    detector switches) meeting the undissipated Hertz law, integrated here (semi-implicit
    Euler): the peak stays at or below the asked force whatever the damping (the energy bound),
    reaches it without damping, and is at least the drive ``d v`` (where the force creeps up to
    it); without the damping in the speed, a damping-dominated touch-down peaks at ``d v``,
    here ~2x the asked force (seed 1798155996 arm 1's mechanism)."""
    law = ContactModel(stiffness=2.0e5, dissipation=0.0)
    F = 0.5
    k_c = contact_stiffness(law, F)

    def peak(m: float, d: float, v: float) -> float:
        x, dx, top = 0.0, v, 0.0
        dt = min(m / d if d else 1.0, math.sqrt(m / k_c), d / k_c if d else 1.0) / 200.0
        for _ in range(400_000):
            f = law.stiffness * max(x, 0.0) ** law.exponent
            top = max(top, f)
            dx += (d * (v - dx) - f) / m * dt
            x += dx * dt
            if x < 0.0 or (dx <= 0.0 and d == 0.0):
                break
        return top

    for m, d in ((0.2, 0.0), (0.2, 5.0), (0.2, 50.0), (0.01, 50.0)):
        v = touch_speed(law, F, m, damping=d)
        top = peak(m, d, v)
        assert top <= F * (1.0 + 2e-3)
        assert top >= 0.99 * d * v
        if d == 0.0:
            assert abs(top - F) < 2e-3 * F
    assert abs(touch_speed(law, F, 0.0, damping=50.0) - F / (2.5 * 50.0)) < 1e-12
    v0 = touch_speed(law, F, 0.2)  # the inertia alone: the drive is 1.9 x the asked force
    assert peak(0.2, 50.0, v0) > 1.8 * F


def test_drive_damping_is_the_settling_controllers_push_on_the_normal_row() -> None:
    """On a random arm at a random bent posture, for a random normal: the settling
    controller tracking, without error, the least-squares posture rate that moves the tip
    along ``-n`` at 5 mm/s (built here) loads the force law's normal row ``r^T`` (built
    here) with ``d v`` (its feed-forward of the arm's own damping, the Coriolis part
    second order in ``v``): what the switch to force control takes away at once."""
    rng = np.random.default_rng(1798160000)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    c = rng.uniform(-0.6, 0.6, arm.nq)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    s = arm.evaluate(c, np.zeros(arm.nq))
    J = s.J
    Winv = np.linalg.inv(s.D + 50.0 * s.B)  # the arm's impedance at the observer's 50 1/s
    r = Winv @ J.T @ np.linalg.solve(J @ Winv @ J.T, n)
    v = 5e-3
    dc = np.linalg.lstsq(J, -v * n, rcond=None)[0]
    ctl = PccController(arm)
    u = s.A @ ctl.torque_curvature(c, dc, c, dc, np.zeros(arm.nq))
    load = float(r @ (u - s.G - s.K @ c))
    d = drive_damping(arm, c, n)
    assert d > 0.0
    assert abs(abs(load) - d * v) < 1e-2 * d * v


def test_normal_stiffness_is_the_held_tips_and_refuses_above_the_contacts() -> None:
    """``k_n`` is the force along ``n`` per unit tip displacement along ``n`` of the arm's own
    stiffness with the tip held tangentially (the constrained statics solved here as a KKT
    system); the check passes below the contact's stiffness, raises above it, and a nearly
    straight arm pressed along its axis is far stiffer than any contact."""
    rng = np.random.default_rng(1798164300)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    c = rng.uniform(-0.6, 0.6, arm.nq)
    J = arm.tip_jacobian(c)
    K = arm.stiffness_matrix()
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    m = arm.nq
    kkt = np.block([[K, J.T], [J, np.zeros((3, 3))]])
    lam = np.linalg.solve(kkt, np.concatenate([np.zeros(m), n]))[m:]  # K dc + J^T lam = 0
    k_n = float(-lam @ n)  # the tip force along n that holds the unit normal displacement
    Kinv = np.linalg.inv(K)
    assert abs(check_normal_stiffness(J, Kinv, n, 1.01 * k_n, "here") - k_n) < 1e-9 * k_n
    with pytest.raises(ContactError, match="stiffer along the surface's normal"):
        check_normal_stiffness(J, Kinv, n, 0.99 * k_n, "here")
    c_straight = np.full(m, 1e-3)
    axis = arm.frames(c_straight)[-1][:3, 2]
    J0 = arm.tip_jacobian(c_straight)
    side = np.cross(axis, rng.normal(size=3))
    tilted = axis + 1e-2 * side / np.linalg.norm(side)
    tilted /= np.linalg.norm(tilted)
    model = ContactModel.for_arm(arm)
    with pytest.raises(ContactError):
        check_normal_stiffness(J0, Kinv, tilted, contact_stiffness(model, 0.5), "here")


def _ik_until_touch(arm, task, c0: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """The default TipIK's posture, stepped by hand at 1 kHz from ``c0`` along ``task``'s path
    until the path reaches its touching level."""
    ik = TipIK(arm)
    ik.reset(c0)
    k, dt = 0, 1e-3
    while task.normal @ task.path(k * dt)[0] > task.level:
        ik.step(dt, arm.tip(ik.c), *task.path(k * dt))
        k += 1
    return ik.c

def test_approach_posture_touches_the_level_where_the_ik_follows_the_path() -> None:
    """On a random bent arm pressing down a plane below its tip: the posture returned puts
    the model's tip at the touching level below the start (within the IK's lag on the moving
    path, its damped pseudo-inverse's: 0.7 mm here), and it is the IK's own (followed here
    step by step with the same defaults) rather than a posture solved for the point."""
    rng = np.random.default_rng(1798164900)
    arm = random_arm(rng, ArmRanges(segments=(3, 4))).build(coordinates="theta_xy")
    c0 = rng.uniform(-0.5, 0.5, arm.nq)
    p0 = arm.tip(c0)
    n = np.array([0.0, 0.0, 1.0])
    task = press_and_slide(p0, n, (1.0, 0.0, 0.0), 0.5, distance=0.01, touch_speed=0.005)
    c = approach_posture(arm, task, c0)
    tip = arm.tip(c)
    assert abs(n @ tip - task.level) < 2e-3
    assert np.linalg.norm(tip - (p0 - 0.01 * n)) < 2e-3
    assert np.allclose(_ik_until_touch(arm, task, c0), c, rtol=0.0, atol=1e-12)



def test_planned_touch_speed_reads_the_mode_where_the_plan_at_the_rest_speed_touches() -> None:
    """On a random bent arm pressing down a plane below its tip: the approach is planned once,
    at the rest posture's ``mode_touch_speed``, and the speed returned is ``mode_touch_speed``
    at the posture where the IK (followed here step by step) meets the touching level on that
    plan."""
    rng = np.random.default_rng(1798177412)
    arm = random_arm(rng, ArmRanges(segments=(3, 4))).build(coordinates="theta_xy")
    c0 = rng.uniform(-0.5, 0.5, arm.nq)
    p0 = arm.tip(c0)
    n = np.array([0.0, 0.0, 1.0])
    asked: list[float] = []

    def plan(v: float):  # noqa: ANN202
        asked.append(v)
        return press_and_slide(p0, n, (1.0, 0.0, 0.0), 0.5, distance=0.01, touch_speed=v)

    v = planned_touch_speed(arm, c0, n, 0.5, plan)
    assert asked == [mode_touch_speed(arm, c0, n, 0.5)]
    task = press_and_slide(p0, n, (1.0, 0.0, 0.0), 0.5, distance=0.01, touch_speed=asked[0])
    c = _ik_until_touch(arm, task, c0)
    assert not np.allclose(c, c0)
    assert v == pytest.approx(mode_touch_speed(arm, c, n, 0.5), rel=1e-12)


def test_friction_feed_forward_is_coulombs_along_the_plan_and_off_the_normal_row() -> None:
    """On a random arm at a random posture, for a random normal: the feed-forward is ``mu F``
    (times ``tanh(|v_t| / v_c)``) along the plan's velocity less its normal part, zero for a
    motion along the normal and for no force; as ``J^T f`` it loads the force law's normal
    row ``r^T`` (``normal_inverse`` built here) with nothing, the tip's tangential rows with
    ``f``."""
    rng = np.random.default_rng(1798153600)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    c = rng.uniform(-0.6, 0.6, arm.nq)
    J = arm.evaluate(c, np.zeros(arm.nq)).J
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    model = ContactModel.for_arm(arm)
    v = rng.normal(size=3) * 0.01
    vt = v - (v @ n) * n
    F = 0.5
    f = friction_feed_forward(model, n, v, F)
    mag = model.friction * F * np.tanh(np.linalg.norm(vt) / FRICTION_CREEP)
    assert np.allclose(f, mag * vt / np.linalg.norm(vt), rtol=1e-12, atol=0.0)
    assert np.linalg.norm(friction_feed_forward(model, n, 3e-3 * n, F)) == 0.0
    assert np.linalg.norm(friction_feed_forward(model, n, v, -0.1)) == 0.0
    r = normal_inverse(J, np.linalg.inv(arm.stiffness_matrix()), n)
    u = J.T @ f
    assert abs(r @ u) < 1e-12 * np.abs(r) @ np.abs(u)
    slow = friction_feed_forward(model, n, vt * 1e-3 * FRICTION_CREEP / np.linalg.norm(vt), F)
    assert np.linalg.norm(slow) < 2e-3 * model.friction * F  # a creeping plan: almost none
