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

QUICK = [f for f in fault_campaign.faults() if f.quick]


@pytest.mark.parametrize("fault", QUICK, ids=[f.name for f in QUICK])
def test_fault(fault: fault_campaign.Fault, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    out = fault_campaign.run_fault(fault, folder)
    assert not out.problems, f"{fault.name}: {out.problems}; stderr: {out.stderr!r}"
