"""The fault campaign, quick subset: ``pcc-pin`` in its own process against a pymodbus
terminal in another, one fault each (scripts/fault_campaign.py has the faults and the checks;
``python scripts/fault_campaign.py`` runs all of them and prints the table).

For every fault, on the terminal's own write log (the independent witness): ends vented
(except a terminal that stopped answering: then the line must say VENTING FAILED), nothing
above p_max ever, nothing at all for the faults refused up front; the log kept; one line on
stderr; a non-zero exit status (128 + n for signal n).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import fault_campaign  # noqa: E402

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

QUICK = [f for f in fault_campaign.faults() if f.quick]


@pytest.mark.parametrize("fault", QUICK, ids=[f.name for f in QUICK])
def test_fault(fault: fault_campaign.Fault, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    out = fault_campaign.run_fault(fault, folder)
    assert not out.problems, f"{fault.name}: {out.problems}; stderr: {out.stderr!r}"


@pytest.mark.parametrize("verbose", [False, True])
def test_third_party_loggers_are_silent_unless_verbose(verbose: bool) -> None:
    """No terminal at the port: pymodbus logs "Connection to ... failed" as an error; stderr
    shows it only with --verbose, else just the one line."""
    import socket
    import subprocess

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = [sys.executable, "-m", "pcc_pin.cli", "valves", "check", "--host", "127.0.0.1",
            "--port", str(port), *(["--verbose"] if verbose else [])]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=30)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and lines[-1].startswith("pcc-pin: error: cannot connect")
    pymodbus = [line for line in lines if "pymodbus" in line and "Connection to" in line]
    assert (len(pymodbus) >= 1 and len(lines) >= 2) if verbose else lines == lines[-1:]
