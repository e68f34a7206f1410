"""Simulated valves: pressures -> segment moments -> a simulated plant, with lag and dead time.

Valve dynamics, in *plant time* (``plant.time`` [s]): a command sent at ``t_c`` becomes the
valves' target at ``t_c + dead_time``; the chamber pressures follow the target as a
first-order lag, ``dp/dt = (p_target - p) / lag`` (``lag = 0``: instantly), integrated exactly
between target switches. The moment held on the plant is ``tau_a = layout.moments(p)``.

Call order in a loop: ``send(p)`` (which brings the valves up to ``plant.time`` and applies the
moment), then ``plant.step(dt)``. The moment is held constant during a step; with lag or dead
time, call :meth:`SimulatedValves.update` before each extra ``plant.step`` so the held moment
follows the valves between sends. If ``plant.time`` goes backwards (``plant.reset()``), the
valves restart vented at the new time.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ...errors import ParameterError
from ...sim.plant import Plant
from .backends import ValveBackend
from .chambers import ChamberLayout


class SimulatedValves(ValveBackend):
    """Valves of ``layout`` acting on ``plant`` through ``layout.moments``.

    Args:
        plant: the simulated arm (``n_segments`` must match the layout's).
        layout: chambers, gains and pressure range (``p_min``, ``p_max`` are the backend's).
        lag: first-order time constant of every valve [s] (>= 0).
        dead_time: transport delay from command to valve target [s] (>= 0).
        max_slew: see :class:`~pcc_pin.hardware.valves.backends.ValveBackend` (checked in
            plant time).
    """

    def __init__(self, plant: Plant, layout: ChamberLayout, lag: float = 0.0,
                 dead_time: float = 0.0, *, max_slew: float | None = None) -> None:
        super().__init__(layout.n_chambers, p_min=layout.p_min, p_max=layout.p_max,
                         max_slew=max_slew)
        if plant.n_segments != layout.n_segments:
            raise ParameterError(f"plant has {plant.n_segments} segments but the layout has "
                                 f"{layout.n_segments}")
        for name, v in (("lag", lag), ("dead_time", dead_time)):
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} must be >= 0 [s], got {v}")
        self.plant, self.layout = plant, layout
        self.lag, self.dead_time = float(lag), float(dead_time)
        self._reset_state(plant.time)

    def _reset_state(self, t: float) -> None:
        self._p = np.zeros(self.n_chambers)  # current chamber pressures [bar]
        self._target = np.zeros(self.n_chambers)
        self._t_state = t
        self._queue: deque[tuple[float, np.ndarray]] = deque()  # (effective time, command)

    def now(self) -> float:
        return float(self.plant.time)

    @property
    def pressures(self) -> np.ndarray:
        """The chamber pressures [bar] at the last update (what acts on the plant)."""
        return self._p.copy()

    def _relax(self, t: float) -> None:
        """Advance the lag from ``_t_state`` to ``t`` toward the current target (exact)."""
        dt = t - self._t_state
        if dt > 0:
            if self.lag == 0.0:
                self._p = self._target.copy()
            else:
                self._p = self._target + (self._p - self._target) * math.exp(-dt / self.lag)
            self._t_state = t
        elif self.lag == 0.0:  # same instant: an instantaneous valve is already there
            self._p = self._target.copy()

    def update(self) -> None:
        """Bring the valves up to ``plant.time`` and apply their moment to the plant."""
        t = float(self.plant.time)
        if t < self._t_state:
            self._reset_state(t)
        while self._queue and self._queue[0][0] <= t:
            t_eff, command = self._queue.popleft()
            self._relax(t_eff)
            self._target = command
            if self.lag == 0.0:
                self._p = command.copy()
        self._relax(t)
        self.plant.apply(self.layout.moments(self._p))

    def step(self, dt: float) -> None:
        """Step the plant by ``dt`` [s] under the chambers' pressures (the hardware loop's
        simulated world: :func:`~pcc_pin.hardware.loop.run_loop`)."""
        self.update()
        self.plant.step(dt)

    def _write(self, pressures_bar: np.ndarray) -> None:
        t = float(self.plant.time)
        if t < self._t_state:
            self._reset_state(t)
        self._queue.append((t + self.dead_time, pressures_bar.copy()))
        self.update()

    def _release(self) -> None:
        """Nothing to free; the vent sent by close() keeps acting through lag/dead time."""
