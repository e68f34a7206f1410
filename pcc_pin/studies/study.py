"""Run a study serially, in local processes, or on a Dask cluster; collect one row per spec.

Backends (one result, bit for bit, whichever runs it: the run is a pure function of its spec):

- serial: ``run_study(specs)``;
- local processes: ``run_study(specs, workers=N)``, the standard library's
  ``ProcessPoolExecutor`` (``spawn`` start method; no Dask needed);
- Dask: ``run_study(specs, client=Client(...))`` or ``client="tcp://host:8786"`` (any
  scheduler: ``LocalCluster``, ``dask-jobqueue``'s ``SLURMCluster``, ...; the ``[cluster]``
  extra). Dask is imported only on this path.

Faults: a run that raises is a row with its error (:func:`run_one` catches), a run past its
wall-clock budget a ``"timeout"`` row (:mod:`pcc_pin.studies.budget`). A worker process that
dies (SIGKILL, OOM, segfault, a run stuck in compiled code past its budget) loses the runs it
held: Dask's scheduler reschedules them by itself and fails one with ``KilledWorker`` once
``distributed.scheduler.allowed-failures`` (default 3) workers died holding it; a
``ProcessPoolExecutor`` breaks whole (``BrokenProcessPool`` on every unfinished future), so
the unfinished specs go to a fresh pool, up to ``max_restarts`` times, then one at a time.
Either way a run that never came back is a ``"lost"`` row: every spec is accounted for. Runs
lost on Dask, and runs left after ``max_restarts`` broken pools, are run once more *alone*
(one in flight), so only a run that kills its worker by itself is reported lost, not its
neighbours.

Interrupts: the pool's workers ignore SIGINT (a Ctrl-C reaches the whole process group; only
the parent acts on it: they start with SIGINT and SIGTERM blocked, inherited from the parent
while it spawns them, and :func:`_worker_init` ignores SIGINT before unblocking). Any exception
out of a pool round, ``KeyboardInterrupt`` included, terminates the workers (SIGTERM, SIGKILL
after :data:`STOP_WAIT` s) and shuts the pool down with ``cancel_futures``: nothing is left
running and nothing waits for a run to finish.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ..errors import InputError
from .budget import grace
from .run import RunResult, error_line, run_one
from .spec import RunSpec, cell

#: Thread pools of numpy's BLAS/OpenMP in the worker processes: one each (runs are the
#: parallelism; tiny matrices gain nothing from threads). Dask's nanny sets the same.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                     "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


#: Seconds a terminated worker process is given to exit before it is killed.
STOP_WAIT = 5.0
#: Signals blocked in the parent while it spawns workers (the children inherit the mask).
SPAWN_BLOCKED = {signal.SIGINT, signal.SIGTERM}


@dataclass
class StudyResult:
    """One row per spec, in spec order; ``backend`` ("serial", "processes", "dask") and the
    study's ``wall_time`` [s]."""

    specs: list[RunSpec]
    rows: list[RunResult]
    backend: str = ""
    wall_time: float = math.nan

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[RunResult]:
        return iter(self.rows)

    def __getitem__(self, i: int) -> RunResult:
        return self.rows[i]

    @property
    def failures(self) -> list[RunResult]:
        """Rows that raised, ran out of time or were lost (a diverged run is a result)."""
        return [r for r in self.rows if r.status in ("error", "timeout", "lost")]

    def counts(self) -> dict[str, int]:
        """How many rows of each status (and how many stable)."""
        out = {s: 0 for s in ("ok", "diverged", "timeout", "error", "lost")}
        for r in self.rows:
            out[r.status] = out.get(r.status, 0) + 1
        out["stable"] = sum(r.stable for r in self.rows)
        return out

    def summary(self, what: str = "") -> str:
        """One line: runs (``what`` they are, in parentheses, if given), statuses, stable,
        wall time [s], backend; e.g. ``"13 runs (nominal + 12 draws): 13 ok; 13 stable;
        4.2 s (serial)"``."""
        c = self.counts()
        parts = [f"{c[k]} {k}" for k in ("ok", "diverged", "timeout", "error", "lost") if c[k]]
        runs = f"{len(self)} run{'' if len(self) == 1 else 's'}" + (f" ({what})" if what else "")
        return (f"{runs}: {', '.join(parts) or 'none'}; {c['stable']} stable; "
                f"{self.wall_time:.1f} s ({self.backend})")

    def figures(self) -> list[tuple]:
        """Per row, the backend-independent figures (compare two studies with ``==``)."""
        return [r.figures() for r in self.rows]

    def records(self) -> list[dict[str, object]]:
        """Spec columns then result columns, one dict per run (tuples as ';'-joined)."""
        out = []
        for spec, row in zip(self.specs, self.rows):
            rec: dict[str, object] = {"index": row.index}
            rec.update(spec.columns())
            for f in fields(row):
                if f.name != "index":
                    rec[f.name] = cell(getattr(row, f.name))
            out.append(rec)
        return out

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`records` as CSV (floats in ``repr``: they read back exactly; tuples
        joined by ';')."""
        path = Path(path)
        recs = self.records()
        with path.open("w", newline="") as fh:
            if recs:
                w = csv.DictWriter(fh, fieldnames=list(recs[0]))
                w.writeheader()
                w.writerows(recs)
        return path


def run_study(specs: Iterable[RunSpec], client: Any = None, workers: int | None = None,
              progress: bool = True, *, max_restarts: int = 3) -> StudyResult:
    """Run every spec; one :class:`RunResult` per spec, in order, whatever failed.

    The same spec gives the same figures (:meth:`RunResult.figures`) on every backend: a run
    is a pure function of its spec, built and seeded inside its task.

    Args:
        specs: the runs.
        client: a ``dask.distributed.Client`` or a scheduler address (``"tcp://host:8786"``);
            then Dask runs them (the ``[cluster]`` extra).
        workers: without a client, ``N >= 2`` local processes (``ProcessPoolExecutor``);
            None, 0 or 1: serially in this process.
        progress: a tqdm bar over completed runs (stderr); or a callable ``f(row)`` called as
            each run completes (in completion order).
        max_restarts: process backend: fresh pools of ``workers`` after a worker died;
            past that the unfinished runs go one at a time, alone in a one-process pool,
            and one whose worker dies then is reported ``"lost"``.

    Raises:
        InputError: a spec that is not a :class:`RunSpec`, ``workers`` not an integer >= 0.
        ImportError: ``client`` without dask.distributed installed.
    """
    specs = list(specs)
    for i, s in enumerate(specs):
        if not isinstance(s, RunSpec):
            raise InputError(f"specs[{i}] must be a RunSpec, got {type(s).__name__}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise InputError(f"workers must be None or an integer >= 0, got {workers!r}")
    start = time.perf_counter()
    bar = _Progress(len(specs), progress)
    try:
        if client is not None:
            from ._dask import run_dask  # the only import of dask

            rows, backend = run_dask(specs, client, bar), "dask"
        elif workers is not None and workers >= 2:
            rows, backend = _run_processes(specs, int(workers), bar, max_restarts), "processes"
        else:
            rows, backend = _run_serial(specs, bar), "serial"
    finally:
        bar.close()
    return StudyResult(specs, rows, backend, time.perf_counter() - start)


class _Progress:
    """A tqdm bar over completed runs, or a callback per completed row."""

    def __init__(self, total: int, progress: Any) -> None:
        self.callback = progress if callable(progress) else None
        self.bar = None
        if progress and self.callback is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", desc="study", smoothing=0.1)

    def done(self, row: RunResult) -> None:
        if self.bar is not None:
            self.bar.update(1)
        if self.callback is not None:
            self.callback(row)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _run_serial(specs: Sequence[RunSpec], bar: _Progress) -> list[RunResult]:
    rows = []
    for i, spec in enumerate(specs):
        rows.append(run_one(spec, i))
        bar.done(rows[-1])
    return rows


def lost_hint(spec: RunSpec) -> str:
    """What a lost run's error line adds when the run had a wall-clock budget."""
    if spec.timeout is None:
        return ""
    return (f"; its budget is {spec.timeout:g} s: a run stuck outside Python for "
            f"{grace(spec.timeout):g} s more ends its worker")


@contextmanager
def single_thread_env() -> Iterator[None]:
    """:data:`SINGLE_THREAD_ENV` in ``os.environ`` while worker processes are spawned
    (a spawned child imports numpy before any initializer could set them)."""
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_init() -> None:
    """A pool worker's first act: ignore SIGINT (the parent handles Ctrl-C and ends the
    workers), then unblock what the parent blocked while spawning (:data:`SPAWN_BLOCKED`;
    a SIGINT that came meanwhile is discarded, a SIGTERM ends the worker now)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SPAWN_BLOCKED)


@contextmanager
def spawning() -> Iterator[None]:
    """While worker processes are spawned (``submit``): :data:`SINGLE_THREAD_ENV` in the
    environment and :data:`SPAWN_BLOCKED` blocked in this thread, so a child starts with them
    blocked (no ``KeyboardInterrupt`` traceback from a child still importing). In the main
    thread their Python handlers are also held back (another thread may take the signal and
    the handler would run here, between a child's start and its registration in the pool):
    the first signal that came meanwhile is handed to the handler that was in place, on exit
    (SIG_DFL: sent again, to act)."""
    held: list[int] = []
    saved: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        saved = {s: signal.signal(s, lambda signum, frame: held.append(signum))
                 for s in SPAWN_BLOCKED}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SPAWN_BLOCKED)
    try:
        with single_thread_env():
            yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
        for s, handler in saved.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if held:
            handler = saved[held[0]]
            if callable(handler):
                handler(held[0], None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), held[0])


def _new_pool(workers: int) -> Any:
    """A ``ProcessPoolExecutor`` of ``workers`` spawned processes started by
    :func:`_worker_init` (submit inside :func:`spawning`)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # spawn, not fork: the parent may hold threads (tqdm, a client)
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=_worker_init)


def stop_pool(pool: Any) -> None:
    """End ``pool`` now: its workers terminated (SIGTERM, then SIGKILL past
    :data:`STOP_WAIT` s) and reaped, pending runs cancelled, the pool shut down."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + STOP_WAIT
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(STOP_WAIT)
    pool.shutdown(wait=True, cancel_futures=True)


def _run_processes(specs: Sequence[RunSpec], workers: int, bar: _Progress, max_restarts: int
                   ) -> list[RunResult]:
    """Pools of ``workers`` processes; after ``max_restarts`` broken pools, the runs left are
    suspects and run alone, one at a time, in one-process pools: a run that breaks a pool by
    itself is ``"lost"``, the others complete (a poison run cannot take innocent ones along)."""
    results: dict[int, RunResult] = {}
    pending = dict(enumerate(specs))
    deaths = dict.fromkeys(pending, 0)
    breaks = 0
    while pending and breaks <= max_restarts:
        broken = _pool_round(pending, min(workers, len(pending)), results, deaths, bar)
        if broken:
            breaks += 1
            for i in pending:
                deaths[i] += 1
    if pending:
        _isolated(pending, results, deaths, bar)
    return [results[i] for i in range(len(specs))]


def _isolated(pending: dict[int, RunSpec], results: dict[int, RunResult],
              deaths: dict[int, int], bar: _Progress) -> None:
    """One run in flight at a time in a one-process pool (a new pool after each break): a
    run whose worker dies now killed it by itself and is ``"lost"``."""
    from concurrent.futures.process import BrokenProcessPool

    pool = None
    try:
        for i in list(pending):
            if pool is None:
                pool = _new_pool(1)
            with spawning():  # the process spawns on the first submit
                fut = pool.submit(run_one, pending[i], i, worker=True)
            try:
                row = fut.result().replace(lost_workers=deaths[i])
            except BrokenProcessPool as exc:
                deaths[i] += 1
                row = RunResult(index=i, status="lost", lost_workers=deaths[i],
                                error=f"{error_line(exc)} (its worker process died {deaths[i]} "
                                      "times, the last time running it alone)"
                                      + lost_hint(pending[i]))
                pool.shutdown(wait=True)
                pool = None
            except Exception as exc:
                row = RunResult(index=i, status="error", error=error_line(exc))
            results[i] = row
            del pending[i]
            bar.done(results[i])
        if pool is not None:
            pool.shutdown(wait=True)
    except BaseException:  # an interrupt (or a bug): end the worker, do not wait for it
        if pool is not None:
            stop_pool(pool)
        raise


def _pool_round(pending: dict[int, RunSpec], workers: int, results: dict[int, RunResult],
                deaths: dict[int, int], bar: _Progress) -> bool:
    """Submit ``pending`` to a fresh pool; move finished runs to ``results``. Returns
    whether the pool broke (a worker process died)."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    broken = False
    pool = _new_pool(workers)
    try:
        with spawning():  # the processes spawn on submit
            futures = {pool.submit(run_one, s, i, worker=True): i for i, s in pending.items()}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                row = fut.result()
            except BrokenProcessPool:  # every unfinished future of the pool
                broken = True
                continue
            except Exception as exc:  # e.g. a result that failed to pickle
                row = RunResult(index=i, status="error", error=error_line(exc))
            results[i] = row.replace(lost_workers=deaths[i])
            del pending[i]
            bar.done(results[i])
        pool.shutdown(wait=True, cancel_futures=True)
    except BaseException:  # an interrupt (or a bug): end the workers, do not wait for runs
        stop_pool(pool)
        raise
    return broken
