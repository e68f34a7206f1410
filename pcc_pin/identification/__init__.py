"""System identification: stiffness, damping and actuator gain from step responses
(Sec. VII.B.1): the experiments (:mod:`.experiments`), the fit (:mod:`.fit`; of recorded
staircases: :mod:`.recordings`), what it found (:mod:`.report`), a tip payload on an arm
of known impedance (:mod:`.payload`), the axial impedance of extensible segments
(:mod:`.axial`) and the torsion of twisting ones (:mod:`.torsion`)."""

from .axial import AxialFit, identify_axial
from .experiments import AXES
from .fit import identify_from_steps
from .payload import PayloadFit, identify_payload
from .recordings import fit_recordings
from .report import EquationSetFit, IdentificationReport, IdentificationResult
from .torsion import TorsionFit, identify_torsion

__all__ = ["AXES", "AxialFit", "EquationSetFit", "IdentificationReport", "IdentificationResult",
           "PayloadFit", "TorsionFit", "fit_recordings", "identify_axial", "identify_from_steps",
           "identify_payload", "identify_torsion"]
