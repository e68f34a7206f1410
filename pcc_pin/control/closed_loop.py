"""The simulated closed loop: plant + estimator + IK + controller at a fixed rate, logged."""

from __future__ import annotations

import json
import math
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.lib import format as npy

from ..errors import DivergenceError, InputError, PccPinError
from ..model.arm import SoftArm
from ..model.charts import Chart, chart_for
from ..sim.pcc_plant import PCCPlant
from ..sim.plant import Plant
from .controller import PccController
from .ik import TipIK
from .loop import SimulatedClock, envelope_problem, run_ticks
from .pipeline import ControlPipeline, Tick
from .trajectories import Reference

_ARRAYS = ("t", "q", "dq", "q_des", "dq_des", "tip", "tip_des", "tau_a")


@dataclass
class Log:
    """One row per control tick: time [s], configurations [rad], tips [m], moments [N m]."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_des: np.ndarray
    dq_des: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    tau_a: np.ndarray
    n_segments: int
    coordinates: str
    lengths: np.ndarray
    base: np.ndarray
    wall_time: float = 0.0
    meta: dict = field(default_factory=dict)

    @property
    def chart(self) -> Chart:
        """The chart of the logged ``q`` (extensible when it holds 3 coordinates per
        segment)."""
        return chart_for(self.coordinates, self.n_segments,
                         self.q.ndim == 2 and self.q.shape[1] == 3 * self.n_segments)

    @property
    def tip_error(self) -> np.ndarray:
        """``|tip - tip_des|`` per tick [m]."""
        return np.linalg.norm(self.tip - self.tip_des, axis=1)

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall time."""
        span = float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0
        return span / self.wall_time if self.wall_time > 0 else math.inf

    def window(self, t0: float, t1: float = math.inf) -> np.ndarray:
        """Boolean mask of the ticks with ``t0 <= t <= t1``."""
        return (self.t >= t0) & (self.t <= t1)

    #: Per-tick arrays and scalar metadata (with their types) that :meth:`save` writes;
    #: subclasses with more fields extend these.
    ARRAY_FIELDS: ClassVar[tuple[str, ...]] = _ARRAYS
    META_FIELDS: ClassVar[dict[str, Any]] = {"n_segments": int, "coordinates": str,
                                             "wall_time": float}

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` (loadable with :meth:`load`)."""
        path = Path(path)
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.ARRAY_FIELDS},
                            **{k: getattr(self, k) for k in self.META_FIELDS},
                            lengths=self.lengths, base=self.base)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Log:
        """Read a log written by :meth:`save` (``.npz``) or streamed by :class:`LogStream`
        (the format is recognised from the file's first bytes); a missing or foreign file is a
        clear error. A stream cut short (the process died) reads back to its last complete
        chunk, with ``meta["incomplete"] = True``."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"log file {str(path)!r} does not exist")
        try:
            with open(path, "rb") as f:
                if f.read(len(npy.MAGIC_PREFIX)) == npy.MAGIC_PREFIX:
                    f.seek(0)
                    return cls._from_stream(f)
            with np.load(path) as z:
                return cls(**{k: z[k] for k in cls.ARRAY_FIELDS},
                           **{k: kind(z[k]) for k, kind in cls.META_FIELDS.items()},
                           lengths=z["lengths"], base=z["base"])
        except (KeyError, ValueError, OSError, TypeError) as exc:
            # numpy reads any other file as pickled data and says how to unpickle it: no
            reason = ("not a NumPy .npz or log stream" if "pickle" in str(exc)
                      else str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
            raise InputError(f"{str(path)!r} is not a {cls.__name__} file (a closed-loop "
                             f".npz or a hardware log): {reason}") from exc

    @classmethod
    def _from_stream(cls, f: Any) -> Log:
        """The log in an open :class:`LogStream` file (see its format)."""
        header = _read_json(f)
        if header.get("format") != LogStream.FORMAT:
            raise ValueError("no pcc-pin log stream header")
        descr = [tuple(d[:2]) + ((tuple(d[2]),) if len(d) > 2 else ()) for d in header["dtype"]]
        chunks, trailer = [np.zeros(0, npy.descr_to_dtype(descr))], None
        while True:
            try:
                a = npy.read_array(f, allow_pickle=False)
            except ValueError:  # end of file, or a chunk cut short: keep what is complete
                break
            if a.dtype == np.uint8:
                trailer = json.loads(a.tobytes().decode("utf-8"))
                break
            chunks.append(a)
        rows = np.concatenate(chunks)
        values = {**header["fields"], **(trailer or {}).get("fields", {})}
        meta = {**header.get("meta", {}), **(trailer or {}).get("meta", {})}
        if trailer is None:
            meta["incomplete"] = True
        return cls(**{k: np.ascontiguousarray(rows[k]) for k in cls.ARRAY_FIELDS},
                   **{k: kind(values[k]) for k, kind in cls.META_FIELDS.items() if k in values},
                   lengths=np.array(header["lengths"], float),
                   base=np.array(header["base"], float), meta=meta)


class _Recorder:
    """The closed loop's rows, in memory (with a progress bar if ``progress``)."""

    def __init__(self, n_ticks: int, nq: int, progress: bool = False) -> None:
        self.k = 0
        self.t = np.zeros(n_ticks)
        self.rows = {name: np.zeros((n_ticks, 3 if "tip" in name else nq))
                     for name in _ARRAYS[1:]}
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=n_ticks, unit="tick", desc="closed loop", mininterval=0.5,
                            leave=False)

    def add(self, t: float, tick: Tick, command: object = None) -> None:
        k = self.k
        self.t[k] = t
        for name, arr in self.rows.items():
            arr[k] = getattr(tick, name)
        self.k += 1
        if self.bar is not None and k % 100 == 0:
            self.bar.update(min(100, self.t.size - self.bar.n))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def log(self, arm: SoftArm, wall: float, **meta: object) -> Log:
        k = self.k
        return Log(t=self.t[:k], **{n: a[:k] for n, a in self.rows.items()},
                   n_segments=arm.n_segments, coordinates=arm.coordinates,
                   lengths=arm.lengths.copy(), base=arm.base.copy(), wall_time=wall, meta=meta)


def _read_json(f: Any) -> dict:
    a = npy.read_array(f, allow_pickle=False)
    if a.dtype != np.uint8 or a.ndim != 1:
        raise ValueError("expected a JSON record (a uint8 array)")
    return json.loads(a.tobytes().decode("utf-8"))


def _json_array(record: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(record, default=str).encode("utf-8"), dtype=np.uint8)


class LogStream:
    """A log written while it grows: crash-safe, in constant memory; :meth:`Log.load` reads it.

    Format: numpy's own ``.npy`` format (``numpy.lib.format``), several arrays one after
    the other in one file:

    1. a header, a ``uint8`` array holding UTF-8 JSON: ``{"format": "pcc-pin log stream",
       "version": 1, "class": ..., "dtype": [...], "fields": {scalars known at the start},
       "lengths": [...], "base": [[...]], "meta": {...}}``;
    2. chunks: structured arrays of ``dtype`` (one field per per-tick array, one row per
       tick), each appended and flushed to the operating system by :meth:`write`;
    3. at a clean end, a trailer: ``uint8`` JSON ``{"fields": {...}, "meta": {...}}`` with what
       is known only then (``wall_time``, a stop reason, ...).

    A process that dies loses only what it had not written: the file reads back to its last
    complete chunk. Everything but the trailer is flushed to the operating system at once;
    :meth:`close` also syncs it to the disk.

    Args:
        path: the file (created, or truncated).
        dtype: the rows' structured dtype.
        log: a log of the class and with the scalar fields to record (its arrays are ignored).
    """

    FORMAT = "pcc-pin log stream"

    def __init__(self, path: str | Path, dtype: np.dtype, log: Log) -> None:
        self.path = Path(path)
        self.dtype = np.dtype(dtype)
        self._f = open(self.path, "wb")  # noqa: SIM115 - closed by close()
        fields = {k: getattr(log, k) for k in type(log).META_FIELDS}
        self._write(_json_array({
            "format": self.FORMAT, "version": 1, "class": type(log).__name__,
            "dtype": npy.dtype_to_descr(self.dtype), "fields": fields,
            "lengths": np.asarray(log.lengths).tolist(), "base": np.asarray(log.base).tolist(),
            "meta": log.meta}))

    def _write(self, a: np.ndarray) -> None:
        npy.write_array(self._f, a, allow_pickle=False)
        self._f.flush()

    def write(self, rows: np.ndarray) -> None:
        """Append one chunk of rows (a structured array of :attr:`dtype`)."""
        if rows.dtype != self.dtype:
            raise InputError(f"rows must have the stream's dtype {self.dtype}, got {rows.dtype}")
        self._write(rows)

    def close(self, fields: dict | None = None, meta: dict | None = None) -> None:
        """Write the trailer (scalar ``fields`` known at the end, ``meta``), sync, close."""
        if self._f.closed:
            return
        try:
            self._write(_json_array({"fields": fields or {}, "meta": meta or {}}))
            os.fsync(self._f.fileno())
        finally:
            self._f.close()


class TorqueRig:
    """The simulated closed loop's rig: ``plant`` seen as frames and driven by the moments
    themselves (:class:`~pcc_pin.control.loop.Rig`).

    Args:
        plant: the simulated arm; arm: the controller's (its layout tells moments from forces).
        max_moment [N m], max_force [N]: the envelope (:func:`envelope_problem`).
        reach: the farthest the tip may be from the base [m].
    """

    def __init__(self, plant: Plant, arm: SoftArm, max_moment: float, max_force: float,
                 reach: float) -> None:
        self.plant = plant
        self.t0 = plant.time
        self.axial = arm.layout.axial_index
        self.max_moment, self.max_force, self.reach = max_moment, max_force, reach
        self.base = arm.base[:3, 3].copy()

    def read(self, now: float) -> tuple[float, None, list[np.ndarray]]:
        return self.t0 + now, None, self.plant.frames()

    def command(self, now: float, tick: Tick) -> tuple[Tick, np.ndarray]:
        why = envelope_problem(tick.tau_a, self.axial, self.max_moment, self.max_force)
        if why is None and not math.hypot(*(tick.tip - self.base).tolist()) <= self.reach:
            why = f"the tip farther than {self.reach:.3g} m from the base"
        if why is not None:
            raise DivergenceError(f"closed loop diverged at t = {self.t0 + now:.3f} s: {why}, "
                                  f"tip {np.round(tick.tip, 3).tolist()}")
        return tick, tick.tau_a

    def send(self, now: float, tau_a: np.ndarray) -> None:
        self.plant.apply(tau_a)

    def step(self, dt: float) -> None:
        self.plant.step(dt)


def run_closed_loop(plant: Plant, arm: SoftArm, reference: Reference, duration: float,
                    rate_hz: float = 1000.0, *, pipeline: ControlPipeline | None = None,
                    progress: bool = True, max_moment: float = 100.0,
                    max_tip_distance: float | None = None, max_force: float = 100.0) -> Log:
    """Run ``plant`` under the paper's controller for ``duration`` [s] at ``rate_hz``.

    Each tick (:func:`~pcc_pin.control.loop.run_ticks`, the hardware loop's, on a
    :class:`TorqueRig` and a simulated clock): read ``plant.frames()``, estimate,
    reference/IK, control, check, ``plant.apply``, ``plant.step(1 / rate_hz)``. Any
    ``Plant`` works: nothing else of it is touched. The default pipeline's gains are designed
    for ``rate_hz`` (:func:`~pcc_pin.control.gains.default_gains`); before the first tick the
    reference is checked (:meth:`ControlPipeline.check_reference`: a tip target within reach,
    a configuration within the curvature limit).

    Raises:
        DivergenceError: a non-finite or out-of-envelope value (moments above ``max_moment``
            N m, axial forces of an extensible arm above ``max_force`` N, tip farther than
            ``max_tip_distance`` from the base, default twice the arm's length); the message
            names the likely cause and what to change, the partial log is attached as
            ``exc.log``.
        InputError: bad arguments, a reference out of reach, a controller designed for
            another rate, or a plant whose S_0 differs from ``arm.base``.
        UnstableGainsError: the default controller's check (see :class:`PccController`).
    """
    if not (0 < duration < math.inf and 0 < rate_hz < math.inf):
        raise InputError(f"duration and rate_hz must be finite and > 0, got {duration}, "
                         f"{rate_hz}")
    if round(duration * rate_hz) < 1:
        raise InputError(f"duration {duration} s at {rate_hz} Hz is less than one tick")
    if getattr(plant, "n_segments", None) != arm.n_segments:
        raise InputError(f"plant has {getattr(plant, 'n_segments', None)} segments, "
                         f"arm has {arm.n_segments}")
    pipe = pipeline or ControlPipeline(arm, reference, rate_hz=rate_hz)
    designed = getattr(getattr(pipe, "controller", None), "rate_hz", rate_hz)
    if not math.isclose(designed, rate_hz, rel_tol=1e-9):
        raise InputError(f"the controller was designed for {designed:g} Hz but the loop runs "
                         f"at {rate_hz:g} Hz: build it with PccController(..., "
                         f"rate_hz={rate_hz:g})")
    if hasattr(pipe, "check_reference"):  # any object with tick(t, frames) -> Tick runs
        pipe.check_reference(duration)
    n_ticks = int(round(duration * rate_hz))
    reach = 2.0 * float(arm.lengths.sum()) if max_tip_distance is None else max_tip_distance
    rig = TorqueRig(plant, arm, max_moment, max_force, reach)
    rec = _Recorder(n_ticks, arm.nq, progress)
    start = _time.perf_counter()
    try:
        run_ticks(pipe, rig, SimulatedClock(rate_hz, n_ticks), rec)
    except DivergenceError as exc:
        err = DivergenceError(f"{str(exc).splitlines()[0]}; "
                              f"{likely_cause(pipe, plant, rate_hz)}")
        err.log = rec.log(arm, _time.perf_counter() - start)  # type: ignore[attr-defined]
        raise err from exc
    except PccPinError as exc:
        exc.log = rec.log(arm, _time.perf_counter() - start)  # type: ignore[attr-defined]
        raise
    finally:
        rec.close()
    return rec.log(arm, _time.perf_counter() - start, rate_hz=rate_hz)


def _same_arm(a: SoftArm, b: SoftArm) -> bool:
    """The same physical arm (any coordinates)."""
    return (a.n_segments == b.n_segments and all(
        np.allclose(getattr(a, k), getattr(b, k), rtol=1e-9, atol=0.0)
        for k in ("lengths", "masses", "stiffnesses", "dampings", "base", "gravity_vector")))


def likely_cause(pipe: ControlPipeline, plant: Plant, rate_hz: float) -> str:
    """One clause on why a loop with ``pipe`` on ``plant`` at ``rate_hz`` diverged and what to
    change: gains beyond the stable bound at this rate, a target at the arm's limit, or the
    model far from the plant (checked in that order); for a pipeline without a
    :class:`PccController` and a :class:`TipIK`, only the last."""
    ctl = getattr(pipe, "controller", None)
    if not isinstance(ctl, PccController) or not isinstance(getattr(pipe, "ik", None), TipIK):
        return ("likely cause: the model far from the plant or the pipeline's own gains "
                "(not a PccController pipeline: no stability check here)")
    arm = ctl.arm
    lm = ctl.loop_model()
    rho = lm.margin(ctl.kp, ctl.kd)
    if not lm.stable(ctl.kp, ctl.kd):
        s = lm.stable_scale(ctl.kp, ctl.kd)
        bound = (f"stable below {s:.3g}x of them" if s > 0 else
                 "no scale of them is stable")
        return (f"likely cause: the gains are beyond the stable bound at {rate_hz:g} Hz "
                f"(spectral radius {rho:.4g}, {bound}); use default_gains(arm, {rate_hz:g}) "
                "or lower kp, kd, or raise the rate")
    ik = pipe.ik
    if pipe.kind == "tip":
        theta = np.hypot(ik.c[0::2], ik.c[1::2])
        on = np.nonzero(theta >= ik.theta_max * (1 - 1e-9))[0]
        if on.size:
            return (f"likely cause: a target out of reach (the IK holds segment(s) "
                    f"{(on + 1).tolist()} on the curvature limit theta_max = "
                    f"{ik.theta_max:.3g} rad): move or scale the reference")
    g = lm.stable_scale(ctl.kp, ctl.kd)
    if isinstance(plant, PCCPlant) and _same_arm(plant.arm, arm):
        return (f"likely cause: a motion far from the linearised states or a reference too "
                f"fast (the model is the plant's and the gains have a gain margin of {g:.3g} "
                f"at {rate_hz:g} Hz): slow the reference or lower the gains "
                f"(default_gains(arm, {rate_hz:g}, gain_margin=4))")
    return (f"likely cause: the model far from the plant (on the model the gains have a gain "
            f"margin of {g:.3g} at {rate_hz:g} Hz): identify the arm on this plant "
            f"(identify_from_steps) or lower the gains (default_gains(arm, {rate_hz:g}, "
            f"gain_margin=4))")
