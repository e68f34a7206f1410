"""HybridController and HybridPipeline: a soft arm on the Panda, one coupled model.

References: the computed-torque identity on the exact model (the plant's forward dynamics of
the controller's torque), the same loop with the coupling left out (the rigid feed-forward
without the arm, (17) of the fixed-base arm), a moving-frame transform of a target against
its own central differences, and the Panda example run short.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pcc_pin import HybridArm, SoftArm
from pcc_pin.control import PccController
from pcc_pin.control.hybrid import (
    HybridController,
    HybridPipeline,
    _in_flange,
    rigid_gains,
    run_hybrid,
)
from pcc_pin.errors import InputError
from pcc_pin.model.robots import load_rigid_robot
from pcc_pin.sim.hybrid_plant import HybridPlant

RNG = np.random.default_rng(13)
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def panda():
    return load_rigid_robot("panda", lock=True)


def hybrid_of(panda, extensible=False):
    kw = dict(axial_stiffness=40.0, axial_damping=0.4) if extensible else {}
    arm = SoftArm(3, 0.11, 0.15, 0.626, 0.05, coordinates="theta_xy", extensible=extensible,
                  **kw)
    return HybridArm(panda.model, arm, "panda_hand_tcp")


def random_state(hy):
    qr = load_rigid_robot("panda", lock=True).q0
    qs = RNG.uniform(-0.6, 0.6, hy.arm.nq)
    if hy.arm.extensible:
        qs[hy.arm.layout.axial_index] = RNG.uniform(-0.005, 0.01, hy.arm.n_segments)
    return np.r_[qr + RNG.uniform(-0.3, 0.3, hy.n_rigid), qs]


@pytest.mark.parametrize("extensible", [False, True])
def test_computed_torque_gives_the_reference_acceleration_on_the_exact_model(panda, extensible):
    """At the desired state the plant's forward dynamics of the controller's torque is the
    desired acceleration (all rows: the coupling is fed forward exactly); with a rigid position
    error (and no rate error) the rigid rows get ``qdd_d + Kp e``."""
    hy = hybrid_of(panda, extensible)
    ctl = HybridController(hy)
    q, dq, ddq = random_state(hy), RNG.normal(size=hy.nq), RNG.normal(size=hy.nq)
    tau = ctl.torque(q, dq, q, dq, ddq)
    got = hy.forward_dynamics(q, dq, tau)
    assert np.abs(got - ddq).max() < 1e-8 * (1 + np.abs(ddq).max())
    q_des = q.copy()
    q_des[hy.rigid] += RNG.uniform(-1e-2, 1e-2, hy.n_rigid)
    got = hy.forward_dynamics(q, dq, ctl.torque(q, dq, q_des, dq, ddq))
    want = ddq[hy.rigid] + ctl.kp_rigid * (q_des - q)[hy.rigid]
    assert np.abs(got[hy.rigid] - want).max() < 1e-8 * (1 + np.abs(want).max())


def test_the_loop_tracks_only_with_the_coupling_fed_forward(panda):
    """Under HybridPlant, the Panda swings its joints while the arm holds a bent shape: with
    the coupled feed-forward both track; with the rigid robot's own inverse dynamics (the arm
    left out) and (17) of the fixed-base arm (the flange's motion left out) the errors are
    more than 100 times larger."""
    hy = hybrid_of(panda)
    nr, rate, T = hy.n_rigid, 1000.0, 1e-3
    q0 = hy.configuration(panda.q0)
    c_hold = np.tile([0.4, -0.2], 3)
    w, amp = 2 * math.pi / 1.0, np.array([0.3, 0.2, 0.0, 0.2, 0.0, 0.3, 0.0])

    def ref(t):
        s, c = math.sin(w * t), math.cos(w * t)
        return (np.r_[q0[:nr] + amp * s, c_hold], np.r_[amp * w * c, np.zeros(6)],
                np.r_[-amp * w * w * s, np.zeros(6)])

    ctl = HybridController(hy, rate_hz=rate)
    fixed = SoftArm(3, 0.11, 0.15, 0.626, 0.05, coordinates="theta_xy",
                    base=hy.flange_placement(q0[:nr]), gravity=panda.model.gravity.linear)
    pin_model, pin_data = panda.model, panda.model.createData()

    def decoupled(q, dq, qd, dqd, ddqd):
        a = ddqd[:nr] + ctl.kp_rigid * (qd - q)[:nr] + ctl.kd_rigid * (dqd - dq)[:nr]
        tr = pin.rnea(pin_model, pin_data, q[:nr], dq[:nr], a)
        ta = PccController(fixed, rate_hz=rate).torque_curvature(q[nr:], dq[nr:], qd[nr:],
                                                                 dqd[nr:], ddqd[nr:])
        return np.r_[tr, ta]

    errors = []
    for law in (ctl.torque, decoupled):
        plant = HybridPlant(hy)
        qd0, _, _ = ref(0.0)
        plant.set_state(qd0, ref(0.0)[1])
        er = es = 0.0
        for k in range(400):
            qd, dqd, ddqd = ref(k * T)
            plant.apply(law(plant.q, plant.v, qd, dqd, ddqd))
            plant.step(T)
            qd, _, _ = ref((k + 1) * T)
            er = max(er, np.abs(plant.q[:nr] - qd[:nr]).max())
            es = max(es, np.abs(plant.q[nr:] - qd[nr:]).max())
        errors.append((er, es))
    (er, es), (er0, es0) = errors
    assert er < 1e-5 and es < 1e-3, errors  # [rad]
    assert er0 > 100 * er and es0 > 100 * es, errors


def test_a_target_in_the_moving_flange_frame_against_central_differences(panda):
    """``_in_flange``'s velocity and acceleration are the time derivatives of its position
    along a joint motion and a world target's motion (central differences, step 1e-4 s)."""
    hy = hybrid_of(panda)
    nr = hy.n_rigid
    q0, a, b = panda.q0, RNG.normal(size=nr), RNG.normal(size=nr)
    p0, pv, pa = RNG.normal(size=3), RNG.normal(size=3), RNG.normal(size=3)

    def at(t):
        qr, dqr, ddqr = q0 + a * t + b * t * t, a + 2 * b * t, 2 * b
        p, dp, ddp = p0 + pv * t + pa * t * t, pv + 2 * pa * t, 2 * pa
        return _in_flange(p, dp, ddp, hy.flange_motion(qr, dqr, ddqr))

    h, t = 1e-4, 0.3
    x, v, acc = at(t)
    xp, vp, _ = at(t + h)
    xm, vm, _ = at(t - h)
    assert np.abs(v - (xp - xm) / (2 * h)).max() < 1e-6 * (1 + np.abs(v).max())
    assert np.abs(acc - (vp - vm) / (2 * h)).max() < 1e-5 * (1 + np.abs(acc).max())


def test_bad_rigid_gains_and_rates_are_named(panda):
    hy = hybrid_of(panda)
    with pytest.raises(InputError, match="rate_hz"):
        rigid_gains(7, rate_hz=0.0)
    with pytest.raises(Exception, match="kp_rigid"):
        HybridController(hy, kp_rigid=[1.0, 2.0])


def test_the_pipeline_tracks_a_world_target_with_extensible_segments(panda):
    """The example's references on an extensible arm: the tip follows the world circle while
    the flange moves (the IK uses the elongation: the segments shorten to lift the tip)."""
    sys.path.insert(0, str(EXAMPLES))
    try:
        import panda_soft_arm
    finally:
        sys.path.remove(str(EXAMPLES))
    hy = hybrid_of(panda, extensible=True)
    plant = HybridPlant(hy)
    plant.reset(panda.q0)
    rigid, tip = panda_soft_arm.references(panda.q0, hy.tip(plant.q))
    log = run_hybrid(plant, HybridPipeline(hy, rigid, tip, blend_time=0.5), 1.5)
    after = log.t >= 1.0
    assert np.sqrt(np.mean(log.tip_error[after] ** 2)) < 1e-4  # [m]
    assert np.ptp(log.flange, axis=0).max() > 0.02  # [m]
    assert np.abs(log.q[-1, hy.n_rigid:][2::3]).min() > 1e-3  # delta_L [m]


def test_the_panda_example_runs_and_tracks(tmp_path, capsys):
    """``examples/panda_soft_arm.py`` (short): the flange moves by centimetres, the joints
    and the tip track (figures as printed)."""
    sys.path.insert(0, str(EXAMPLES))
    try:
        import panda_soft_arm
    finally:
        sys.path.remove(str(EXAMPLES))
    assert panda_soft_arm.main(["--duration", "2.5", "--html", str(tmp_path / "p.html")]) == 0
    out = capsys.readouterr().out
    excursion = [float(x) for x in out.split("excursion (x, y, z): [")[1].split("]")[0].split()]
    rms = float(out.split("RMS ")[1].split(" mm")[0])
    assert max(excursion) > 3.0  # [cm]
    assert rms < 0.5, out  # [mm]
    assert (tmp_path / "p.html").is_file()
