"""The valve interface every backend meets, and a CSV backend for dry runs.

Safety rules held by the base class, before anything reaches a device:

* a command must have shape ``(n_chambers,)`` and be finite, and every pressure must lie in
  ``[p_min, p_max]`` [bar]; otherwise :meth:`ValveBackend.send` raises an
  :class:`~pcc_pin.errors.InputError` subclass (ShapeError, NonFiniteError, ParameterError)
  and writes *nothing*: the previous set-point stays. A bad command is a bug upstream, and
  the caller (the loop's watchdog) decides whether to vent and stop.
* with ``max_slew`` [bar/s] set, a command moving any chamber faster than that since the
  previous command vents the valves and raises :class:`~pcc_pin.errors.SafetyStop`
  (the pressure jump itself is the hazard, so the valves are not left at the old set-point).
  Venting is never slew-checked; the first command after opening is checked against 0 bar only
  if a :meth:`vent` gave the check a start time.
* :meth:`close` vents first (unless a vent was already attempted since the last command: one
  attempt, so a dead device costs one timeout, not two) and is idempotent; the context manager
  closes (so vents) on any exit, exceptions included. A closed backend raises HardwareError on
  :meth:`send`.
"""

from __future__ import annotations

import csv
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import TypeVar

import numpy as np

from ...errors import HardwareError, InputError, ParameterError, SafetyStop, ShapeError
from ...validation import as_vector

_S = TypeVar("_S", bound="ValveBackend")


class ValveBackend(ABC):
    """Pressure set-points for ``n_chambers`` proportional valves.

    Args:
        n_chambers: number of valves/chambers ``m``.
        p_min, p_max: accepted command range [bar].
        max_slew: optional largest accepted rate of change of any set-point [bar/s]
            (checked against the backend's clock, :meth:`now`); None disables the check.

    Subclasses implement :meth:`_write` (one validated command) and :meth:`_release`
    (free the device); they may override :meth:`now`.
    """

    def __init__(self, n_chambers: int, *, p_min: float = 0.0, p_max: float = 2.0,
                 max_slew: float | None = None) -> None:
        if isinstance(n_chambers, bool) or not isinstance(n_chambers, (int, np.integer)) \
                or n_chambers < 1:
            raise ParameterError(f"n_chambers must be an integer >= 1, got {n_chambers!r}")
        if not (np.isfinite(p_min) and np.isfinite(p_max) and p_max > p_min):
            raise ParameterError(f"need finite p_min < p_max [bar], got p_min={p_min}, "
                                 f"p_max={p_max}")
        if max_slew is not None and not (np.isfinite(max_slew) and max_slew > 0):
            raise ParameterError(f"max_slew must be None or > 0 [bar/s], got {max_slew}")
        self.n_chambers = int(n_chambers)
        self.p_min, self.p_max = float(p_min), float(p_max)
        self.max_slew = None if max_slew is None else float(max_slew)
        self._last = np.zeros(self.n_chambers)  # valves are assumed vented when opened
        self._t_last: float | None = None
        self._closed = False
        self._needs_vent = True  # unknown state at opening: close() vents

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def _write(self, pressures_bar: np.ndarray) -> None:
        """Send one validated command (finite, in range, shape ``(n_chambers,)``)."""

    @abstractmethod
    def _release(self) -> None:
        """Free the device (socket, file); called once, after the final vent."""

    def now(self) -> float:
        """The clock the slew check uses [s] (monotonic wall time by default)."""
        return time.monotonic()

    # ------------------------------------------------------------------------- public
    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    @property
    def last_sent(self) -> np.ndarray:
        """The last command written [bar] (zeros before the first one and after venting)."""
        return self._last.copy()

    def validate(self, pressures_bar: object) -> np.ndarray:
        """Return the command as a float vector, or raise (nothing is sent).

        Raises:
            ShapeError: not ``(n_chambers,)``.  NonFiniteError: NaN/inf.
            ParameterError: a pressure outside ``[p_min, p_max]``.
        """
        p = as_vector(pressures_bar, self.n_chambers, "pressures_bar")
        bad = np.flatnonzero((p < self.p_min) | (p > self.p_max))
        if bad.size:
            raise ParameterError(
                f"pressures_bar must lie in [{self.p_min}, {self.p_max}] bar; chambers "
                f"{bad.tolist()} ask for {p[bad].tolist()} bar")
        return p

    def send(self, pressures_bar: object) -> None:
        """Validate and write one set-point per chamber [bar].

        Raises:
            InputError subclass: malformed or out-of-range command (nothing written).
            SafetyStop: slew limit exceeded (valves vented).
            HardwareError: the device failed, or the backend is closed.
        """
        if self._closed:
            raise HardwareError(f"{type(self).__name__} is closed: cannot send")
        p = self.validate(pressures_bar)
        t = self.now()
        # a clock that went backwards (a simulated plant was reset) starts the check afresh
        if self.max_slew is not None and self._t_last is not None and t >= self._t_last:
            # a small absolute slack so a command repeated within one tick is not refused
            allowed = self.max_slew * (t - self._t_last) + 1e-9
            jump = np.abs(p - self._last)
            if np.any(jump > allowed):
                j = int(np.argmax(jump))
                self.vent()
                raise SafetyStop(
                    f"slew limit {self.max_slew} bar/s exceeded: chamber {j} jumps "
                    f"{jump[j]:.4g} bar in {t - self._t_last:.4g} s; valves vented")
        self._needs_vent = True  # before the write: part of it may reach the device
        self._write(p)
        self._last, self._t_last = p.copy(), t  # not the caller's array: it may change

    def vent(self) -> None:
        """Put the device in its safe state, :meth:`_safe_state` (no-op once closed: closing
        vented already). Counts as the vent attempt :meth:`close` would make, whether it
        succeeds or raises; the last command is then 0 (what the slew check of a following
        command starts from)."""
        if self._closed:
            return
        self._needs_vent = False
        self._safe_state()
        self._last, self._t_last = np.zeros(self.n_chambers), self.now()

    def _safe_state(self) -> None:
        """Valves: every chamber to 0 bar (a backend whose safe state is not a command, such
        as relaxed motors, overrides this)."""
        self._write(np.zeros(self.n_chambers))

    def close(self) -> None:
        """Vent (unless a vent was attempted since the last command), then release the
        device. Idempotent; the device is released even if venting fails (the vent's error is
        then raised)."""
        if self._closed:
            return
        try:
            if self._needs_vent:
                self.vent()
        finally:
            self._closed = True
            self._release()

    def __enter__(self: _S) -> _S:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class CsvValves(ValveBackend):
    """Dry-run backend: one CSV row per command, nothing actuated.

    File format: a header ``t,p_1,..,p_m`` then one row per :meth:`send` / :meth:`vent`
    (a vent is a row of zeros): ``t`` [s] from ``clock`` relative to opening, pressures [bar]
    written with 17 significant digits so :func:`read_csv_pressures` returns them exactly.

    Args:
        path: file to create (overwritten).
        n_chambers: number of chambers ``m``.
        clock: time source [s]; pass e.g. ``lambda: plant.time`` for simulated time.
        p_min, p_max, max_slew: see :class:`ValveBackend`.
    """

    def __init__(self, path: str | Path, n_chambers: int, *, p_min: float = 0.0,
                 p_max: float = 2.0, max_slew: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(n_chambers, p_min=p_min, p_max=p_max, max_slew=max_slew)
        self._csv = CsvCommands(path, ["t"] + [f"p_{j + 1}" for j in range(self.n_chambers)],
                                clock)
        self.path = self._csv.path

    def now(self) -> float:
        return self._csv.now()

    def _write(self, pressures_bar: np.ndarray) -> None:
        self._csv.row([], pressures_bar)

    def _release(self) -> None:
        self._csv.close()


class CsvCommands:
    """A dry-run backend's file: a ``header`` row, then per command the time [s] from
    ``clock`` since opening, given leading fields and the values, all with 17 significant
    digits (read back exactly); line-buffered, so a crash loses no sent row.

    Raises:
        HardwareError: the file cannot be created.
    """

    def __init__(self, path: str | Path, header: list[str], clock: Callable[[], float]
                 ) -> None:
        self.path = Path(path)
        self._clock = clock
        self._t0 = clock()
        try:
            self._file = open(self.path, "w", newline="", buffering=1)
        except OSError as exc:
            raise HardwareError(f"cannot open {self.path} for writing: {exc}") from exc
        self._writer = csv.writer(self._file)
        self._writer.writerow(header)

    def now(self) -> float:
        """Seconds since opening, by the clock given."""
        return self._clock() - self._t0

    def row(self, lead: list[object], values: np.ndarray) -> None:
        """One row: the time, ``lead``, then ``values``."""
        self._writer.writerow([f"{self.now():.17g}", *lead] + [f"{v:.17g}" for v in values])

    def close(self) -> None:
        self._file.close()


def read_csv_commands(path: str | Path, lead: list[str], prefix: str) -> np.ndarray:
    """The rows (T, len(lead) + m) of a :class:`CsvCommands` file whose header is ``lead``
    then ``{prefix}1,..,{prefix}m`` (``m >= 1``).

    Raises:
        InputError: another header (or none), or a non-numeric value; ShapeError: a row of
            another length.
    """
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    expected = ",".join(lead + [f"{prefix}1", "..", f"{prefix}m"])
    if not rows:
        raise InputError(f"{path}: empty file, expected a header {expected}")
    header = rows[0]
    m = len(header) - len(lead)
    if m < 1 or header != lead + [f"{prefix}{j + 1}" for j in range(m)]:
        raise InputError(f"{path}: header must be {expected}, got {','.join(header)}")
    width = len(header)
    body = [row for row in rows[1:] if row]
    for k, row in enumerate(body):
        if len(row) != width:
            raise ShapeError(f"{path}: row {k + 2} has {len(row)} values, expected {width}")
    try:
        return np.array([[float(v) for v in row] for row in body], dtype=float
                        ).reshape(-1, width)
    except ValueError as exc:
        raise InputError(f"{path}: non-numeric value: {exc}") from exc


def read_csv_pressures(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a :class:`CsvValves` file: ``t`` ``(T,)`` [s] and pressures ``P`` ``(T, m)`` [bar].

    Raises:
        InputError: the file does not have the ``t,p_1,..,p_m`` header or a row is malformed.
    """
    data = read_csv_commands(path, ["t"], "p_")
    return data[:, 0].copy(), data[:, 1:].copy()
