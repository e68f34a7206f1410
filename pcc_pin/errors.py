"""The package's exceptions: catch :class:`PccPinError` to catch them all."""

from __future__ import annotations


class PccPinError(Exception):
    """Base class of every error raised by pcc-pin."""


class InputError(PccPinError, ValueError):
    """An argument has the wrong shape, type or value; the message names it."""


class ShapeError(InputError):
    """An array argument has the wrong shape."""


class NonFiniteError(InputError):
    """An array argument holds NaN or inf."""


class ParameterError(InputError):
    """A physical parameter is out of its range (e.g. a non-positive length)."""


class ConfigError(PccPinError):
    """A configuration file has a missing, unknown or ill-typed key."""


class DivergenceError(PccPinError):
    """A simulation or closed loop produced NaN/inf or left its safe envelope."""


class ContactError(PccPinError):
    """A contact the controller cannot act on (e.g. a force along a straight arm's axis,
    which no bending moment produces); the message says why and what to change."""


class HardwareError(PccPinError):
    """A hardware backend (valves, motion capture) failed or stopped answering."""


class SafetyStop(PccPinError):
    """The watchdog vented the valves and stopped the loop; the message says why."""


class SignalStop(SafetyStop):
    """A signal (SIGINT, SIGTERM, SIGHUP) stopped a hardware command; the valves were vented.

    ``signum`` is the signal's number: the CLI exits with ``128 + signum``, as a shell does.
    """

    def __init__(self, message: str, signum: int) -> None:
        super().__init__(message)
        self.signum = int(signum)


class UnstableGainsError(InputError):
    """Controller gains that make the sampled closed loop unstable at its control rate; the
    message names the stable bound at that rate (:func:`pcc_pin.control.check_gains`)."""


class IdentificationError(PccPinError):
    """A fit whose parameters are not physical (a stiffness or damping not positive beyond
    its confidence interval, no tendon stiffness, a model that leaves most of the data
    unexplained); the message lists why, and ``fit`` holds the estimates for inspection."""

    def __init__(self, message: str, fit: object = None) -> None:
        super().__init__(message)
        self.fit = fit
