"""``pcc-pin simulate``: every preset x plant x reference x coordinates runs cleanly or refuses
in one line before it starts; custom arms need their stiffness and damping."""

from __future__ import annotations

import itertools
import warnings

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
    """One segment reaches a surface only: the lemniscate is out of reach; named in one line
    with its time, point and the arm's length, before any tick."""
    code, out, err = run(["simulate", "--segments", "1", "--stiffness", "0.6", "--damping",
                          "0.03", "--reference", "lemniscate", "--duration", "2"], capsys)
    assert code == 2 and "out of reach at t = " in err and "0.11 m long" in err
    assert "tip RMS" not in out


def test_short_posture_runs_print_no_nan(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["simulate", "--preset", "katzschmann2019", "--duration", "0.05"],
                         capsys)
    assert code == 0 and "nan" not in out.lower()
    assert "per-coordinate RMS after 0.025 s" in out
