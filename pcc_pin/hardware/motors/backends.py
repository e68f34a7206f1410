"""The motor interface every tendon backend meets, and a CSV backend for dry runs.

A :class:`MotorBackend` is a :class:`~pcc_pin.hardware.valves.ValveBackend` whose channels
are position-controlled motors [rad]: the same checks before anything reaches a device (shape,
finite, range, optional slew, nothing written on a refusal), the same ``close`` on every way
out, except that the range is per motor, ``|u_k| <= limits_k`` [rad], and that the safe state
is not 0 but *relaxed*: :meth:`MotorBackend.vent` releases the motors' torque (the tendons
go slack; a motor driven back to 0 would still pull), which the loop's ``finally``,
``close`` and the context manager call as they vent valves.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...errors import ParameterError
from ...validation import as_vector
from ..valves.backends import CsvCommands, ValveBackend, read_csv_commands

__all__ = ["CsvMotors", "MotorBackend", "read_csv_motors"]


class MotorBackend(ValveBackend):
    """Angle set-points for ``len(limits)`` position-controlled motors.

    Args:
        limits: ``|u_k| <= limits_k`` [rad] (> 0), one per motor.
        max_slew: optional largest accepted rate of change of any set-point [rad/s].

    Subclasses implement :meth:`_write` (one validated command [rad]), :meth:`_relax`
    (release every motor's torque) and :meth:`_release` (free the device).
    """

    def __init__(self, limits: object, *, max_slew: float | None = None) -> None:
        lim = np.asarray(limits, dtype=float).reshape(-1)
        if lim.size == 0 or not np.all(np.isfinite(lim) & (lim > 0)):
            raise ParameterError(f"limits [rad] must be one number > 0 per motor, got "
                                 f"{lim.tolist()}")
        super().__init__(lim.size, p_min=-float(lim.max()), p_max=float(lim.max()),
                         max_slew=max_slew)
        self.limits = lim
        self.relaxed = True  # nothing holds until the first command

    @property
    def n_motors(self) -> int:
        """Number of motors (the base class's ``n_chambers``)."""
        return self.n_chambers

    @abstractmethod
    def _relax(self) -> None:
        """Release every motor's torque (called by :meth:`vent`)."""

    def validate(self, motors_rad: object) -> np.ndarray:
        """Return the command as a float vector, or raise (nothing is sent).

        Raises:
            ShapeError: not ``(n_motors,)``.  NonFiniteError: NaN/inf.
            ParameterError: an angle outside ``[-limits_k, limits_k]``.
        """
        u = as_vector(motors_rad, self.n_chambers, "motors [rad]")
        bad = np.flatnonzero(np.abs(u) > self.limits)
        if bad.size:
            raise ParameterError(f"motors [rad] must lie within +-limits {self.limits.tolist()};"
                                 f" motors {bad.tolist()} ask for {u[bad].tolist()} rad")
        return u

    def send(self, motors_rad: object) -> None:
        """Validate and write one angle per motor [rad] (torque on from the first write)."""
        super().send(motors_rad)
        self.relaxed = False

    def _safe_state(self) -> None:
        """Relax every motor (what :meth:`vent` does here)."""
        self._relax()
        self.relaxed = True


class CsvMotors(MotorBackend):
    """Dry-run backend: one CSV row per command or relax, nothing actuated.

    File format: a header ``t,torque,u_1,..,u_m`` then one row per :meth:`send` (``torque``
    1, the angles [rad]) or :meth:`vent` (``torque`` 0, the angles 0), ``t`` [s] from
    ``clock`` since opening, all with 17 significant digits (:func:`read_csv_motors` returns
    them exactly).
    """

    def __init__(self, path: str | Path, limits: object, *, max_slew: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(limits, max_slew=max_slew)
        self._csv = CsvCommands(
            path, ["t", "torque"] + [f"u_{k + 1}" for k in range(self.n_chambers)], clock)
        self.path = self._csv.path

    def now(self) -> float:
        return self._csv.now()

    def _row(self, torque: int, u: np.ndarray) -> None:
        self._csv.row([torque], u)

    def _write(self, motors_rad: np.ndarray) -> None:
        self._row(1, motors_rad)

    def _relax(self) -> None:
        self._row(0, np.zeros(self.n_chambers))

    def _release(self) -> None:
        self._csv.close()


def read_csv_motors(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a :class:`CsvMotors` file: ``t`` (T,) [s], ``torque`` (T,) bool, angles (T, m)
    [rad].

    Raises:
        InputError: the header is not ``t,torque,u_1,..,u_m`` or a row is malformed.
    """
    data = read_csv_commands(path, ["t", "torque"], "u_")
    return data[:, 0].copy(), data[:, 1] == 1, data[:, 2:].copy()
