"""System identification: stiffness, damping and actuator gain from step responses
(Sec. VII.B.1): the experiments (:mod:`.experiments`), the fit (:mod:`.fit`; of recorded
staircases: :mod:`.recordings`) and what it found (:mod:`.report`)."""

from .experiments import AXES
from .fit import identify_from_steps
from .recordings import fit_recordings
from .report import EquationSetFit, IdentificationReport, IdentificationResult

__all__ = ["AXES", "EquationSetFit", "IdentificationReport", "IdentificationResult",
           "fit_recordings", "identify_from_steps"]
