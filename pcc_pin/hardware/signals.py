"""Signals during a hardware command: noted, never raised into the middle of a request.

The default Python reaction to SIGINT (``KeyboardInterrupt`` raised wherever the main thread
happens to be) and the default action of SIGTERM and SIGHUP (the process ends at once: no vent,
no log) are both wrong for a loop holding valves open. Inside :func:`deferred_signals` the
three signals only set :attr:`StopRequest.signum`; the loop (and ``valves check``) polls it once
per tick, stops, vents, writes its log and raises
:class:`~pcc_pin.errors.SignalStop`. Further signals during that cleanup (a second Ctrl-C,
systemd's follow-up SIGTERM) are ignored, so the cleanup is never cut short;
every step of it is bounded (the Modbus timeout), and SIGKILL remains for the impatient.

Handlers can only be installed from the main thread; elsewhere :func:`deferred_signals` yields
a request that is never set (the caller keeps Python's defaults).

One scope per command: the outermost caller (the CLI, or whoever calls ``run_hardware`` or
``run_loop`` directly) enters :func:`deferred_signals` once and hands its
:class:`StopRequest` down (the ``stop=`` arguments); a function given none opens its own
(:func:`stop_scope`). Entering a second scope inside the first is refused: its request would
shadow the one the caller polls.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from ..errors import SignalStop

__all__ = ["STOP_SIGNALS", "StopRequest", "deferred_signals", "stop_scope"]

#: The signals that stop a hardware command cleanly (Ctrl-C, ``kill``/systemd/docker stop,
#: a closed terminal or ssh session).
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopRequest:
    """The first stop signal received (``signum``, None until then; later ones are ignored)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum

    @property
    def requested(self) -> bool:
        """True once a stop signal arrived."""
        return self.signum is not None

    @property
    def name(self) -> str:
        """The signal's name, e.g. ``"SIGTERM"`` (empty before one arrived)."""
        return "" if self.signum is None else signal.Signals(self.signum).name

    def error(self, what: str) -> SignalStop:
        """A :class:`SignalStop` saying ``what`` happened because of the signal."""
        assert self.signum is not None
        return SignalStop(f"{self.name} received: {what}", self.signum)

    def raise_if_requested(self, what: str) -> None:
        """Raise :meth:`error` if a signal arrived."""
        if self.signum is not None:
            raise self.error(what)


@contextmanager
def deferred_signals(*, restore: bool = True) -> Iterator[StopRequest]:
    """Note SIGINT, SIGTERM and SIGHUP instead of acting on them, for the ``with`` body.

    Yields the :class:`StopRequest` to poll; the previous handlers are restored on exit, unless
    ``restore`` is False: then the signals stay ignored (the CLI, whose process ends with the
    command: a late signal must not kill it between its cleanup and its exit, and Python's
    own teardown puts back the default action of any Python handler, not of an ignored signal).

    Raises:
        RuntimeError: already inside a scope (pass its request down instead: ``stop=``).
    """
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return
    if isinstance(getattr(signal.getsignal(signal.SIGINT), "__self__", None), StopRequest):
        raise RuntimeError("deferred_signals() entered inside another: pass the outer "
                           "StopRequest down (stop=...)")
    previous = {s: signal.signal(s, request._handle) for s in STOP_SIGNALS}
    try:
        yield request
    finally:
        for s, handler in previous.items():
            if not restore:
                handler = signal.SIG_IGN
            signal.signal(s, signal.SIG_DFL if handler is None else handler)


@contextmanager
def stop_scope(stop: StopRequest | None) -> Iterator[StopRequest]:
    """The caller's ``stop`` (its scope, already entered), or a :func:`deferred_signals` scope
    of one's own when there is none."""
    if stop is not None:
        yield stop
        return
    with deferred_signals() as own:
        yield own
