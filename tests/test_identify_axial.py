"""identify_axial: the axial stiffness, damping and gain of extensible segments.

Reference: the values the simulated plant (PCCPlant of the extensible arm) was built with.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcc_pin import SoftArm
from pcc_pin.errors import InputError, ParameterError
from pcc_pin.identification import identify_axial
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant


@pytest.mark.parametrize("coordinates, hanging", [("theta_xy", True), ("phi_theta", False)])
def test_recovers_the_plant_s_axial_impedance(coordinates, hanging):
    ka, ba = np.array([150.0, 200.0, 250.0]), np.array([0.4, 0.5, 0.6])
    true = SoftArm(3, 0.11, 0.15, 0.63, 0.05, coordinates=coordinates, extensible=True,
                   axial_stiffness=ka, axial_damping=ba,
                   base=hanging_base() if hanging else None)
    out = identify_axial(PCCPlant(true), true.replace(axial_stiffness=1.0, axial_damping=0.1),
                         duration=0.3)
    np.testing.assert_allclose(out.ka, ka, rtol=2e-3)
    np.testing.assert_allclose(out.ba, ba, rtol=2e-3)
    np.testing.assert_allclose(out.gain, 1.0, rtol=2e-3)
    np.testing.assert_allclose(out.arm.axial_stiffnesses, out.ka)
    assert out.arm.coordinates == coordinates and "N/m" in str(out)


def test_bad_input_is_named():
    flat = SoftArm(1, 0.1, 0.1, 0.5, 0.02)
    with pytest.raises(InputError, match="extensible"):
        identify_axial(PCCPlant(flat), flat)
    ext = SoftArm(1, 0.1, 0.1, 0.5, 0.02, extensible=True, axial_stiffness=100.0)
    with pytest.raises(ParameterError, match=r"forces .*\[N\]"):
        identify_axial(PCCPlant(ext), ext, forces=[0.0])
    with pytest.raises(ParameterError, match="forces must be given"):
        identify_axial(PCCPlant(ext.replace(gravity=np.zeros(3))), ext.replace(
            gravity=np.zeros(3)))
