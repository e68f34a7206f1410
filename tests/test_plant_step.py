"""PCCPlant's compiled step against the RA34PW2 and ROS2 steps written here in numpy, free
and with contacts and loads: every attempt within 1e-12, random arms, states and scenes.

The reference is the four-stage Rosenbrock-W step of ``PCCPlant``'s docstring in Hairer and
Wanner's untransformed form (each stage's right-hand side with its product ``h W sum gamma_ij
k_j``; the kernels take the transformed one, which needs none), assembled here from the
model's public quantities (``B``, ``C qd + G``, ``A``, ``K``, ``D``, the analytic ``dID/dq``,
``dID/dqd``, ``d(A tau)/dq``) and, with a scene, from the contacts of the public
``ContactForces.evaluate`` (their ``Q``, ``dQ/dq``, ``dQ/dqd``) and the loads' ``Q``: numpy
solves, none of the plant's kernels for the step itself; the published coefficients. ROS2
(``method="ros2"``) in Verwer et al.'s own form, ``(I - g h W) k1 = f(y)``, ``(I - g h W) k2 =
f(y + h k1) - 2 k1``, ``y+ = y + h (3 k1 + k2) / 2``, against the embedded ``y + h k1``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pcc_pin.model.arm import SoftArm
from pcc_pin.model.backbone import backbone_points
from pcc_pin.model.kernels import plant as tableau
from pcc_pin.sim import pcc_plant
from pcc_pin.sim import scene as sc
from pcc_pin.sim.contact import ContactModel, Surface
from pcc_pin.sim.pcc_plant import PCCPlant

H = 1e-3


def reference_step(plant: PCCPlant, q: np.ndarray, v: np.ndarray, h: float,
                   lagged: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """``(q+, v+, err)`` of RA34PW2 or ROS2 (``plant.method``; ``PCCPlant``'s docstring), or
    of the linearly implicit
    Euler step where a contact sliding faster than the stiction speed would reverse;
    ``lagged = (q0, v0)``: the W-step whose ``dID/dq``, ``dID/dqd`` are those at
    ``(q0, v0)`` (all else at ``(q, v)``: ``B``, the springs, damping, actuation, contacts).
    ``err = max(max |e_q|, min(sqrt(e_v^T B e_v / k_min), max |D^-1 B e_v|))`` of the distance
    ``e`` to the embedded solution (ROS2: the first term alone, as before RA34PW2)."""
    arm, tau, t, m = plant.arm, plant.tau_a, plant.time, plant.arm.nq

    def external(q: np.ndarray, v: np.ndarray, t: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Q = plant.loads.generalised(t, q, v) if plant.loads else np.zeros(m)
        dq, dv = np.zeros((m, m)), np.zeros((m, m))
        if plant.contact is not None:
            c = plant.contact.evaluate(q, v)
            Q, dq, dv = Q + c.generalised, c.dq, c.dv
        return Q, dq, dv

    def f(y: np.ndarray, t: float) -> np.ndarray:
        q, v = y[:m], y[m:]
        s = arm.evaluate(q, v)
        return np.concatenate([v, np.linalg.solve(s.B, s.A @ tau - s.K @ q - s.D @ v - s.h
                                                  + external(q, v, t)[0])])

    s = arm.evaluate(q, v)
    Q0, cq, cv = external(q, v, t)
    dIDq, dIDv, B = s.inverse_dynamics_derivatives(np.zeros(m))
    Rq = dIDq + s.K + s.damping_derivative() - s.actuation_derivative(tau) - cq
    Rv = dIDv + s.D - cv
    euler = np.linalg.solve(B + h * Rv + h * h * Rq, s.A @ tau - s.K @ q - s.D @ v - s.h + Q0
                            - h * (Rq @ v))  # the slide's step below: the Jacobian at (q, v)
    if lagged is not None:
        lq, lv, _ = arm.evaluate(*lagged).inverse_dynamics_derivatives(np.zeros(m))
        Rq, Rv = Rq - dIDq + lq, Rv - dIDv + lv
    W = np.block([[np.zeros((m, m)), np.eye(m)],
                  [-np.linalg.solve(B, Rq), -np.linalg.solve(B, Rv)]])
    y = np.concatenate([q, v])
    if plant.method == "ros2":
        lhs = np.eye(2 * m) - h * pcc_plant.ROS2_GAMMA * W
        k1 = np.linalg.solve(lhs, f(y, t))
        Y = y + h * k1
        if arm.extensible and (arm.lengths + Y[2:m:3] <= 0).any():
            return Y[:m], Y[m:], math.inf  # the stage's point is not a state: refused
        k2 = np.linalg.solve(lhs, f(Y, t + h) - 2.0 * k1)
        yn, e = y + h * (1.5 * k1 + 0.5 * k2), 0.5 * h * (k1 + k2)
    else:
        al, ga = tableau.RA34PW2_ALPHA, tableau.RA34PW2_GAMMAS
        lhs = np.eye(2 * m) - h * ga[0, 0] * W
        k = []
        for i in range(4):
            Y = y + sum((al[i, j] * k[j] for j in range(i)), np.zeros(2 * m))
            if arm.extensible and (arm.lengths + Y[2:m:3] <= 0).any():
                return Y[:m], Y[m:], math.inf  # a stage's point is not a state: refused
            r = h * f(Y, t + al[i].sum() * h) + h * W @ sum(
                (ga[i, j] * k[j] for j in range(i)), np.zeros(2 * m))
            k.append(np.linalg.solve(lhs, r))
        yn = y + sum(b * kj for b, kj in zip(tableau.RA34PW2_B, k))
        e = sum(b * kj for b, kj in zip(tableau.RA34PW2_B - tableau.RA34PW2_BHAT, k))
    kd, ev = np.diag(s.K), e[m:]
    swing = min(math.sqrt(ev @ B @ ev / kd[kd > 0].min()),
                float(np.abs(np.linalg.solve(s.D, B @ ev)).max()))
    err = float(np.abs(e[:m]).max())
    if plant.method != "ros2":
        err = max(err, swing)
    qn, vn = yn[:m], yn[m:]
    mo = None if plant.contact is None else plant.contact.model
    if mo is not None and mo.friction > 0:  # a slide reversed in one step: implicit Euler
        c = plant.contact.evaluate(q, v)
        for n, J in zip(c.normal, c.jacobian):
            P = np.eye(3) - np.outer(n, n)
            a, b = P @ J @ v, P @ J @ vn
            if np.linalg.norm(a) > mo.stiction_speed and a @ b < 0:
                vn = v + h * euler
                return q + h * vn, vn, 0.0
    return qn, vn, err


def _agree(plant: PCCPlant, q: np.ndarray, v: np.ndarray,
           lagged: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """The plant's attempt and the reference agree to rounding: relative to the result, within
    ``1e-13`` or ``1e-15 cond(B)`` (the two solve the same ill-conditioned systems in another
    order: ``B``'s smallest eigenvalues are ~1e-8 of its largest on extensible arms).
    ``lagged = (q0, v0)``: the second attempt of one period, after one from ``(q0, v0)``
    (whose inertial derivatives it reuses), against the reference's W-step."""
    if lagged is None:
        qn, vn, err, _ = plant._attempt(q, v, H)
    else:
        tol, pcc_plant.STEP_TOLERANCE = pcc_plant.STEP_TOLERANCE, math.inf
        try:  # the first attempt accepted, whatever its estimate
            attempt = plant._attempts()
        finally:
            pcc_plant.STEP_TOLERANCE = tol
        assert attempt(*lagged, H)[2] < math.inf
        qn, vn, err, _ = attempt(q, v, H)
    rq, rv, rerr = reference_step(plant, q, v, H, lagged)
    if rerr == math.inf:  # refused (a stage's point has a length <= 0): so must the plant
        assert err == math.inf
        return
    tol = max(1e-13, 1e-15 * np.linalg.cond(plant.arm.evaluate(q, v).B))
    for a, b in ((qn, rq), (vn, rv)):
        assert np.abs(a - b).max() <= tol * np.abs(b).max(), (np.abs(a - b).max(), tol)
    # the estimate is the difference of two solutions ~1e5 times larger on these steps:
    # rounding relative to it grows by that ratio
    assert abs(err - rerr) <= 1e-8 * rerr, (err, rerr)


def _random_arm(rng: np.random.Generator, extensible: bool) -> SoftArm:
    n = int(rng.integers(1, 5))
    k = rng.uniform(0.2, 5.0, n)
    kw = dict(extensible=True, axial_stiffness=rng.uniform(20, 200, n),
              axial_damping=rng.uniform(0.1, 1.0, n)) if extensible else {}
    return SoftArm(n, rng.uniform(0.05, 0.3, n), rng.uniform(0.02, 0.5, n), k,
                   rng.uniform(0.01, 0.3) * k, coordinates="theta_xy",
                   radius=rng.uniform(0.01, 0.03), **kw)


def _state(rng: np.random.Generator, arm: SoftArm) -> tuple[np.ndarray, np.ndarray]:
    q = rng.normal(0.0, 0.8, arm.nq)
    if arm.extensible:
        q[2::3] = rng.uniform(-0.2, 0.2, arm.n_segments) * arm.lengths
    return q, rng.normal(0.0, 2.0, arm.nq)


@pytest.mark.parametrize("method", pcc_plant.METHODS)
@pytest.mark.parametrize("extensible", [False, True])
def test_free_step_is_the_numpy_rosenbrock_step(extensible: bool, method: str) -> None:
    rng = np.random.default_rng(2501 + extensible)
    for _ in range(6):
        arm = _random_arm(rng, extensible)
        plant = PCCPlant(arm, method=method)
        for _ in range(3):
            plant.apply(rng.normal(0.0, 0.3, arm.nq))
            _agree(plant, *_state(rng, arm))


@pytest.mark.parametrize("method", pcc_plant.METHODS)
@pytest.mark.parametrize("extensible", [False, True])
def test_later_steps_of_a_period_are_the_numpy_w_step(extensible: bool, method: str) -> None:
    """An attempt after an accepted one in the same period reuses the first one's
    ``dID/dq``, ``dID/dqd`` (a Rosenbrock-W step): the reference's W-step with those taken at
    the first attempt's state, states drawn apart (not one step apart, so a step reusing the
    wrong derivatives, or fresh ones, differs by far more than rounding)."""
    rng = np.random.default_rng(2506 + extensible)
    for _ in range(6):
        arm = _random_arm(rng, extensible)
        plant = PCCPlant(arm, reuse_derivatives=True, method=method)
        plant.apply(rng.normal(0.0, 0.3, arm.nq))
        q0, v0 = _state(rng, arm)
        q, v = _state(rng, arm)
        _agree(plant, q, v, (q0, v0))
        fresh, lagged = reference_step(plant, q, v, H), reference_step(plant, q, v, H, (q0, v0))
        assert np.abs(fresh[1] - lagged[1]).max() > 1e-9  # the test tells them apart


def _close(plant: PCCPlant, got: tuple, want: tuple, q: np.ndarray, v: np.ndarray) -> bool:
    """``(q+, v+)`` of ``got`` and ``want`` within :func:`_agree`'s rounding bound."""
    tol = max(1e-13, 1e-15 * np.linalg.cond(plant.arm.evaluate(q, v).B))
    return all(np.abs(a - b).max() <= tol * np.abs(b).max() for a, b in zip(got[:2], want[:2]))


@pytest.mark.parametrize("method", pcc_plant.METHODS)
def test_the_derivatives_carry_to_the_next_call_until_a_setter_drops_them(method: str) -> None:
    """After a ``step(dt)`` whose last attempt's estimate was within ``REUSE_BELOW`` of the
    tolerance (one attempt of 10 ns from a drawn state ``(q0, v0)``: far below),
    the next call's first attempt, under other moments, is the reference's W-step with the
    derivatives at ``(q0, v0)``; after ``set_state``, ``set_loads`` or ``reset``, in fixed
    steps (no estimate to judge them by) and with the reuse turned off, the fresh step.
    States drawn apart, so the two references differ by far more than rounding."""
    rng = np.random.default_rng(2507)
    for _ in range(3):
        arm = _random_arm(rng, False)
        (q0, v0), (q, v) = _state(rng, arm), _state(rng, arm)
        for drop in ("", "set_state", "set_loads", "reset", "fixed", "reuse off"):
            plant = PCCPlant(arm, reuse_derivatives=True, method=method,
                             fixed_step=drop == "fixed")
            plant.apply(rng.normal(0.0, 0.3, arm.nq))
            plant.set_state(q0, v0)
            plant.step(1e-8)
            assert (plant.steps, plant.rejected) == (1, 0)
            assert plant._stepper._fresh[0] == (drop == "fixed")  # the premise
            if drop in ("set_state", "set_loads", "reset"):
                getattr(plant, drop)(*((q0, v0) if drop == "set_state" else ()))
            plant.reuse_derivatives = drop != "reuse off"
            plant.apply(rng.normal(0.0, 0.3, arm.nq))
            got = plant._period()(q, v, H)
            fresh = reference_step(plant, q, v, H)
            lagged = reference_step(plant, q, v, H, (q0, v0))
            assert np.abs(fresh[1] - lagged[1]).max() > 1e-9  # the test tells them apart
            assert _close(plant, got, fresh if drop else lagged, q, v), drop


def _scene_about(rng: np.random.Generator, arm: SoftArm, q: np.ndarray) -> sc.Scene:
    """A plane, a ball, a box and a cylinder, each cutting into the tube at ``q`` by up to
    half a radius at a surface point drawn for it, from a direction drawn for it."""
    sf = Surface.of(arm)
    r = float(arm.radii.min())

    def touching(size: float) -> np.ndarray:
        """Where to put an obstacle of (half) size ``size`` [m]."""
        k = int(rng.integers(len(sf.segment)))
        p = backbone_points(arm, q, sf.segment[k:k + 1], sf.fraction[k:k + 1]).position[0]
        n = rng.normal(size=3)
        return p - (size + r - rng.uniform(0.0, 0.5) * r) * n / np.linalg.norm(n), n

    c, n = touching(0.0)
    ball, a, rod = rng.uniform(0.02, 0.05), rng.uniform(0.02, 0.05), rng.uniform(0.01, 0.03)
    return sc.Scene([sc.plane(point=c, normal=n / np.linalg.norm(n)),
                     sc.sphere(ball, touching(ball)[0]),
                     sc.box((2 * a, 2 * a, 2 * a), touching(a)[0]),
                     sc.cylinder(rod, 0.3, touching(rod)[0], rpy=rng.uniform(-1, 1, 3))])


@pytest.mark.parametrize(("friction", "method"),
                         [(0.0, "ra34pw2"), (0.5, "ra34pw2"), (0.5, "ros2")])
def test_contact_step_is_the_numpy_rosenbrock_step(friction: float, method: str) -> None:
    """Arms among obstacles that cut into their tube, with a tip load that depends on the
    time: the compiled step with contacts and loads is the reference step (ROS2's second
    stage's load at ``t + h``)."""
    rng = np.random.default_rng(int(2502 + 10 * friction))
    seen = 0
    for _ in range(8):
        arm = _random_arm(rng, bool(rng.integers(2)))
        q = rng.normal(0.0, 0.6, arm.nq)
        if arm.extensible:
            q[2::3] = 0.0
        scene = _scene_about(rng, arm, q)
        model = ContactModel.for_arm(arm, friction=friction, stiction_speed=1e-2)
        plant = PCCPlant(arm, scene=scene, contact=model, reuse_derivatives=True, method=method,
                         tip_force=lambda t: np.array([0.1, -0.2, 0.05]) * math.cos(40 * t))
        plant.apply(rng.normal(0.0, 0.2, arm.nq))
        plant.time = rng.uniform(0, 1)
        v = rng.normal(0.0, 0.5, arm.nq)
        c = plant.contacts()
        seen += len(c) > 0
        _agree(plant, q, v)
        # the period's second attempt (from a state 5 % off), reusing the inertial terms'
        # derivatives; the contacts' at its own state
        _agree(plant, q, v, (q * 1.05, v * 0.95))
    assert seen >= 6  # most draws touch something


def test_frames_are_the_models_chain() -> None:
    """The plant's compiled frames are ``SoftArm.frames`` (eqs. 1-4) at its state, random
    arms (extensible ones too) on random bases."""
    import pinocchio as pin

    rng = np.random.default_rng(2503)
    for extensible in (False, True) * 3:
        arm = _random_arm(rng, extensible)
        base = np.eye(4)
        base[:3, :3] = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
        base[:3, 3] = rng.uniform(-1, 1, 3)
        plant = PCCPlant(arm.replace(base=base))
        q = rng.normal(0.0, 1.0, arm.nq)
        if extensible:
            q[2::3] = rng.uniform(-0.2, 0.2, arm.n_segments) * arm.lengths
        plant.set_state(q, np.zeros(arm.nq))
        assert np.abs(np.array(plant.frames()) - np.array(plant.arm.frames(q))).max() < 1e-14


def test_free_steps_in_one_loop_are_the_plants_attempts() -> None:
    """``PCCPlant.step`` without a scene takes ``PlantStepper.attempts``' attempts (built once
    per call; with ``reuse_derivatives``, reusing the inertial derivatives after an accepted
    attempt whose estimate is within ``REUSE_BELOW`` of the tolerance, carried from call to
    call): bit for bit the
    steps of ``AdaptiveSteps._steps`` with such attempts built here, on a light arm released
    from a bend (the controller shrinks its steps, rejects some, grows them back); and within
    a few tolerances of the plant's own ``_attempt`` (built per attempt: the exact Jacobian at
    every step), the same number of steps within 5 %."""
    from pcc_pin.sim.pcc_plant import REUSE_BELOW, STEP_TOLERANCE

    rng = np.random.default_rng(2504)
    arm = SoftArm(2, 0.1, 0.05, 1.0, 0.05, coordinates="theta_xy")
    fast, ref, exact = (PCCPlant(arm, reuse_derivatives=True), PCCPlant(arm),
                        PCCPlant(arm))
    q0 = rng.normal(0.0, 0.8, arm.nq)
    for p in (fast, ref, exact):
        p.set_state(q0, np.zeros(arm.nq))
    dev = 0.0
    for k in range(60):
        tau = 0.02 * np.sin(k + np.arange(arm.nq))
        for p in (fast, ref, exact):
            p.apply(tau)
        fast.step(0.01)
        attempts = ref._stepper.attempts(tau, REUSE_BELOW * STEP_TOLERANCE, carry=True)
        ref.q, ref.v = ref._steps(attempts, ref.q, ref.v, 0.01)
        exact.q, exact.v = exact._steps(exact._attempt, exact.q, exact.v, 0.01)
        assert np.array_equal(fast.q, ref.q) and np.array_equal(fast.v, ref.v)
        assert (fast.steps, fast.rejected, fast.time) == (ref.steps, ref.rejected, ref.time)
        dev = max(dev, np.abs(fast.q - exact.q).max())
    assert fast.steps > 620 and fast.rejected > 0  # 600 periods of 1 ms, some smaller
    assert dev <= 5 * STEP_TOLERANCE and abs(fast.steps - exact.steps) <= 0.05 * exact.steps
    assert dev > 0.0  # some steps reused the derivatives (else the plants step alike)


def test_controlled_steps_land_on_periods_and_follow_the_ode() -> None:
    """A light arm released from a bend (the controller shrinks, rejects, grows): every
    attempt at most ``max_step``, each ``step(dt)`` ending on ``dt``, no accepted estimate
    above the tolerance, and the state after 0.1 s within one step's tolerance of scipy's
    DOP853 (rtol 1e-11) on ``qdd = B^-1 (A tau - K q - D qd - C qd - G)`` from the model's
    public quantities (the estimate is the first-order solution's distance, well above ROS2's
    own local error: ~1e-7 rad here over ~750 steps); so too with ``step``'s W-steps."""
    from scipy.integrate import solve_ivp

    from pcc_pin.sim.pcc_plant import MAX_HALVINGS, STEP_TOLERANCE

    rng = np.random.default_rng(2505)
    arm = SoftArm(2, 0.1, 0.05, 1.0, 0.05, coordinates="theta_xy")
    plant = PCCPlant(arm)
    q0 = rng.normal(0.0, 0.8, arm.nq)
    plant.set_state(q0, np.zeros(arm.nq))
    tried: list[tuple[float, float]] = []
    attempt = plant._attempt

    def spy(q: np.ndarray, v: np.ndarray, h: float) -> tuple:
        out = attempt(q, v, h)
        tried.append((h, out[2]))
        return out
    plant._attempt = spy
    for k in range(1, 51):
        n0 = len(tried)
        super(PCCPlant, plant).step(2e-3)  # the plant's own attempts, to watch them
        hs = np.array([t[0] for t in tried[n0:]])
        assert hs.max() <= plant.max_step and plant.time == pytest.approx(2e-3 * k, abs=1e-15)
    h, err = np.array(tried).T
    small = h <= plant.max_step * 0.5 ** MAX_HALVINGS * (1 + 1e-9)
    assert plant.rejected == np.count_nonzero((err > STEP_TOLERANCE) & ~small) > 0
    assert plant.steps == len(tried) - plant.rejected

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        q, v = y[:arm.nq], y[arm.nq:]
        s = arm.evaluate(q, v)
        return np.concatenate([v, np.linalg.solve(s.B, -s.K @ q - s.D @ v - s.h)])
    ref = solve_ivp(f, (0.0, 0.1), np.concatenate([q0, np.zeros(arm.nq)]), method="DOP853",
                    rtol=1e-11, atol=1e-12).y[:arm.nq, -1]
    dev = np.abs(plant.q - ref).max()
    assert dev <= STEP_TOLERANCE, (dev, plant.steps)
    reusing = PCCPlant(arm, reuse_derivatives=True)  # later steps reuse the derivatives
    reusing.set_state(q0, np.zeros(arm.nq))
    for _ in range(50):
        reusing.step(2e-3)
    dev_w = np.abs(reusing.q - ref).max()
    assert dev_w <= STEP_TOLERANCE, (dev_w, reusing.steps)


@pytest.mark.parametrize("method", ["ra34pw2", "ros2"])
def test_fixed_steps_are_whole_and_only_a_failed_one_is_redone(method: str) -> None:
    """``fixed_step=True`` on the light arm above, released from the same bend (where the
    error control redoes steps): every attempt is exactly ``max_step``, none redone, and the
    state is its own attempts chained bit for bit (a second plant's, called here); an
    attempt that fails (inf: here injected once) is redone at ``SHRINK`` of it, and the
    steps grow back to ``max_step``, each period still ending on its time."""
    from pcc_pin.sim.pcc_plant import SHRINK

    rng = np.random.default_rng(2505)
    arm = SoftArm(2, 0.1, 0.05, 1.0, 0.05, coordinates="theta_xy")
    q0 = rng.normal(0.0, 0.8, arm.nq)
    plant, free = PCCPlant(arm, method=method, fixed_step=True), PCCPlant(arm, method=method)
    plant.set_state(q0, np.zeros(arm.nq))
    tried: list[float] = []
    attempt, fail = plant._attempt, [False]

    def spy(q: np.ndarray, v: np.ndarray, h: float) -> tuple:
        tried.append(h)
        if fail[0]:
            fail[0] = False
            return q, v, math.inf, math.nan
        return attempt(q, v, h)
    plant._attempt = spy
    q, v = q0, np.zeros(arm.nq)
    for _ in range(20):
        plant.step(2e-3)
        for _ in range(2):
            q, v = free._attempt(q, v, 1e-3)[:2]
    assert tried == [1e-3] * 40 and plant.steps == 40 and plant.rejected == 0
    assert plant.q.tobytes() == q.tobytes() and plant.v.tobytes() == v.tobytes()
    fail[0], n0 = True, len(tried)
    for k in range(1, 4):
        plant.step(2e-3)
        assert plant.time == pytest.approx(0.04 + 2e-3 * k, abs=1e-15)
    assert plant.rejected == 1 and tried[n0: n0 + 2] == [1e-3, SHRINK * 1e-3]
    assert tried[-2:] == [1e-3, 1e-3] and np.isfinite(plant.q).all()


def test_a_method_not_offered_is_refused() -> None:
    """``method`` outside ``METHODS``: ``InputError`` naming the argument and the choices,
    before any work."""
    from pcc_pin.errors import InputError

    arm = SoftArm(1, 0.1, 0.05, 1.0, 0.05)
    for bad in ("ros3", "RA34PW2", "", None):
        with pytest.raises(InputError, match=r"method must be one of \('ra34pw2', 'ros2'\)"):
            PCCPlant(arm, method=bad)
