"""The generated URDF: loads in Pinocchio and yourdfpy, has Table I's pattern and the mass."""

import io
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from pcc_pin import PRESETS, SoftArm, load_arm
from pcc_pin.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def test_urdf_loads_and_has_the_rrprrrrprr_pattern_and_the_mass():
    arm = SoftArm(3, [0.1, 0.11, 0.12], [0.1, 0.15, 0.2])
    text = arm.urdf()
    model = pin.buildModelFromXML(text)
    assert model.nq == model.nv == 30
    robot = yourdfpy.URDF.load(io.StringIO(text))
    assert robot.validate()
    kinds = {"revolute": "R", "prismatic": "P"}
    for i in range(1, 4):
        pattern = "".join(kinds[robot.joint_map[f"seg{i}_j{j}"].type] for j in range(1, 11))
        assert pattern == "RRPRRRRPRR"
        assert all(np.allclose(robot.joint_map[f"seg{i}_j{j}"].axis, [0, 0, 1])
                   for j in range(1, 11))
    total = sum(l.inertial.mass for l in robot.link_map.values() if l.inertial is not None)
    assert total == pytest.approx(0.45)
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(0.45)
    # the point mass sits on joint 5's body of each segment
    for i, m in enumerate([0.1, 0.15, 0.2], start=1):
        assert model.inertias[model.getJointId(f"seg{i}_j5")].mass == pytest.approx(m)
    assert [f"S{i}" for i in range(4)] == [f.name for f in model.frames if f.name.startswith("S")]


def test_base_placement_is_in_the_urdf():
    base = np.eye(4)
    base[:3, :3] = pin.rpy.rpyToMatrix(0.3, -0.2, 1.0)
    base[:3, 3] = (0.1, -0.2, 0.5)
    arm = SoftArm(1, 0.1, 0.1, base=base)
    model = pin.buildModelFromXML(arm.urdf())
    data = model.createData()
    pin.framesForwardKinematics(model, data, arm.augmented_configuration(np.zeros(2)))
    assert np.abs(data.oMf[model.getFrameId("S0")].homogeneous - base).max() < 1e-14


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_committed_urdfs_match_the_generator(name):
    """urdf/ holds the presets' URDFs: regenerate with `pcc-pin urdf --preset NAME`."""
    path = ROOT / "urdf" / f"{name}.urdf"
    assert path.read_text() == load_arm(name).urdf(), f"{path} drifted from the generator"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_preset_values_are_overridden_by_keywords(name):
    """``load_arm(name, length=..., mass=..., ...)`` and the CLI's ``--preset NAME --length
    ...`` build the preset with those values: the model's total mass and straight tip height
    (read from Pinocchio) are the overrides' (drawn at random), the rest is the preset's."""
    from pcc_pin.arm_options import arm_from_args
    from pcc_pin.cli import build_parser

    rng = np.random.default_rng(26)
    base = load_arm(name)
    n = base.n_segments
    length, mass = rng.uniform(0.05, 0.4, n), float(rng.uniform(0.05, 1.0))
    k, beta = float(rng.uniform(0.2, 5.0)), float(rng.uniform(0.01, 0.5))
    arms = [load_arm(name, length=length, mass=mass, stiffness=k, damping=beta),
            arm_from_args(build_parser().parse_args(
                ["summary", "--preset", name, "--length", ",".join(map(repr, length.tolist())),
                 "--mass", repr(mass), "--stiffness", repr(k), "--damping", repr(beta)]))]
    for arm in arms:
        model = arm.model  # the arm's own augmented robot (the CLI's is in theta_xy)
        assert sum(i.mass for i in model.inertias) == pytest.approx(n * mass, rel=1e-12)
        data = model.createData()
        pin.framesForwardKinematics(model, data, arm.augmented_configuration(np.zeros(arm.nq)))
        tip = data.oMf[model.getFrameId(f"S{n}")].translation
        up = base.base[:3, 2]  # the preset's base (hanging or upright) is kept
        assert tip @ up == pytest.approx(length.sum(), rel=1e-12)
        assert np.array_equal(arm.stiffnesses, np.full(n, k))
        assert np.array_equal(arm.dampings, np.full(n, beta))
        assert np.array_equal(arm.base, base.base)
    with pytest.raises(InputError, match="n_segments"):
        load_arm(name, n_segments=n + 1)
