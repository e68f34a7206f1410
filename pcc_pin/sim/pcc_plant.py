"""The PCC model (16) itself as a plant, one linearly implicit step per control period."""

from __future__ import annotations

import math

import numpy as np

from ..errors import DivergenceError, InputError, NonFiniteError, ParameterError
from ..model.arm import SoftArm
from ..model.backbone import chain_frames_xy, slots
from ..model.loads import Wrenches
from ..model.stepper import Attempt, PlantStepper
from ..validation import as_vector
from .contact import ContactForces, ContactModel, Contacts
from .contact_bodies import stick_step
from .contact_log import ContactRecord
from .contact_pairs import ContactPairs
from .forces import Loads, PointLoad, Value, loads_of
from .scene import Scene

#: The methods of ``PCCPlant``'s step (its ``method``): ``"ra34pw2"``, the default, and
#: ``"ros2"``, the two-stage step it took before (``PCCPlant``'s docstring).
METHODS = ("ra34pw2", "ros2")

#: Default largest step [s]: one step per period of a 1 kHz loop.
MAX_STEP = 1e-3

#: Largest accepted estimate of a step's local error [rad] (``PCCPlant``: in ``q`` and, by
#: ``kernels.plant.velocity_error``, in ``v``); a step above it is
#: redone smaller (:class:`AdaptiveSteps`, down to ``max_step / 2**MAX_HALVINGS``). Derived from
#: what a closed loop judged at 1 % of the length (~1e-2 rad of bend) may take: a loop
#: excited every tick (an unblended moving reference) takes its steps near the tolerance, so
#: the plant drifts by up to ``tol / h`` [rad/s], which the loop rejects with its slowest
#: time constant (~0.5 s: twice ``feedback.TIME_CONSTANT_TARGET``): ``tol = 2e-6`` rad at
#: 1 ms keeps that at ~2e-3 rad, a fifth of the target (at 1e-5 four of 64 random arms at
#: 200 Hz missed it by the plant's error alone, 1.1-3.9 % against 0.23-0.43 % with 20 us
#: steps; issue 20). An undamped point-mass arm released from a bend excites modes of
#: ~1e3 rad/s and ~300 rad/s amplitude, whose estimate is ~2e-2 rad at 1 ms and which would
#: grow unresolved; the lemniscate (22) on the Sec. VI arm stays below it but for 0.3 % of
#: its steps.
STEP_TOLERANCE = 2e-6

#: Most halvings of the step size below ``max_step``: the smallest step is
#: ``max_step / 2**MAX_HALVINGS`` (1 ms / 2^12 = 0.24 us), taken whatever its estimate.
MAX_HALVINGS = 12

#: The step-size controller (Hairer, Norsett and Wanner, *Solving ODE I*, II.4): the error
#: estimate ``err`` is the distance to an embedded solution of lower order, ``~ c h^p``
#: (``p = AdaptiveSteps.error_order``: 3 for ``PCCPlant``'s RA34PW2, 2 for ``HybridPlant``'s
#: ROS2), so after an accepted step of ``h`` the next is ``h min(GROW, max(1, SAFETY (tol /
#: err)^(1/p)))`` (not growing right after a rejection; not shrinking either: a step within
#: ``tol`` stays, as a period that passes whole stays one step), at most ``max_step``, and a
#: rejected one is redone with ``h max(SHRINK, SAFETY (tol / err)^(1/p))``. ``SAFETY = 0.6``
#: aims at ``0.36 tol`` for ROS2 (``0.22 tol`` for RA34PW2); for ROS2 a run's global error
#: then stays at or below that of redoing each
#: period in halves (its steps ``max_step / 2^k``, between ``0.5`` and ``1`` of the largest
#: within ``tol``), where 0.9 made it 1.5x larger and 0.7 1.07x on a stiff, damped arm
#: given input jumps (``scripts/bench_step_control.py``); ``GROW`` and ``SHRINK`` bound a
#: change where ``c`` itself changes (a contact starts, an input jumps).
SAFETY, GROW, SHRINK = 0.6, 2.0, 0.2

#: ``gamma`` of the two-stage Rosenbrock method ROS2 (``HybridPlant``'s step), the smaller
#: root of ``g^2 - 2 g + 1/2`` (``kernels.ROS2_GAMMA``, here without loading the kernels).
ROS2_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)

#: With ``reuse_derivatives`` (:class:`PCCPlant`), steps reuse the inertial derivatives of
#: the last step that computed them only while each estimate is at most ``REUSE_BELOW * tol``,
#: from one ``step(dt)`` to the next too: where the error control does not bind (a step at
#: ``max_step``, its estimate far below the controller's aim, ~0.22 ``tol``) the stale
#: derivatives moved no tip by a micrometre, but near the tolerance (after a moment jump) they
#: did: reusing up to ``tol`` left the environments' tips 1.1-45x further from a tight
#: reference under random moments (up to 0.27 mm against 0.041), up to 0.22 ``tol`` 0.7-14x; at
#: 0.05 within 2.7x (0.002-0.041 mm, as without reuse, and carried from call to call the same
#: to the micrometre as refreshed per call, 48 episodes), 1.17-1.37x faster where a period
#: passes in 1 ms steps, 0.96-1.10x under random moments, carried 1.02-1.06x more (README:
#: ``scripts/env_plant_accuracy.py``, ``bench_envs.py``). Their age needs no bound: RA34PW2
#: and its embedded solution keep their orders for any ``W``, so a step's estimate is that of
#: the step it took with them, refreshed once it rises (in one call their age was unbounded
#: already, ``dt / max_step`` steps; ``B``, springs, damping, moments are never reused). In
#: fixed steps (no estimate) each call starts fresh.
REUSE_BELOW = 0.05


class AdaptiveSteps:
    """``step(dt)`` in steps whose error estimate is within :data:`STEP_TOLERANCE`, their size
    chosen by the controller (:data:`SAFETY`) and carried from call to call, each at most
    ``max_step`` and the last landing on ``dt``, for a plant whose :meth:`_attempt` takes one
    step; shared by :class:`PCCPlant` and :class:`~pcc_pin.sim.hybrid_plant.HybridPlant`.

    Attributes:
        steps, rejected: the steps taken and those redone smaller since the last reset.
        contact_record: the contacts after every :meth:`step` (the plant's
            :meth:`contacts`), if kept.
    """

    q: np.ndarray
    v: np.ndarray
    max_step: float
    time: float
    steps: int
    rejected: int = 0
    contact_record: ContactRecord | None = None
    _h: float = math.inf  # the controller's next step [s] (inf: max_step)
    #: Equal steps of at most ``max_step`` whatever their error estimate (``fixed_step``).
    fixed_step: bool = False
    #: The order ``p`` of the error estimate, ``err ~ c h^p`` (the controller's exponent
    #: ``1/p``): 2 for ROS2 against its embedded Euler solution (``HybridPlant``).
    error_order: int = 2

    def _restart(self) -> None:
        """``time = 0``, no steps counted, the next step ``max_step``."""
        self.time, self.steps, self.rejected, self._h = 0.0, 0, 0, math.inf

    def _attempt(self, q: np.ndarray, v: np.ndarray, h: float
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """One step of ``h`` [s]: ``(q+, v+, error estimate [rad], largest bend [rad])``;
        a non-finite result has error ``inf``."""
        raise NotImplementedError

    def contacts(self) -> Contacts | None:
        """The contacts at the current state (None without a scene)."""
        raise NotImplementedError

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s] (:meth:`_steps` with :meth:`_period`'s attempts), then the
        contacts into :attr:`contact_record` (if kept).

        Raises:
            DivergenceError: the state became non-finite, or a segment bent past 2 pi (an
                input far outside the model's range).
        """
        if not 0 < dt < math.inf:
            raise ParameterError(f"dt must be a finite number > 0 [s], got {dt}")
        self.q, self.v = self._steps(self._period(), self.q, self.v, dt)
        if self.contact_record is not None:
            self.contact_record.add(self.time, self.contacts())

    def _tolerance(self) -> float:
        """The largest error estimate a step is taken with [rad]: :data:`STEP_TOLERANCE`, inf
        with :attr:`fixed_step`."""
        return math.inf if self.fixed_step else STEP_TOLERANCE

    def _period(self) -> Attempt:
        """The attempts of one :meth:`step` call (here :meth:`_attempt`)."""
        return self._attempt

    def _steps(self, attempt: Attempt, q: np.ndarray, v: np.ndarray, dt: float
               ) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` after ``dt`` [s] from ``(q, v)`` at :attr:`time` in steps of
        ``attempt``: each of ``rest / ceil(rest / h)`` (``h`` the controller's, ``rest`` what
        is left of ``dt``), redone smaller while its estimate exceeds :data:`STEP_TOLERANCE`
        (down to ``max_step / 2**MAX_HALVINGS``, taken if finite); :attr:`time` follows.
        With :attr:`fixed_step` the tolerance is inf: a finite step is taken whatever its
        estimate, and only a non-finite one is redone smaller (the next ones growing back
        to ``max_step`` by :data:`GROW`)."""
        tol, h_max, p = self._tolerance(), self.max_step, 1.0 / self.error_order
        h_min, inf, ceil, turn = h_max * 0.5 ** MAX_HALVINGS, math.inf, math.ceil, 2 * math.pi
        t0, done, h, grow = self.time, 0.0, min(self._h, h_max), GROW
        while done < dt:
            rest = dt - done
            hs = rest / max(1, ceil(rest / h - 1e-9))
            q1, v1, err, bend = attempt(q, v, hs)
            if bend >= turn:  # the map m jumps there (b changes sign): no model beyond
                raise DivergenceError(
                    f"{type(self).__name__}: a segment bent by {bend:.2f} rad at t = "
                    f"{self.time:.4f} s, past 2 pi, where the PCC model degenerates: the "
                    "moments held are too large")
            if err < inf and (err <= tol or hs <= h_min * (1 + 1e-9)):
                q, v, done = q1, v1, done + hs if hs < rest else dt
                self.steps += 1
                self.time = t0 + done
                # from h_max the next is h_max whatever f >= 1 (grow is): no power needed
                f = grow if err <= 0.0 or hs >= h_max else min(grow, SAFETY * (tol / err) ** p)
                h, grow = min(h_max, hs * max(1.0, f)), GROW
                continue
            if hs <= h_min * (1 + 1e-9):
                raise DivergenceError(f"{type(self).__name__} diverged at t = {self.time:.4f} s")
            self.rejected += 1
            f = SAFETY * (tol / err) ** p if err < math.inf else SHRINK
            h, grow = max(h_min, hs * max(SHRINK, f)), 1.0
        self._h = h
        return q, v


class PCCPlant(AdaptiveSteps):
    """``B qdd + C qd + G + K q + D qd = A tau_a`` (16), one linearly implicit step a period.

    The step (``ArmState.step``) is the four-stage Rosenbrock-W method RA34PW2 (ROS34PW2 of
    Rang and Angermann, BIT 45, 2005; coefficients and Hairer and Wanner's form in
    :mod:`pcc_pin.model.kernels.plant`) on ``y = (q, v)``, ``y' = f(y) = (v, a(q, v))``, with
    ``W`` the Jacobian ``df/dy`` from the analytic derivatives (one
    ``computeRNEADerivatives``, ``kernels.e_plant_jacobian``; the inertial terms' taken at
    ``qdd = 0``), ``g = 0.4358665215``:

        (I - g h W) z_i = g (f(y + h sum_{j<i} a_ij z_j) + sum_{j<i} c_ij z_j),  i = 1..4,
        y+ = y + h sum_i m_i z_i

    One LU of the ``n x n`` reduced matrix ``B + g h (dID/dv + D) + g^2 h^2 dR/dq`` serves
    all four stages; the cost is one Jacobian and three forward dynamics. Third order for any
    ``W`` (a W-method), so the terms left out of ``W`` and the option below keep the order;
    L-stable and stiffly accurate: stable for any ``h`` however stiff the springs (the
    point-mass ``B`` has eigenvalues down to ~1e-7 of its largest) and the damping
    (overdamped modes to ~-1e7 1/s vanish in one step instead of ringing). The error estimate
    is the distance ``e = y+ - y^`` to the embedded second-order solution (``~ h^3``), in the
    norm ``max(max_i |e_q,i|, min(sqrt(e_v^T M e_v / k_min), max_i |(D^-1 M e_v)_i|))``
    (``kernels.plant.velocity_error``): the velocities' part is the swing the velocity error
    makes, ``dv / w`` in a mode that rings at ``w`` (the largest displacement of one
    coordinate whose spring, ``k_min`` the arm's smallest stiffness, would hold the error's
    kinetic energy) and ``dv b / beta`` in one that its damping stops first (the light,
    overdamped modes of the point-mass ``B``, whose velocity errors are large at any ``h``
    but move nothing), so the slow modes' velocity errors weigh most (issue 20: with the
    angles alone, arm 35 of seed 50321 was off by 4.3 % of its length on the unblended moving
    reference). With ``reuse_derivatives``, a step after an accepted one (in the same
    ``step(dt)`` or, under error control, the last) whose estimate was at most
    :data:`REUSE_BELOW` of the tolerance reuses the last computed inertial derivatives
    ``dID/dq``, ``dID/dqd`` (gravity, Coriolis, centrifugal terms) and takes all else at its
    own state (``B``, the springs, damping, actuation, the contacts' Jacobians): a W-step of
    the same order whose stiff terms are exact. Any other step's successor, and the first
    after :meth:`reset`, :meth:`set_state` or :meth:`set_loads`, takes them afresh. Without
    damping the energy error is bounded and shrinks with ``h`` (``tests/test_pcc_plant.py``).
    The state lives in the singularity-free ``theta_xy`` coordinates whatever the arm's own
    (the physics is the same, and ``B`` stays full rank when straight).

    External forces (:mod:`.forces`): contact with a ``scene`` (:mod:`.contact`) and loads on
    the backbone (``tip_force``, ``wrenches``, ``loads``) add their generalised force ``Q`` to
    (16); the step is then the same compiled RA34PW2 with ``Q``'s Jacobians in the step matrix
    (:meth:`_forced_attempt`; the contacts' ``Q`` and Jacobians compiled too,
    :mod:`.contact_pairs`, on the pairs of tube balls and obstacles within one radius at the
    step's start), and the free one whenever no load is held and no pair is that close.

    Args:
        arm: the model; its lengths, masses, stiffness, damping, base, gravity and radii are
            used.
        max_step: largest step [s]; ``step(dt)`` takes ``ceil(dt / max_step)`` equal steps
            (default :data:`MAX_STEP`).
        scene: obstacles the arm's tube touches (:class:`~pcc_pin.sim.scene.Scene`).
        contact: the contact's parameters (default ``ContactModel.for_arm(arm)``).
        tip_force, wrenches, loads: external loads (:meth:`set_loads`).
        self_contact: the tube touches itself too, between non-adjacent segments
            (:mod:`~pcc_pin.sim.self_contact`).
        record_contacts: keep the contacts after every ``step`` in :attr:`contact_record`
            (a :class:`~pcc_pin.sim.contact_log.ContactRecord`; one more contact evaluation
            per call).
        reuse_derivatives: steps reuse an earlier accepted step's inertial derivatives
            while their estimates stay within :data:`REUSE_BELOW` of the tolerance (above;
            :meth:`PlantStepper.attempts`), saving one ``computeRNEADerivatives`` of a step's
            four Pinocchio passes; in fixed steps (tolerance inf) a call's later steps always.
            With ROS2 and the whole tolerance (the rule before) an undamped twisting arm
            spinning at ~20 rad/s drifted by 2e-3 of its energy over 0.2 s against 1-3e-5
            without (stale Coriolis terms ROS2's estimate did not see; RA34PW2's with
            :data:`REUSE_BELOW`: as without), hence off by default here; on in the
            environments' RA34PW2 under error control (``pcc_pin.envs``; README).
        method: the step, one of :data:`METHODS`: ``"ra34pw2"`` (above) or ``"ros2"``, the
            two-stage Rosenbrock-W method ROS2 (Verwer, Spee, Blom and Hundsdorfer 1999;
            ``g = 1 - 1/sqrt(2)``, second order, L-stable), ``(I - g h W) k1 = f(y)``, ``(I -
            g h W) k2 = f(y + h k1) - 2 k1``, ``y+ = y + h (3/2 k1 + 1/2 k2)`` (one forward
            dynamics instead of three), its estimate the distance in ``q`` to the embedded
            Euler solution ``y + h k1`` (``~ h^2``; the velocities' part gave the environments'
            plants 25-40 % more steps on a tracked target). Where a period passes in one
            step, 1.4-1.5x faster than RA34PW2; under random actions ~5x its steps, ~3x
            slower (``pcc_pin.envs``; ``scripts/env_plant_accuracy.py``, README).
        fixed_step: ``step(dt)`` in ``ceil(dt / max_step)`` equal steps of at most ``max_step``
            whatever their estimate (only a non-finite one is redone smaller): as stable
            (L-stable, the contacts' Jacobians in the step matrix; ``tests/test_contact.py``'s
            impact, stick/slip and passivity hold so), not as accurate. At 1 ms on
            ``scripts/bench_contact.py``'s sweep: 2.3x faster, the tip 13.9 mm off a tight
            reference at most (error control: 3.9 mm); under the environments' default
            controller 0.003-0.04 mm (3-5 um); but under moments redrawn every 10 ms 0.16-0.17
            m on the 0.33 m paper arm (4 um), and on 2 of 20 random arms (ROS2: 13) it blew
            up (``DivergenceError``) where the control's did not (README). Off by default.

    Raises:
        ParameterError: ``max_step`` not a finite number > 0.
        InputError: ``method`` not one of :data:`METHODS`.
    """

    def __init__(self, arm: SoftArm, max_step: float = MAX_STEP, *, scene: Scene | None = None,
                 contact: ContactModel | None = None, tip_force: Value = None,
                 wrenches: Wrenches | None = None, loads: list[PointLoad] = (),
                 record_contacts: bool = False, self_contact: bool = False,
                 reuse_derivatives: bool = False, method: str = "ra34pw2",
                 fixed_step: bool = False) -> None:
        if not 0 < max_step < math.inf:
            raise ParameterError(f"max_step must be a finite number > 0 [s], got {max_step}")
        if method not in METHODS:
            raise InputError(f"method must be one of {METHODS}, got {method!r}")
        self.arm = arm.with_coordinates("theta_xy")
        self.scene = scene
        self.contact = None if (scene is None or not len(scene)) and not self_contact else \
            ContactForces(self.arm, Scene() if scene is None else scene, contact, self_contact)
        self._pairs = None if self.contact is None else ContactPairs(self.contact)
        self.method = method
        self._stepper = PlantStepper(self.arm, method)
        self.reuse_derivatives, self.fixed_step = bool(reuse_derivatives), bool(fixed_step)
        self._L0 = np.ascontiguousarray(self.arm.lengths, dtype=float)
        self._slots, self._per_segment = slots(self.arm), self.arm.layout.per_segment
        self._margin, self.n_segments = float(self.arm.radii.max()), arm.n_segments
        self.set_loads(tip_force, wrenches, loads)
        self.error_order = self._stepper.error_order
        self.contact_record = ContactRecord.of(self.contact) if record_contacts else None
        self.max_step = float(max_step)
        self.base = np.ascontiguousarray(arm.base, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Straight, at rest, ``time = 0``, no moment held."""
        self.q = np.zeros(self.arm.nq)
        self.v = np.zeros(self.arm.nq)
        self.tau_a = np.zeros(self.arm.nq)
        self._restart()
        self._stepper.forget()

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the state in ``theta_xy`` coordinates ``[theta_x1, theta_y1, ...]`` (the next
        step is attempted whole again, with fresh derivatives)."""
        self.q = as_vector(q, self.arm.nq, "q").copy()
        self.v = as_vector(v, self.arm.nq, "v").copy()
        self._h = math.inf
        self._stepper.forget()

    def frames(self) -> np.ndarray:
        """World 4x4 transforms of ``S_0 .. S_n``, a new ``(n + 1, 4, 4)`` array (the Plant
        protocol's sequence; ``SoftArm.frames``, compiled: ``backbone.chain_frames_xy``)."""
        out = np.empty((self.n_segments + 1, 4, 4))
        chain_frames_xy(self.q, self._L0, self._per_segment, *self._slots, self.base, out)
        return out

    def apply(self, tau_a: np.ndarray) -> None:
        self.tau_a = as_vector(tau_a, self.arm.nq, "tau_a").copy()

    def set_loads(self, tip_force: Value = None, wrenches: Wrenches | None = None,
                  loads: list[PointLoad] = ()) -> None:
        """Hold external loads from now on (replacing those held): ``tip_force`` (3,) [N] at
        ``S_n``, ``wrenches`` ``{i: (f [N], m [N m])}`` at ``S_i`` (world axes, as
        :mod:`pcc_pin.model.loads`; each value may be a function of time [s]), and ``loads``,
        :class:`~pcc_pin.sim.forces.PointLoad` s anywhere on the backbone."""
        self.loads = Loads(self.arm, loads_of(self.n_segments, tip_force, wrenches)
                           + list(loads))
        self._stepper.forget()

    def contacts(self) -> Contacts | None:
        """The contacts at the current state (None without a scene)."""
        return None if self.contact is None else self.contact.evaluate(self.q, self.v)

    def energy(self) -> float:
        """Kinetic + gravity + elastic energy [J], with the contacts' elastic energy
        ``sum k delta^(e + 1) / (e + 1)`` (conservative when their dissipation is zero)."""
        s = self.arm.evaluate(self.q, self.v)
        out = s.kinetic_energy + s.potential_energy
        c = self.contacts()
        return out if c is None else out + c.potential(self.contact.model)

    def _attempt(self, q: np.ndarray, v: np.ndarray, h: float
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
        return self._attempts()(q, v, h)

    def _period(self) -> Attempt:
        # a subclass's own _attempt (HardContactPlant) or one set on the instance as it is
        own = getattr(self._attempt, "__func__", None) is PCCPlant._attempt
        return self._attempts(True) if own else self._attempt

    def _attempts(self, carry: bool = False) -> Attempt:
        """``attempt(q, v, h)`` under the moments held (checked here, once): the free step of
        ``PlantStepper.attempts`` (``carry``: on from the last call's, under error control)
        where no load is held and, at the attempt's start, no pair of the scene
        (:meth:`~.contact_pairs.ContactPairs.start`) nor of the tube with itself is within
        one radius; else :meth:`_forced_attempt`."""
        tol = REUSE_BELOW * self._tolerance() if self.reuse_derivatives else 0.0
        free = self._stepper.attempts(self.tau_a, tol, carry and tol < math.inf)
        if self.contact is None and not self.loads:
            return free
        pairs, margin, loads = self._pairs, self._margin, bool(self.loads)
        own = None if self.contact is None else self.contact.self_contact

        def attempt(q: np.ndarray, v: np.ndarray, h: float
                    ) -> tuple[np.ndarray, np.ndarray, float, float]:
            try:
                touching = pairs is not None and pairs.start(q, v, margin) > 0
                itself = None if own is None else self._self_pairs(q)
                if not (loads or touching or itself is not None):
                    return free(q, v, h)
                return self._forced_attempt(q, v, h, free, touching, itself)
            except (NonFiniteError, np.linalg.LinAlgError, ValueError):
                return q, v, math.inf, math.nan
        return attempt

    def _self_pairs(self, q: np.ndarray) -> np.ndarray | None:
        """The segment pairs whose tubes may touch each other within one radius at ``q``
        (the contact's ``self_contact``, if it has one), or None."""
        sc = None if self.contact is None else getattr(self.contact, "self_contact", None)
        if sc is None:
            return None
        pairs = sc.candidates(q, self._margin)
        return pairs if len(pairs) else None

    def _forced_attempt(self, q: np.ndarray, v: np.ndarray, h: float, attempt: Attempt,
                        touching: bool, itself: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The step of ``ArmState.step`` (RA34PW2, ``kernels.e_plant_jacobian``) with the external
        forces: ``Q`` on the right-hand side, ``-dQ/dq`` and ``-dQ/dqd`` in the step matrix
        ``S = B + g h (dID/dqd + D - dQ/dqd) + (g h)^2 (dID/dq + K + d(D qd)/dq - d(A tau)/dq
        - dQ/dq)`` (``dID`` at ``qdd = 0``, as there); the contacts of the candidate pairs
        (``touching``: :meth:`~.contact_pairs.ContactPairs.start` found some at the
        step's start, within one radius), the self-contacts of the segment pairs ``itself``,
        the loads without derivatives; ``attempt`` is ``PlantStepper.attempts``'."""
        m, t, tau, nodes = self.arm.nq, self.time, self.tau_a, self._stepper.nodes
        mm = m * m
        pairs = self._pairs if touching else None
        loads = self.loads if self.loads else None
        start: list[np.ndarray] = []
        own: list[Contacts] = []

        def forces(x: np.ndarray, xd: np.ndarray, stage: int) -> np.ndarray:
            out = pairs.forces(x, xd, stage) if pairs is not None else np.zeros(
                m + 2 * mm if stage == 0 else m)
            if loads is not None:
                out[:m] += loads.generalised(t + nodes[stage] * h, x, xd)
            if itself is not None:
                c = self.contact.self_contact.evaluate(x, xd, itself)
                out[:m] += c.generalised
                if stage == 0:
                    out[m: m + mm] += c.dq.ravel()
                    out[m + mm:] += c.dv.ravel()
                    own.append(c)
            if stage == 0:
                start.append(out)
            return out

        qn, vn, err, bend = attempt(q, v, h, forces)
        cm = None if pairs is None and itself is None else self.contact.model
        if cm is not None and cm.friction > 0 and err < math.inf and (
                (pairs is not None and pairs.slip_reverses(v, vn))
                or (own and own[0].slip_reverses(v, vn, cm.stiction_speed))):
            # through stick in one step: the Rosenbrock step overshoots there (friction's
            # slope jumps from ~0 to 2 mu F_n / v_s), the linearly implicit Euler step does
            # not (with the secant slope, a slide slows by the factor 1 - (mu F_n - f) /
            # (mu F_n) at most)
            ext = start[0]
            s = self.arm.evaluate(q, v)
            dIDq, dIDv, B = s.inverse_dynamics_derivatives(np.zeros(m))
            Rq = dIDq + s.K + s.damping_derivative() - s.actuation_derivative(tau) \
                - ext[m: m + mm].reshape(m, m)
            Rv = dIDv + s.D - ext[m + mm:].reshape(m, m)
            rhs = s.A @ tau - s.K @ q - s.D @ v - s.h + ext[:m]
            (qn, vn), err = stick_step(q, v, h, B, Rq, Rv, rhs), 0.0
            if not (np.isfinite(qn).all() and np.isfinite(vn).all()):
                return q, v, math.inf, math.nan
            bend = float(np.linalg.norm(self.arm.layout.pairs(qn), axis=-1).max())
        return qn, vn, err, bend
