"""ArmState: one evaluation per state, each quantity once, equal to the one-shot methods."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pcc_pin import SoftArm
from pcc_pin.errors import NonFiniteError, ParameterError, ShapeError
from pcc_pin.model.presets import hanging_base

RNG = np.random.default_rng(7)


def make_arm(coordinates: str) -> SoftArm:
    return SoftArm(3, [0.1, 0.12, 0.09], [0.15, 0.1, 0.05], [0.6, 0.5, 0.4], [0.03, 0.02, 0.01],
                   base=hanging_base(), coordinates=coordinates)


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_state_equals_the_one_shot_methods(coordinates):
    arm = make_arm(coordinates)
    q, dq, ddq, tau = (RNG.uniform(-1, 1, 6) for _ in range(4))
    s = arm.evaluate(q, dq)
    assert s.computed == ("map",)
    same = {
        "xi": (s.xi, arm.augmented_configuration(q)),
        "Jm": (s.Jm, arm.augmented_jacobian(q)),
        "dJm": (s.dJm, arm.augmented_jacobian_dot(q, dq)),
        "xi_velocity": (s.xi_velocity, arm.augmented_jacobian(q) @ dq),
        "B": (s.B, arm.mass_matrix(q)),
        "G": (s.G, arm.gravity(q)),
        "h": (s.h, arm.inverse_dynamics(q, dq, np.zeros(6))),
        "C": (s.C, arm.coriolis_matrix(q, dq)),
        "A": (s.A, arm.actuation_matrix(q)),
        "D": (s.D, arm.damping_matrix(q)),
        "K": (s.K, arm.stiffness_matrix()),
        "J": (s.J, arm.tip_jacobian(q)),
        "tip": (s.tip, arm.tip(q)),
        "tip_bias": (s.tip_bias, arm.tip_kinematics(q, dq)[1]),
        "ID": (s.inverse_dynamics(ddq), arm.inverse_dynamics(q, dq, ddq)),
        "FD": (s.forward_dynamics(tau), arm.forward_dynamics(q, dq, tau)),
        "ff": (s.feedforward(ddq, tau), arm.feedforward(q, dq, ddq, tau)),
        "dA": (s.actuation_derivative(tau), arm.actuation_derivative(q, tau)),
    }
    for name, (got, want) in same.items():
        assert np.abs(got - want).max() <= 1e-14 * max(1.0, np.abs(want).max()), name
    assert s.kinetic_energy == pytest.approx(arm.kinetic_energy(q, dq), rel=1e-13)
    assert s.potential_energy == pytest.approx(arm.potential_energy(q), rel=1e-13)
    # independent identities: h = C qd + G, drift = dJm qd, B qdd + h = ID
    assert np.abs(s.h - (s.C @ dq + s.G)).max() < 1e-12 * np.abs(s.h).max()
    assert np.abs(s.xi_drift - s.dJm @ dq).max() < 1e-14 * max(1, np.abs(s.xi_drift).max())
    assert np.abs(s.B @ ddq + s.h - same["ID"][0]).max() < 1e-12 * np.abs(same["ID"][0]).max()
    for name in ("map", "mass", "rnea", "coriolis", "impedance", "tip", "tip_bias"):
        assert name in s.computed


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_tip_and_its_jacobian_against_the_arcs(coordinates):
    """``tip`` and ``J`` (read off the joint Jacobians) against the closed-form arcs of
    ``arm.frames`` and their central differences; ``tip_bias`` against the second
    difference of the tip along ``q + t qd``."""
    arm = make_arm(coordinates)
    q, dq = RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6)
    if coordinates == "phi_theta":
        q[1::2] = np.sign(q[1::2]) * np.maximum(np.abs(q[1::2]), 0.2)
    s = arm.evaluate(q, dq)
    assert np.abs(s.tip - arm.frames(q)[-1][:3, 3]).max() < 1e-14
    h = 1e-6
    J = np.column_stack([(arm.tip(q + h * e) - arm.tip(q - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.abs(s.J - J).max() < 1e-8
    h = 1e-4
    acc = (arm.tip(q + h * dq) - 2 * arm.tip(q) + arm.tip(q - h * dq)) / h ** 2
    assert np.abs(s.tip_bias - acc).max() < 1e-6 * max(1.0, np.abs(acc).max())


def test_lazy_and_once():
    """``J`` and ``tip`` after ``B`` reuse its joint Jacobians; nothing runs twice."""
    arm = make_arm("theta_xy")
    s = arm.evaluate(RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6))
    e = arm._engine
    B = s.B
    stamp = e.stamp
    assert s.B is B and e.stamp == stamp
    J, tip = s.J, s.tip
    assert e.stamp == stamp  # no second computeJointJacobians
    assert s.J is J and s.tip is tip
    h = s.h
    assert s.h is h
    assert s.computed == ("map", "mass", "tip", "rnea")
    assert "tip" in repr(s)


def test_states_of_one_arm_interleave():
    """Each state keeps its own work array; the shared Pinocchio data is recomputed."""
    arm = make_arm("phi_theta")
    q1, q2 = RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6)
    s1, s2 = arm.evaluate(q1), arm.evaluate(q2)
    B1 = s1.B
    _ = s2.B, s2.h  # overwrites arm.data
    assert np.array_equal(s1.J, arm.tip_jacobian(q1))  # stamp is stale: recomputed
    assert np.array_equal(B1, arm.mass_matrix(q1))
    assert np.array_equal(s1.h, arm.inverse_dynamics(q1, np.zeros(6), np.zeros(6)))


def test_arrays_are_read_only_and_inputs_copied():
    arm = make_arm("theta_xy")
    q = RNG.uniform(-1, 1, 6)
    s = arm.evaluate(q)
    q[:] = 0.0  # the state keeps its own copy
    assert s.q.any()
    for a in (s.q, s.dq, s.B, s.xi, s.J):
        with pytest.raises(ValueError):
            a[0] = 1.0
    # read-only arrays are accepted back as inputs
    assert np.array_equal(arm.evaluate(s.q).B, s.B)


def test_bad_inputs_name_the_argument():
    arm = make_arm("theta_xy")
    with pytest.raises(ShapeError, match=r"dq must have shape \(6,\)"):
        arm.evaluate(np.zeros(6), np.zeros(5))
    with pytest.raises(NonFiniteError, match="q must be finite"):
        arm.evaluate([0.0, np.nan, 0, 0, 0, 0])
    s = arm.evaluate([0.1] * 6)  # lists are fine
    with pytest.raises(ShapeError, match="tau_a"):
        s.forward_dynamics(np.zeros(4))
    with pytest.raises(NonFiniteError, match="tau_a"):
        arm.forward_dynamics(np.zeros(6), np.zeros(6), np.full(6, np.inf))
    with pytest.raises(ShapeError, match="ddq_des"):
        s.feedforward(np.zeros(6), np.zeros(3))
    with pytest.raises(ShapeError, match="ddq"):
        arm.inverse_dynamics(np.zeros(6), np.zeros(6), np.zeros(6, dtype=int)[:5])


@pytest.mark.parametrize("coordinates", ["phi_theta", "theta_xy"])
def test_solve_actuation_inverts_a(coordinates):
    arm = make_arm(coordinates)
    q = RNG.uniform(0.3, 1.2, 6)  # away from phi_theta's straight singularity
    s = arm.evaluate(q)
    tau = RNG.uniform(-1, 1, 6)
    got = s.solve_actuation(s.A @ tau)
    assert np.abs(got - tau).max() < 1e-12
    if coordinates == "theta_xy":  # exact at straight too
        z = arm.evaluate(np.zeros(6))
        assert np.abs(z.solve_actuation(z.A @ tau) - tau).max() < 1e-15


def test_import_does_not_load_numba():
    code = "import sys, pcc_pin; assert 'numba' not in sys.modules, 'numba imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


FIRST_TICK = """
import sys
import numpy as np
from pcc_pin.model.presets import load_arm
from pcc_pin.sim import PCCPlant
arm = load_arm("katzschmann2019")
b = sys.modules["pcc_pin.model.backbone"]
fs = (b.chain_frames_xy, b._points, b._positions)
loaded = [list(f.signatures) for f in fs]
assert all(len(s) == 1 for s in loaded), loaded
from pcc_pin.model.arm import SoftArm
f_base = SoftArm(2, 0.1, 0.1, 1.0, 0.1, base=np.asfortranarray(np.eye(4)))  # a layout
for a in (arm, arm.with_coordinates("phi_theta"), f_base):
    q = np.full(a.nq, 0.3)
    a.tip(q), a.frames(q), PCCPlant(a).frames()
    b.backbone_points(a, q, [1, a.n_segments], [0.5, 1.0]), b.backbone_positions(a, q, [2], [0.25])
assert [f.signatures for f in fs] == loaded, [f.signatures for f in fs]
# a contact plant's step (the force dry run's world): a tip pressed on a table
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel
base = np.diag([1.0, -1.0, -1.0, 1.0])
base[2, 3] = 0.3
one = SoftArm(1, 0.2, 0.1, 0.5, 0.05, base=base, radius=0.02)
model = ContactModel.for_arm(one, friction=0.4)
table = sc.plane(point=(0, 0, 0.3 - 0.2 - 0.02 + 0.5 * (1.0 / model.stiffness) ** (2 / 3)))
plant = PCCPlant(one, scene=sc.Scene([table]), contact=model, tip_force=(0.1, 0.0, 0.0))
c = sys.modules["pcc_pin.sim.contact_pairs"]
fs = (c._start, c._stage, c._second, c._slip_reverses)
loaded = [list(f.signatures) for f in fs]
assert all(loaded), loaded
plant.step(0.005)
assert len(plant.contacts()) == 1
assert [f.signatures for f in fs] == loaded, [f.signatures for f in fs]
"""


def test_the_first_arm_loads_the_chain_frames_so_a_first_tick_compiles_nothing():
    """The compiled frames and backbone points of ``SoftArm.tip`` / ``.frames``,
    ``PCCPlant.frames`` and ``backbone_points`` (a hardware loop's tick; the force observer's:
    their lazy first call took ~20-40 ms each, a deadline miss at every run's start) are loaded
    with the first arm, and those calls match the loaded signatures (an arm's base in either
    memory order); so are a contact plant's (the force dry run's world: ~50-70 ms in its
    first step) with the plant (a fresh interpreter: nothing compiled before)."""
    subprocess.run([sys.executable, "-c", FIRST_TICK], check=True)


def test_an_arm_too_large_for_memory_is_refused(monkeypatch):
    """The Data of n = 400 would be ~2 TB: refused with the estimate, before any allocation;
    and any arm is refused when (pretend) memory is short."""
    with pytest.raises(ParameterError, match=r"n_segments = 400 .* GiB"):
        SoftArm(400, 0.01, 0.01)
    import pcc_pin.model.arm as arm_module

    monkeypatch.setattr(arm_module, "available_memory", lambda: 2 ** 20)
    with pytest.raises(ParameterError, match="n_segments = 2"):
        SoftArm(2, 0.1, 0.1)


MEASURE = """
import numpy as np, pinocchio as pin
from pcc_pin.model.charts import get_chart
from pcc_pin.model.engine import data_bytes
def rss():
    with open('/proc/self/status') as f:
        return next(int(x.split()[1]) * 1024 for x in f if x.startswith('VmRSS'))
model = get_chart('theta_xy').build_model(np.full(14, .1), np.full(14, .1), np.eye(4))
r0 = rss()
d = pin.Data(model)
print(rss() - r0, data_bytes(model.nv, model.njoints))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_memory_estimate_matches_the_data():
    """``data_bytes`` against the resident-size growth of ``pin.Data`` (nv = 154: 117 MB),
    measured by the kernel in a fresh process."""
    out = subprocess.run([sys.executable, "-c", MEASURE], capture_output=True, text=True,
                         check=True).stdout.split()
    measured, estimate = int(out[0]), int(out[1])
    assert abs(measured - estimate) < 0.05 * estimate + 3 * 2 ** 20, (measured, estimate)
