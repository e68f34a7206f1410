"""Motors: a tendon arm's actuation and the backends that set the motor angles.

* :class:`TendonDrive`: segment moments ``tau_a`` [N m] at ``q`` <-> motor angles [rad].
* :class:`MotorBackend`: the interface (a :class:`~pcc_pin.hardware.valves.ValveBackend`
  whose safe state is *relaxed*), with :class:`CsvMotors` (dry run) and
  :class:`~pcc_pin.hardware.motors.dynamixel.DynamixelMotors` (protocol 2.0, imported
  lazily: it needs the ``dynamixel`` extra).
* :class:`SimulatedTendonArm`: the dry run's world, a tendon plant held at the angles sent.
"""

from .backends import CsvMotors, MotorBackend, read_csv_motors
from .drive import TendonDrive
from .simulated import SimulatedTendonArm

__all__ = ["CsvMotors", "MotorBackend", "SimulatedTendonArm", "TendonDrive", "read_csv_motors"]
