"""Bad input: each a PccPinError subclass whose message names the argument."""

import subprocess
import sys

import numpy as np
import pytest

from pcc_pin import PccPinError, SoftArm, load_arm
from pcc_pin.errors import NonFiniteError, ParameterError, ShapeError


@pytest.fixture(scope="module")
def arm():
    return load_arm("katzschmann2019")


@pytest.mark.parametrize("kwargs, name", [
    (dict(length=0.0), "length"), (dict(length=-1.0), "length"),
    (dict(mass=0.0), "mass"), (dict(mass=[0.1, -0.1, 0.1]), "mass"),
    (dict(stiffness=-1.0), "stiffness"), (dict(damping=-0.1), "damping"),
    (dict(length=[0.1, 0.1]), "length"), (dict(length=float("nan")), "length"),
    (dict(n_segments=0), "n_segments"), (dict(base=np.eye(3)), "base"),
    (dict(coordinates="polar"), "coordinates"),
])
def test_bad_parameters(kwargs, name):
    args = dict(n_segments=3, length=0.1, mass=0.1, stiffness=0.5, damping=0.01)
    args.update(kwargs)
    with pytest.raises(PccPinError, match=name):
        SoftArm(**args)


@pytest.mark.parametrize("method, nargs", [
    ("mass_matrix", 1), ("gravity", 1), ("frames", 1), ("coriolis_matrix", 2),
    ("inverse_dynamics", 3), ("forward_dynamics", 3), ("augmented_configuration", 1),
    ("augmented_jacobian", 1), ("tip_jacobian", 1), ("actuation_matrix", 1),
])
def test_bad_vectors(arm, method, nargs):
    good = [np.zeros(6)] * nargs
    fn = getattr(arm, method)
    with pytest.raises(ShapeError, match=r"\(6,\)"):
        fn(*([np.zeros(5)] + good[1:]))
    with pytest.raises(ShapeError):
        fn(*([np.zeros((6, 1))] + good[1:]))
    with pytest.raises(NonFiniteError, match="finite"):
        fn(*([np.array([0, np.nan, 0, 0, 0, 0])] + good[1:]))
    with pytest.raises(NonFiniteError):
        fn(*([np.array([0, np.inf, 0, 0, 0, 0])] + good[1:]))
    if nargs > 1:
        with pytest.raises(ShapeError, match="dq"):
            fn(np.zeros(6), np.zeros(4), *good[2:])


def test_unknown_preset_lists_the_names():
    with pytest.raises(ValueError, match="katzschmann2019-sim"):
        load_arm("nope")


def test_errors_are_one_family():
    assert issubclass(ShapeError, PccPinError) and issubclass(ShapeError, ValueError)
    assert issubclass(ParameterError, PccPinError)


@pytest.mark.parametrize("args", [
    ["urdf", "--segments", "3", "--length", "-0.1"],
    ["urdf", "--segments", "2", "--length", "0.1,0.2,0.3"],
    ["urdf", "--preset", "nope"],
    ["urdf", "--segments", "x"],
])
def test_cli_bad_input_is_one_line_and_nonzero(args, tmp_path):
    r = subprocess.run([sys.executable, "-m", "pcc_pin.cli", *args, "--output",
                        str(tmp_path / "a.urdf")], capture_output=True, text=True)
    assert r.returncode != 0
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pcc-pin: error"), r.stderr
    assert "Traceback" not in r.stderr


def test_unknown_preset_is_a_pccpin_error_listing_the_presets():
    from pcc_pin.model.presets import PRESETS

    with pytest.raises(PccPinError, match="unknown arm 'nope'") as info:
        load_arm("nope")
    assert all(name in str(info.value) for name in PRESETS)


def test_per_segment_lists_give_the_number_of_segments(tmp_path):
    out = tmp_path / "arm.urdf"
    r = subprocess.run([sys.executable, "-m", "pcc_pin.cli", "urdf", "--length", "0.1,0.11,0.12",
                        "--mass", "0.1", "--output", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.read_text().count('type="prismatic"') == 2 * 3  # two per segment (Table I)
    r = subprocess.run([sys.executable, "-m", "pcc_pin.cli", "urdf", "--length", "0.1,0.11",
                        "--mass", "0.1,0.2,0.3"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "different lengths" in r.stderr
