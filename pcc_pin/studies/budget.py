"""A wall-clock budget per run: a run that hangs must not block its study.

Two levels, both armed inside the task, so that they work the same on every backend:

- **soft**: after ``timeout`` seconds a timer raises :class:`RunTimeout` in the thread that
  runs the loop (CPython's ``PyThreadState_SetAsyncExc``: delivered at the next Python
  bytecode, so it stops a slow loop or a reference stuck in a Python loop). The closed loop
  attaches its partial log to it (it is a :class:`~pcc_pin.errors.PccPinError`), and the run
  becomes a row with status ``"timeout"`` and its figures so far.
- **hard**, only in a worker process that runs one task at a time (the process pool always; a
  Dask worker with one thread): a run stuck in compiled code (numba, Pinocchio, a blocking
  call) never returns to Python, so :func:`grace` s later ``faulthandler`` (a C thread:
  it needs no GIL) prints the stuck stack to stderr and ends the process. The study sees a lost
  worker: the run is retried, then reported ``"lost"`` (:func:`~pcc_pin.studies.run_study`).
"""

from __future__ import annotations

import ctypes
import faulthandler
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from ..errors import PccPinError

#: Seconds past the soft budget after which a worker process stuck outside Python is ended
#: (or the budget itself, if it is shorter: :func:`grace`).
TIMEOUT_GRACE = 10.0


def grace(timeout: float) -> float:
    """How long past ``timeout`` [s] a stuck worker is given: ``min(TIMEOUT_GRACE, timeout)``."""
    return min(TIMEOUT_GRACE, float(timeout))


class RunTimeout(PccPinError):
    """A run of a study exceeded its wall-clock budget (``RunSpec.timeout``)."""


def _raise_in(thread_id: int, exc: type[BaseException] | None) -> int:
    """Schedule ``exc`` in the thread ``thread_id`` (None: cancel one scheduled)."""
    return ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread_id), ctypes.py_object(exc) if exc is not None else None)


@contextmanager
def wall_clock_budget(timeout: float | None, *, hard: bool = False) -> Iterator[None]:
    """Raise :class:`RunTimeout` in this thread once ``timeout`` [s] have passed (module
    docstring); with ``hard``, also end this process :func:`grace` s after that. No-op for
    None."""
    if timeout is None:
        yield
        return
    tid = threading.get_ident()
    lock = threading.Lock()
    state = {"done": False, "fired": False}

    def fire() -> None:
        with lock:
            if not state["done"]:
                state["fired"] = True
                _raise_in(tid, RunTimeout)

    timer = threading.Timer(timeout, fire)
    timer.daemon = True
    if hard:
        faulthandler.dump_traceback_later(timeout + grace(timeout), exit=True,
                                          file=sys.stderr)
    timer.start()
    try:
        yield
    finally:
        try:  # the one exception may still land here: the inner finally runs regardless
            with lock:
                state["done"] = True
                timer.cancel()
                if state["fired"]:  # scheduled but maybe not delivered yet: cancel it
                    _raise_in(tid, None)
        finally:
            if hard:
                faulthandler.cancel_dump_traceback_later()
