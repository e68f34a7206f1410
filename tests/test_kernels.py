"""The compiled kernels' cache: one source stamp for the whole package (a change in any of
its modules recompiles all of them)."""

from __future__ import annotations

import shutil

from pcc_pin.model import kernels
from pcc_pin.model.kernels import blocks, entries, linalg, maps, plant, scalars


def test_every_cached_function_carries_the_package_stamp():
    stamp = kernels.package_stamp()
    dispatchers = [entries.k_inputs, entries.e_forward, plant.e_plant_jacobian,
                   scalars.pt_shapes, maps.xy_rnea_inputs, blocks.xy_blocks,
                   linalg.mass_from_jacobians]
    for d in dispatchers:
        locator = d._cache._impl._locator
        assert type(locator).__name__.startswith("PackageStamped"), d
        assert locator.get_source_stamp() == stamp


def test_the_stamp_follows_every_module(tmp_path, monkeypatch):
    """Editing a callee's module (not the caller's) changes the stamp the callers carry."""
    copy = tmp_path / "kernels"
    shutil.copytree(kernels.HERE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(kernels, "HERE", copy)
    before = kernels.package_stamp()
    assert before == kernels.package_stamp()
    (copy / "linalg.py").write_text((copy / "linalg.py").read_text() + "\n# edited\n")
    assert kernels.package_stamp() != before
