"""identify_payload: a tip mass from moment steps on an arm of known impedance.

Reference: the payload the simulated plant carries (PCCPlant of an arm with ``payload``),
and zero on the same arm without one.
"""

from __future__ import annotations

import pytest

from pcc_pin import SoftArm
from pcc_pin.errors import InputError, ParameterError
from pcc_pin.identification import identify_payload
from pcc_pin.model.presets import hanging_base
from pcc_pin.sim import PCCPlant


def arm(payload=0.0):
    return SoftArm(3, 0.11, 0.15, 0.63, 0.05, base=hanging_base(), payload=payload)


@pytest.mark.parametrize("payload", [0.0, 0.04])
def test_recovers_the_plant_s_payload(payload):
    out = identify_payload(PCCPlant(arm(payload)), arm(), duration=0.3)
    assert abs(out.payload - payload) < 0.01 * 0.04, out  # 1 % of the mass it looks for
    assert out.ci[0] - 1e-4 <= payload <= out.ci[1] + 1e-4, out
    assert out.arm.payload == pytest.approx(max(out.payload, 0.0))
    assert "kg" in str(out)


def test_bad_input_is_named():
    with pytest.raises(ParameterError, match="gain"):
        identify_payload(PCCPlant(arm()), arm(), gain=-1.0, duration=0.05)
    with pytest.raises(ParameterError, match="window"):
        identify_payload(PCCPlant(arm()), arm(), duration=0.05, window=1e-4)
    ext = SoftArm(1, 0.1, 0.1, 0.5, 0.02, extensible=True, axial_stiffness=50.0)
    with pytest.raises(InputError, match="inextensible"):
        identify_payload(PCCPlant(ext), ext, duration=0.05)
