"""Real-time scheduling for the hardware loop: a priority, a core, locked memory, no collector.

A 1 kHz loop in an ordinary process shares its core with everything else, pages its memory
in on first touch (or back in after the kernel reclaimed it) and pauses whenever Python's
cyclic garbage collector runs (milliseconds on a large heap). :func:`realtime_scheduling`
asks, for the ``with`` body and on the calling thread (the loop's):

1. ``SCHED_FIFO`` at ``priority`` (``os.sched_setscheduler``): the loop runs whenever it is
   ready, ahead of every ordinary (``SCHED_OTHER``) process. Default :data:`PRIORITY` = 49:
   above every ordinary process, below the kernel's threaded interrupt handlers (priority 50
   on a PREEMPT_RT kernel), so the network card's and the motion capture's interrupts still
   bring their data to the loop.
2. One core (``os.sched_setaffinity``): ``cpu``, default the last allowed one (Linux sends
   most interrupts and housekeeping to CPU 0); no migration between cores mid-run. Threads
   started before (the log writer) keep their own policy and cores.
3. ``mlockall(MCL_CURRENT | MCL_FUTURE)`` (libc through ctypes): no page fault on memory
   the kernel would otherwise reclaim; undone by ``munlockall``.
4. ``gc.collect(); gc.freeze(); gc.disable()``: the collector never pauses the loop; the
   objects alive at the start are moved out of its reach, the previous state restored after.

``priority = 0`` asks for none of it: the loop runs on the wall clock as an ordinary process
(the baseline of ``scripts/bench_hardware_loop.py``).

Each step that is not permitted (no ``CAP_SYS_NICE`` / ``CAP_IPC_LOCK``, an ``RLIMIT_RTPRIO``
of 0, a container without the rights) is reported in one line and skipped: the loop runs as
an ordinary process (``mode=True``); with ``mode="required"`` the first refusal raises
:class:`RealtimeError` and everything done so far is undone (before any command is sent).
On exit every step is undone in reverse order: the previous policy and priority, the
previous cores, ``munlockall``, the collector as it was.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field

from ..errors import HardwareError, InputError

__all__ = ["PRIORITY", "RealtimeError", "Scheduling", "is_mode", "realtime_scheduling"]

PRIORITY = 49  # SCHED_FIFO priority (see the module docstring)
_MCL_CURRENT, _MCL_FUTURE = 1, 2


def is_mode(value: object) -> bool:
    """Whether ``value`` is a real-time mode: ``True``, ``False`` or ``"required"`` (not 1, 0
    or another truthy value: a mode is checked before anything runs)."""
    return value is True or value is False or value == "required"


class RealtimeError(HardwareError):
    """``realtime = "required"`` and the process may not run in real time; nothing was sent."""


@dataclass
class Scheduling:
    """What :func:`realtime_scheduling` obtained: ``granted`` steps, ``refused`` (step, why);
    ``asked`` is False for ``realtime_priority = 0``."""

    granted: list[str] = field(default_factory=list)
    refused: list[tuple[str, str]] = field(default_factory=list)
    asked: bool = True

    def line(self) -> str:
        """One line for the operator: what runs in real time, or what was refused."""
        if not self.asked:
            return "real time not asked (realtime_priority = 0): running as an ordinary process"
        if not self.refused:
            return "real time: " + ", ".join(self.granted)
        why = "; ".join(f"{step}: {reason}" for step, reason in self.refused)
        return (f"real time not permitted ({why}): running as an ordinary process"
                + (f" (granted: {', '.join(self.granted)})" if self.granted else ""))


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)


def _why(exc: OSError) -> str:
    return os.strerror(exc.errno) if exc.errno else str(exc)


@contextmanager
def realtime_scheduling(mode: bool | str = True, *, priority: int = PRIORITY,
                        cpu: int | None = None) -> Iterator[Scheduling]:
    """Run the ``with`` body in real time (module docstring); yields the :class:`Scheduling`.

    Args:
        mode: False (nothing asked), True (each step as permitted) or ``"required"``.
        priority: ``SCHED_FIFO`` priority, 1 to ``sched_get_priority_max`` (99 on Linux);
            0: nothing asked (an ordinary process).
        cpu: the core to run on (default: the last one allowed).

    Raises:
        RealtimeError: ``mode == "required"`` and a step was refused (all undone).
        InputError: ``priority`` or ``cpu`` out of range.
    """
    if not is_mode(mode):
        raise InputError(f"realtime: expected true, false or 'required', got {mode!r}")
    report = Scheduling()
    hi = os.sched_get_priority_max(os.SCHED_FIFO)
    if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= hi:
        raise InputError(f"realtime_priority: expected an integer in [0, {hi}], got "
                         f"{priority!r}")
    if mode is False or priority == 0:
        report.asked = False
        yield report
        return
    allowed = sorted(os.sched_getaffinity(0))
    core = allowed[-1] if cpu is None else cpu
    if core not in allowed:
        raise InputError(f"realtime_cpu: expected one of the allowed cores {allowed}, got "
                         f"{cpu!r}")
    with ExitStack() as undo:
        def step(name: str, do: Callable[[], Callable[[], object]]) -> None:
            try:
                undo.callback(do())
                report.granted.append(name)
            except OSError as exc:
                report.refused.append((name, _why(exc)))
                if mode == "required":
                    raise RealtimeError(f"realtime = 'required': {name} refused "
                                        f"({_why(exc)}): nothing sent (run as root, or grant "
                                        "CAP_SYS_NICE and CAP_IPC_LOCK, or set realtime = "
                                        "true)") from exc

        def fifo() -> Callable[[], object]:
            policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            return lambda: os.sched_setscheduler(0, policy, param)

        def pin() -> Callable[[], object]:
            previous = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {core})
            return lambda: os.sched_setaffinity(0, previous)

        def lock() -> Callable[[], object]:
            libc = _libc()
            if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
                err = ctypes.get_errno()
                raise OSError(err, os.strerror(err))
            return libc.munlockall

        def no_gc() -> Callable[[], object]:
            enabled = gc.isenabled()
            gc.collect()
            gc.freeze()
            gc.disable()

            def restore() -> None:
                gc.unfreeze()
                if enabled:
                    gc.enable()
            return restore

        step(f"SCHED_FIFO priority {priority}", fifo)
        step(f"CPU {core}", pin)
        step("memory locked", lock)
        step("gc frozen and off", no_gc)
        yield report
