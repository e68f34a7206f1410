"""Model-predictive control (crocoddyl, the [ocp] extra): the action model's derivatives
against central differences of its own calc, its step against the plant (also of an arm that
twists, whose psi is passive: the input holds the bending pairs), bounds, and short closed
loops on the PCC plant."""

from __future__ import annotations

import sys

import numpy as np
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

from pcc_pin import load_arm, run_closed_loop  # noqa: E402
from pcc_pin.control import mpc  # noqa: E402
from pcc_pin.control.trajectories import lemniscate  # noqa: E402
from pcc_pin.errors import ParameterError  # noqa: E402
from pcc_pin.sim import PCCPlant  # noqa: E402

RNG = np.random.default_rng(5)


@pytest.fixture(scope="module")
def arm():
    return load_arm("katzschmann2019-sim", coordinates="theta_xy")


def twisting(arm):
    """The arm with a soft passive twist (DiscretizedArm's 10 N m/rad over six links in
    series per segment, damping scaled alike)."""
    return arm.replace(twist=True, torsional_stiffness=10.0 / 6, torsional_damping=2.5 / 6)


@pytest.fixture(scope="module", params=["bending", "twisting"])
def any_arm(request, arm):
    """The Sec. VI arm, and the same arm twisting."""
    return arm if request.param == "bending" else twisting(arm)


def moments(arm, u):
    """``tau_a`` (nq) of the MPC's input ``u`` (psi's entries zero)."""
    tau = np.zeros(arm.nq)
    tau[mpc.actuated_index(arm)] = u
    return tau


def evaluate(model, x, u=None):
    data = model.createData()
    model.calc(data, x, u) if u is not None else model.calc(data, x)
    return data


def test_calcdiff_matches_central_differences_of_calc(any_arm):
    arm = any_arm
    m = arm.nq
    model = mpc.action_model(arm, 0.02)
    assert model.nu == 2 * arm.n_segments  # a twisting arm's psi is not an input
    model.p_ref = np.array([0.1, -0.2, -0.8])
    x = np.concatenate([RNG.uniform(-0.5, 0.5, m), RNG.uniform(-1, 1, m)])
    u = RNG.uniform(-1, 1, model.nu)
    data = model.createData()
    model.calc(data, x, u)
    model.calcDiff(data, x, u)
    h = 1e-6

    def diff(fn, z):
        return np.column_stack([(fn(z + h * e) - fn(z - h * e)) / (2 * h) for e in np.eye(z.size)])

    Fx = diff(lambda z: np.array(evaluate(model, z, u).xnext), x)
    Fu = diff(lambda z: np.array(evaluate(model, x, z).xnext), u)
    Lx = diff(lambda z: np.array([evaluate(model, z, u).cost]), x)[0]
    Lu = diff(lambda z: np.array([evaluate(model, x, z).cost]), u)[0]
    for got, want in ((data.Fx, Fx), (data.Fu, Fu), (data.Lx, Lx), (data.Lu, Lu)):
        assert np.abs(got - want).max() < 1e-6 * max(1.0, np.abs(want).max())
    terminal = mpc.action_model(arm, 0.02, terminal=True)
    terminal.p_ref = model.p_ref
    tdata = terminal.createData()
    terminal.calc(tdata, x)
    terminal.calcDiff(tdata, x)
    Lx = diff(lambda z: np.array([evaluate(terminal, z).cost]), x)[0]
    assert np.abs(tdata.Lx - Lx).max() < 1e-6 * max(1.0, np.abs(Lx).max())


def test_the_model_step_converges_to_the_plant(any_arm):
    """Backward Euler: first order in the node length against the plant at 0.1 ms (the
    plant driven by the moments of ``u`` with psi's entries zero)."""
    arm = any_arm
    m = arm.nq
    x = np.concatenate([RNG.uniform(-0.3, 0.3, m), RNG.uniform(-0.3, 0.3, m)])
    u = RNG.uniform(-0.5, 0.5, 2 * arm.n_segments)
    errs = []
    for dt in (0.02, 0.01, 0.005):
        plant = PCCPlant(arm, max_step=1e-4)
        plant.set_state(x[:m], x[m:])
        plant.apply(moments(arm, u))
        plant.step(dt)
        xn = np.array(evaluate(mpc.action_model(arm, dt), x, u).xnext)
        errs.append(np.abs(xn[:m] - plant.q).max())
    assert errs[0] / errs[1] > 1.6 and errs[1] / errs[2] > 1.6, errs


def test_closed_loop_tracks_the_lemniscate(arm):
    """A phi_theta arm (the MPC runs in theta_xy and reports in the arm's coordinates),
    the lemniscate blended in over 1 s."""
    pt = arm.with_coordinates("phi_theta")
    ctl = mpc.TipMPC(pt, lemniscate, blend_time=1.0, tau_max=5.0)
    log = run_closed_loop(PCCPlant(pt), pt, lemniscate, duration=2.5, pipeline=ctl,
                          progress=False)
    w = log.window(1.5)
    assert np.sqrt(np.mean(log.tip_error[w] ** 2)) < 3e-4
    assert len(ctl.solve_times) == round(2.5 / ctl.dt) - 1
    assert log.coordinates == "phi_theta"


def test_closed_loop_on_a_twisting_plant_leaves_psi_passive(arm):
    """The twisting arm's MPC on its own PCC plant (Rosenbrock steps, not the plan's
    backward Euler): the tip tracked, no moment on psi, the twist it loads kept in the
    state (the bends and the lemniscate's reach twist the arm by degrees)."""
    arm = twisting(arm)
    ctl = mpc.TipMPC(arm, lemniscate, blend_time=1.0, tau_max=5.0)
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, duration=1.5, pipeline=ctl,
                          progress=False)
    w = log.window(1.0)
    assert np.sqrt(np.mean(log.tip_error[w] ** 2)) < 3e-4
    assert not log.tau_a[:, arm.layout.twist_index].any()
    assert np.abs(log.q[:, arm.layout.twist_index]).max() > np.radians(1.0)


def test_offset_free_references_track_the_measured_tip(arm):
    """A model 3 % shorter than the plant: its tip at the estimated state misses the plant's
    by centimetres; offset-free, the loop tracks the measured tip (the default for bending
    arms does not shift the references, and misses by about that offset)."""
    short = arm.replace(length=0.97 * arm.lengths)
    errs = []
    for offset_free in (False, True):
        ctl = mpc.TipMPC(short, lemniscate, blend_time=1.0, tau_max=5.0, dt=0.04,
                         horizon=0.4, offset_free=offset_free)
        log = run_closed_loop(PCCPlant(arm), short, lemniscate, duration=1.5, pipeline=ctl,
                              progress=False)
        errs.append(np.sqrt(np.mean(log.tip_error[log.window(1.0)] ** 2)))
    assert errs[0] > 5e-3 and errs[1] < 1e-3, errs


def test_moment_bounds_hold_when_they_bind(arm):
    ctl = mpc.TipMPC(arm, lemniscate, blend_time=0.2, tau_max=1.0)
    log = run_closed_loop(PCCPlant(arm), arm, lemniscate, duration=0.4, pipeline=ctl,
                          progress=False)
    assert np.abs(log.tau_a).max() == pytest.approx(1.0, abs=1e-9)


def test_arguments_and_missing_dependency(arm, monkeypatch):
    # any arm: the model's state is the curvature vector (the same model from a phi_theta arm)
    m_pt, m_xy = mpc.action_model(arm.with_coordinates("phi_theta"), 0.02), \
        mpc.action_model(arm, 0.02)
    assert (m_pt.state.nx, m_pt.nu) == (m_xy.state.nx, m_xy.nu) == (2 * arm.nq, arm.nq)
    with pytest.raises(ParameterError, match="dt"):
        mpc.TipMPC(arm, lemniscate, dt=0.0)
    with pytest.raises(mpc.InputError, match="tip"):
        mpc.TipMPC(arm, lambda t: (np.zeros(8), np.zeros(8), np.zeros(8)))
    mpc._crocoddyl.cache_clear()
    monkeypatch.setitem(sys.modules, "crocoddyl", None)
    with pytest.raises(mpc.MissingDependencyError, match=r"pcc-pin\[ocp\]"):
        mpc.TipMPC(arm, lemniscate)
    mpc._crocoddyl.cache_clear()
