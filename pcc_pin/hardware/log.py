"""The hardware loop's log and recorder, by their former address: the log classes, formats
and :func:`load_log` are :mod:`pcc_pin.control.log`, the recorder
:mod:`pcc_pin.control.recorder` (one of each for the simulated and the hardware loop)."""

from __future__ import annotations

from ..control.log import HardwareLog, Log, LogStream, load_log
from ..control.recorder import LogWriteError, TickRecorder, row_bytes
from ..control.runstats import RunStats

__all__ = ["HardwareLog", "Log", "LogStream", "LogWriteError", "RunStats", "TickRecorder",
           "load_log", "row_bytes"]
