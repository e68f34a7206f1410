"""The body's clearance from the pressed plane (control.press_check) against the straight
arm's tube in closed form: its balls on the line base -> tip, at the arc lengths written here;
the force law's normal row against its constrained minimum solved as a KKT system."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pcc_pin.control.force_task import press_and_slide
from pcc_pin.control.press_check import (
    body_clearance,
    check_body_clearance,
    check_press,
    penetration,
)
from pcc_pin.errors import ContactError
from pcc_pin.model.arm import SoftArm
from pcc_pin.sim.contact import ContactModel, Surface

RADII = (0.03, 0.02, 0.015)


def _straight() -> tuple[SoftArm, np.ndarray]:
    """A straight three-segment arm along +z from the origin, and its balls' arc lengths."""
    arm = SoftArm(3, [0.2, 0.3, 0.25], 0.1, coordinates="theta_xy", radius=list(RADII))
    sf = Surface.of(arm)
    s = np.concatenate([[0.0], np.cumsum(arm.lengths)])[sf.segment - 1] \
        + sf.fraction * arm.lengths[sf.segment - 1]
    return arm, s


def test_a_tilted_plane_under_the_tip_clears_the_body_by_its_closed_form() -> None:
    """The plane touching the tip's ball with the normal ``n = (sin b, 0, -cos b)`` (the arm
    above it, tilted by ``b``): ball ``k`` at arc ``s_k`` is ``(L - s_k) cos b + r_n - r_k``
    from it; the check passes a margin below the smallest but the tip's and refuses one
    above, naming that ball's segment."""
    arm, s = _straight()
    rng = np.random.default_rng(1798175100)
    for b in rng.uniform(0.2, 1.2, 3):
        n = np.array([math.sin(b), 0.0, -math.cos(b)])
        L = float(arm.lengths.sum())
        d, sf = body_clearance(arm, np.zeros(arm.nq), n, -L * math.cos(b))
        want = (L - s) * math.cos(b) + RADII[-1] - sf.radius
        assert np.allclose(d, want, atol=1e-12)
        k = int(np.argmin(want[:-1]))
        got = check_body_clearance(arm, np.zeros(arm.nq), n, -L * math.cos(b),
                                   0.99 * want[k], "here")
        assert abs(got - want[k]) < 1e-12
        with pytest.raises(ContactError, match=f"segment {sf.segment[k]} "):
            check_body_clearance(arm, np.zeros(arm.nq), n, -L * math.cos(b), 1.01 * want[k],
                                 "here")


def test_an_arm_lying_on_the_plane_is_refused() -> None:
    """The plane along the straight arm (normal ``x``, touching the tip's ball): every ball
    is ``r_n - r_k`` from it, the first segment's cutting it by 15 mm; refused at the contact's
    depth, the error naming segment 1 and that distance."""
    arm, _ = _straight()
    d, sf = body_clearance(arm, np.zeros(arm.nq), np.array([1.0, 0.0, 0.0]), 0.0)
    assert np.allclose(d, RADII[-1] - sf.radius, atol=1e-12)
    margin = penetration(ContactModel.for_arm(arm), 0.5)
    assert margin > 0.0
    with pytest.raises(ContactError, match=r"segment 1 .* -0\.015 m"):
        check_body_clearance(arm, np.zeros(arm.nq), np.array([1.0, 0.0, 0.0]), 0.0, margin,
                             "here")


def test_check_press_refuses_a_slide_along_the_arm_lying_on_the_plane() -> None:
    """An arm bent in the x-z plane pressing and sliding on the plane ``y = 0`` touching its
    tip's ball (normal ``y``) lies along it: its first segment's tube (30 mm against the
    tip's 15 mm) cuts the plane by ``r_1 - r_n`` = 15 mm, less what the plan's redundant
    posture (warm-started along the approach, out of the plane) moves it (< 1 mm); the other
    checks pass (the tip well inside its reach, bent across the normal)."""
    arm = SoftArm(3, 0.2, 0.1, 1.0, 0.1, coordinates="theta_xy", radius=list(RADII))
    tip = arm.tip(np.array([0.4, 0.0, 0.4, 0.0, 0.4, 0.0]))
    assert abs(tip[1]) < 1e-12
    n = np.array([0.0, 1.0, 0.0])
    task = press_and_slide(tip + 0.01 * n, n, [0.0, 0.0, 1.0], 0.5, distance=0.02)
    with pytest.raises(ContactError, match="segment 1 ") as err:
        check_press(arm, task, 0.25)
    d = float(str(err.value).split(" is ")[1].split(" m ")[0])
    assert abs(d - (RADII[-1] - RADII[0])) < 1e-3


def test_penetration_inverts_the_contact_law() -> None:
    """``k delta^e`` at :func:`penetration`'s depth is the force back."""
    model = ContactModel(stiffness=3.0e4, exponent=1.5)
    assert abs(model.stiffness * penetration(model, 0.7) ** 1.5 - 0.7) < 1e-12
    assert penetration(model, 0.0) == 0.0


def test_normal_row_is_the_impedance_weighted_inverse_that_spares_null_space_motion() -> None:
    """On a random arm at a random bent posture, for a random normal: ``normal_row`` is the
    least ``r^T W r`` under ``J r = n``, ``W = D + K_O B`` (the constrained minimum solved
    here as a KKT system); a posture motion the tip does not make (``J cd = 0``) rising at
    ``K_O`` (``cdd = K_O cd``) loads it with nothing of the arm's damping and inertia, while
    the stiffness-weighted row (written out here) takes a load of the same motion."""
    from pcc_pin.control.press_check import normal_row
    from pcc_pin.errors import InputError
    from pcc_pin.studies.grids import ArmRanges, random_arm

    rng = np.random.default_rng(1798200000)
    arm = random_arm(rng, ArmRanges(segments=(3, 5))).build(coordinates="theta_xy")
    c = rng.uniform(-0.6, 0.6, arm.nq)
    s = arm.evaluate(c, np.zeros(arm.nq))
    J, B, D, K = s.J, s.B, s.D, arm.stiffness_matrix()
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    k_o = 50.0
    W = D + k_o * B
    nq = arm.nq
    kkt = np.block([[2.0 * W, J.T], [J, np.zeros((3, 3))]])
    want = np.linalg.solve(kkt, np.concatenate([np.zeros(nq), n]))[:nq]
    r = normal_row(J, D, B, n, k_o)
    np.testing.assert_allclose(J @ r, n, atol=1e-9)
    np.testing.assert_allclose(r, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    N = np.linalg.svd(J)[2][3:].T  # J's null space (nq, nq - 3)
    cd = N @ rng.normal(size=nq - 3)
    r_k = np.linalg.solve(K, J.T) @ np.linalg.solve(J @ np.linalg.solve(K, J.T), n)
    load = abs(r @ (D @ cd + B @ (k_o * cd)))
    load_k = abs(r_k @ (D @ cd + B @ (k_o * cd)))
    assert load < 1e-9 * load_k and load_k > 1e-3 * np.linalg.norm(D @ cd)
    with pytest.raises(InputError, match="bandwidth"):
        normal_row(J, D, B, n, 0.0)
