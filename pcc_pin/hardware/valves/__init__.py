"""Valves: chamber layout and moment allocation, and the backends that set the pressures.

* :class:`ChamberLayout` / :class:`Allocation`: ``tau_a`` [N m] <-> chamber pressures [bar].
* :class:`ValveBackend`: the interface (``send``, ``vent``, ``close``, context manager), with
  :class:`CsvValves` (dry run), :class:`ModbusValves` (Modbus/TCP valve terminal) and
  :class:`SimulatedValves` (pressures -> moments -> a simulated plant).
* :func:`check_valves`: bench check of a valve terminal (ramp each valve, vent).
"""

from .backends import CsvValves, ValveBackend, read_csv_pressures
from .chambers import Allocation, ChamberLayout
from .check import check_valves
from .modbus import ModbusValves
from .simulated import SimulatedValves

__all__ = [
    "Allocation",
    "ChamberLayout",
    "CsvValves",
    "ModbusValves",
    "SimulatedValves",
    "ValveBackend",
    "check_valves",
    "read_csv_pressures",
]
