"""The reference's pages: the getting-started examples run as they are, and the API page lists
every module that defines a public name of ``pcc_pin`` and ``pcc_pin.control`` (the build
itself, warnings as errors, is ``make docs``, which ``make test`` runs first)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
BLOCKS = re.findall(r"```python\n(.*?)```", (DOCS / "getting-started.md").read_text(),
                    flags=re.S)
LISTED = re.findall(r"^\.\. automodule:: (\S+)$", (DOCS / "api.md").read_text(), flags=re.M)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_getting_started_example_runs(index: int) -> None:
    exec(compile(BLOCKS[index], f"getting-started.md block {index}", "exec"), {})


def test_the_api_page_lists_the_public_modules() -> None:
    import pcc_pin
    import pcc_pin.control

    assert BLOCKS and len(LISTED) == len(set(LISTED)) >= 30
    for name in LISTED:
        importlib.import_module(name)  # each listed module exists
    defined = {getattr(package, n).__module__ for package in (pcc_pin, pcc_pin.control)
               for n in package.__all__ if hasattr(getattr(package, n), "__module__")}
    assert defined - {"builtins"} <= set(LISTED)
