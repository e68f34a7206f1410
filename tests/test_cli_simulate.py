"""``pcc-pin simulate``: every preset x plant x reference x coordinates runs cleanly or refuses
in one line before it starts; custom arms need their stiffness and damping."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from pcc_pin.cli import main

ARMS = {
    "katzschmann2019": ["--preset", "katzschmann2019"],
    "katzschmann2019-sim": ["--preset", "katzschmann2019-sim"],
    "custom": ["--segments", "3", "--length", "0.1,0.12,0.1", "--mass", "0.1",
               "--stiffness", "0.8", "--damping", "0.04"],
}
COMBOS = list(itertools.product(ARMS, ("pcc", "discretized"), ("posture", "lemniscate"),
                                ("phi_theta", "theta_xy")))


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warnings, even on short runs
        code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("arm, plant, reference, coordinates", COMBOS,
                         ids=["-".join(c) for c in COMBOS])
def test_every_combination_runs_or_refuses_in_one_line(arm: str, plant: str, reference: str,
                                                       coordinates: str,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    code, out, err = run(["simulate", *ARMS[arm], "--plant", plant, "--reference", reference,
                          "--coordinates", coordinates, "--duration", "0.3"], capsys)
    lines = [line for line in err.splitlines() if line.startswith("pcc-pin: error:")]
    if code == 0:
        assert "nan" not in out.lower() and not lines
        assert "tip RMS error [mm]" in out and "gain margin" in out
        assert f"{coordinates}" in out.splitlines()[0]
    else:
        assert code == 2 and len(lines) == 1 and "tip RMS" not in out, (out, err)
        assert "Singular matrix" not in err


def test_the_posture_and_lemniscate_run_on_the_papers_arm_in_both_coordinates(
        capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's failures: (24) in theta_xy, and (22) (scaled) on the 3-segment arm."""
    for extra in (["--coordinates", "theta_xy"], ["--reference", "lemniscate"]):
        code, out, err = run(["simulate", "--preset", "katzschmann2019", "--duration", "0.5",
                              *extra], capsys)
        assert code == 0, err


def test_custom_arms_need_stiffness_and_damping(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["simulate", "--segments", "3", "--length", "0.11", "--mass", "0.15"],
                         capsys)
    assert code == 2 and "--stiffness and --damping" in err and len(err.splitlines()) == 1
    code, out, err = run(["simulate", "--segments", "3", "--stiffness", "0.6", "--damping",
                          "0", "--duration", "0.1"], capsys)
    assert code == 2 and "no damping" in err and len(err.splitlines()) == 1
    code, out, err = run(["simulate", "--preset", "katzschmann2019", "--segments", "3"], capsys)
    assert code == 2 and "--segments" in err


def test_an_unreachable_lemniscate_is_refused_before_the_run(
        capsys: pytest.CaptureFixture[str]) -> None:
    """One segment reaches a surface only: the lemniscate is refused, saying so in one line,
    before any tick."""
    code, out, err = run(["simulate", "--segments", "1", "--stiffness", "0.6", "--damping",
                          "0.03", "--reference", "lemniscate", "--duration", "2"], capsys)
    assert code == 2 and "reaches only a surface" in err and len(err.splitlines()) == 1
    assert "tip RMS" not in out


def test_short_posture_runs_print_no_nan(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["simulate", "--preset", "katzschmann2019", "--duration", "0.05"],
                         capsys)
    assert code == 0 and "nan" not in out.lower()
    assert "per-coordinate RMS after 0.025 s" in out


def _arc(phi: np.ndarray, theta: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A constant-curvature segment's end rotation and position in its base (the arc's closed
    form, written here): ``R = Rz(phi) Ry(theta) Rz(-phi)``, ``p = L/theta ((1 - cos theta)
    e_phi + sin theta z)``; ``theta`` > 0."""
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    p = length * np.stack([cp * (1 - ct) / theta, sp * (1 - ct) / theta, st / theta], -1)
    R = np.empty(phi.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = ct * cp * cp + sp * sp, (ct - 1) * cp * sp, cp * st
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = (ct - 1) * cp * sp, ct * sp * sp + cp * cp, sp * st
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -cp * st, -sp * st, ct
    return R, p


def _nearest_tip_distance(lengths: np.ndarray, target: np.ndarray, theta_max: float) -> float:
    """Distance [m] from ``target`` (in S_0) to the nearest tip of a 2-segment arm with
    ``0 < theta_i <= theta_max``: a 24 x 20 grid per segment, its best points polished by
    scipy's bounded L-BFGS-B."""
    from scipy.optimize import minimize

    def tip(x: np.ndarray) -> np.ndarray:
        R1, p1 = _arc(x[..., 0], x[..., 1], lengths[0])
        _, p2 = _arc(x[..., 2], x[..., 3], lengths[1])
        return p1 + np.einsum("...ij,...j->...i", R1, p2)

    phi = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    theta = np.linspace(1e-3, theta_max, 20)
    grid = np.stack(np.meshgrid(phi, theta, phi, theta, indexing="ij"), -1).reshape(-1, 4)
    d = np.linalg.norm(tip(grid) - target, axis=-1)
    bounds = [(None, None), (1e-6, theta_max)] * 2
    return min(minimize(lambda x: float(np.linalg.norm(tip(x) - target)), grid[k],
                        method="L-BFGS-B", bounds=bounds).fun
               for k in np.argsort(d)[:4])


def test_lemniscate_on_one_and_two_segments_refuses_naming_why(capsys) -> None:
    """1 segment: refused as a surface, from the CLI in one line. 2 segments (drawn at random,
    up and hanging): refused exactly when the scaled figure's centre is out of reach, which a
    search of the test's own (grid + polish) confirms; 3 and 4 segments are not refused."""
    from pcc_pin.control.ik import REACH_TOLERANCE, THETA_MAX
    from pcc_pin.control.trajectories import LEMNISCATE_CENTRE, lemniscate_for
    from pcc_pin.errors import InputError
    from pcc_pin.model.arm import SoftArm
    from pcc_pin.model.presets import hanging_base

    rng = np.random.default_rng(2626)
    for base in ("upright", "hanging"):
        length = f"{rng.uniform(0.05, 0.4):.3f}"
        code, _, err = run(["simulate", "--segments", "1", "--length", length, "--mass", "0.1",
                            "--stiffness", "0.8", "--damping", "0.04", "--base", base,
                            "--reference", "lemniscate", "--duration", "0.3"], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "surface" in err, err
    for k in range(3):
        lengths = rng.uniform(0.05, 0.4, 2)
        base = hanging_base() if k % 2 else np.eye(4)
        arm = SoftArm(2, lengths, 0.1, 0.8, 0.04, base=base)
        local = np.diag([1.0, -1.0, -1.0]) @ LEMNISCATE_CENTRE * lengths.sum()  # in S_0
        far = _nearest_tip_distance(lengths, local, THETA_MAX)
        assert far > REACH_TOLERANCE * lengths.sum()  # the draws are the case refused
        with pytest.raises(InputError, match="centre .* out of reach"):
            lemniscate_for(arm)
    for n in (3, 4):
        lemniscate_for(SoftArm(n, rng.uniform(0.05, 0.4, n), 0.1, 0.8, 0.04))


def test_base_option_and_toml_share_one_spelling(tmp_path, capsys) -> None:
    """``--base upright|hanging|16 numbers`` (CLI) and ``arm.base`` (TOML) give the same S_0:
    the straight arm's tip, from Pinocchio, is S_0's origin plus the length along S_0's z;
    a custom hanging arm simulates; a bad spelling is one line naming --base."""
    import pinocchio as pin

    from pcc_pin.arm_options import arm_from_args
    from pcc_pin.cli import build_parser
    from pcc_pin.hardware.config.sections import parse_arm

    rng = np.random.default_rng(55)
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    z = {"upright": [0, 0, 1], "hanging": [0, 0, -1], "T": T[:3, 2]}
    origin = {"upright": np.zeros(3), "hanging": np.zeros(3), "T": T[:3, 3]}
    cli = {"upright": "upright", "hanging": "hanging", "T": ",".join(map(repr, T.ravel().tolist()))}
    toml = {"upright": "upright", "hanging": "hanging", "T": T.tolist()}
    for key in ("upright", "hanging", "T"):
        a = arm_from_args(build_parser().parse_args(
            ["summary", "--segments", "2", "--length", "0.1,0.2", "--base", cli[key]]))
        b = parse_arm({"arm": {"n_segments": 2, "length": [0.1, 0.2], "mass": 0.1,
                               "base": toml[key]}})
        for arm in (a, b):
            model = arm.model  # the arm's own augmented robot (either chart)
            data = model.createData()
            pin.framesForwardKinematics(model, data, arm.augmented_configuration(np.zeros(4)))
            tip = data.oMf[model.getFrameId("S2")].translation
            np.testing.assert_allclose(tip, origin[key] + 0.3 * np.asarray(z[key]), atol=1e-12)
    code, out, err = run(["simulate", "--segments", "2", "--length", "0.2", "--mass", "0.2",
                          "--stiffness", "1", "--damping", "0.05", "--base", "hanging",
                          "--duration", "0.2"], capsys)
    assert code == 0 and "hanging" in out, err
    for bad in ("sideways", "1,2,3"):
        code, _, err = run(["summary", "--segments", "1", "--base", bad], capsys)
        assert code == 2 and err.count("\n") == 1 and "--base" in err and "upright" in err


def test_posture_run_prints_the_tip_error_over_the_coordinates_window(tmp_path, capsys) -> None:
    """The discretized posture run prints the tip RMS and max error over the window of its
    per-coordinate RMS: the numbers are the log's, recomputed here from its tip columns."""
    import re

    from pcc_pin.control.closed_loop import Log

    path = tmp_path / "run.npz"
    code, out, err = run(["simulate", "--preset", "katzschmann2019", "--plant", "discretized",
                          "--duration", "2.5", "--output", str(path)], capsys)
    assert code == 0, err
    found = re.search(r"RMS after ([\d.]+) s \[rad\]: \[.*\]; tip RMS ([\d.e+-]+) mm, max "
                      r"([\d.e+-]+) mm after \1 s", out)
    assert found, out
    after, rms, peak = (float(g) for g in found.groups())
    log = Log.load(path)
    e = np.linalg.norm(log.tip - log.tip_des, axis=1)[log.t >= after] * 1e3
    assert rms == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-3)
    assert peak == pytest.approx(e.max(), rel=1e-3)


def test_one_default_coordinate_set_stated_in_every_help(capsys) -> None:
    """simulate, view, demo, summary and the studies default to theta_xy and say so in their
    --help; the arm a command builds without --coordinates is in them."""
    from pcc_pin.arm_options import arm_from_args
    from pcc_pin.cli import build_parser

    parser = build_parser()
    commands = [["simulate"], ["view"], ["demo"], ["summary"], ["study", "gain-map"],
                ["study", "monte-carlo"]]
    for cmd in commands:
        with pytest.raises(SystemExit):
            parser.parse_args([*cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "--coordinates" in text and "default theta_xy" in text, cmd
    for cmd in (["simulate"], ["view"], ["summary"]):
        args = parser.parse_args([*cmd, "--preset", "katzschmann2019"])
        assert args.coordinates == "theta_xy"
        assert arm_from_args(args).coordinates == "theta_xy"
    for cmd in (["view"], ["summary"]):
        assert arm_from_args(parser.parse_args([*cmd, "--segments", "2"])).coordinates == \
            "theta_xy"


def test_urdf_reports_the_joints_it_writes(tmp_path, capsys) -> None:
    """``pcc-pin urdf`` writes Table I's chain whatever the default coordinates: the joint
    count it prints is the file's (counted here, fixed joints aside)."""
    import re

    out = tmp_path / "arm.urdf"
    code, _, err = run(["urdf", "--length", "0.12,0.1", "--mass", "0.08", "--output",
                        str(out)], capsys)
    moving = len(re.findall(r'<joint [^>]*type="(?:revolute|prismatic|continuous)"',
                            out.read_text()))
    assert code == 0 and moving == 20 and f"2 segments, {moving} joints" in err, err
