"""Studies at scale: many independent closed loops, serially, in local processes or on Dask.

A study is a list of :class:`RunSpec` (picklable records: the arm, the plant, the
reference, the gains, the rate, the duration, the model's error, the seed);
:func:`run_study` runs them and returns one :class:`RunResult` row per spec, whatever
failed, written as CSV by :meth:`StudyResult.to_csv`. The ready studies (:func:`gain_map`,
:func:`monte_carlo`, :func:`robustness`) build the specs, run them and draw a PNG.

    >>> from pcc_pin.studies import ArmSpec, RunSpec, gain_grid, run_study
    >>> specs = gain_grid(RunSpec(arm=ArmSpec(n_segments=2)), [0.5, 1, 2], [1])
    >>> table = run_study(specs, workers=2)     # or client=Client(...) / "tcp://host:8786"
    >>> table.to_csv("gains.csv"); table.failures

Importing it imports neither Dask nor the simulators.
"""

from __future__ import annotations

from .budget import RunTimeout
from .grids import ArmRanges, gain_grid, monte_carlo_specs, random_arm, robustness_specs
from .ready import ReadyStudy, gain_map, monte_carlo, robustness
from .run import RunResult, run_one
from .spec import ArmSpec, Perturbation, RunSpec
from .study import StudyResult, run_study

__all__ = ["ArmRanges", "ArmSpec", "Perturbation", "ReadyStudy", "RunResult", "RunSpec",
           "RunTimeout", "StudyResult", "gain_grid", "gain_map", "monte_carlo",
           "monte_carlo_specs", "random_arm", "robustness", "robustness_specs", "run_one",
           "run_study"]
