"""Robustness sweeps: many runs of one scenario over a parameter space, on Dask.

* :mod:`~krang_dyn.sweep.space`: the runs (:class:`Grid`, :class:`RandomSpace`
  of :class:`Uniform`, :class:`Normal`, :class:`Choice`), each with its seed;
* :mod:`~krang_dyn.sweep.scenario`: what one run is (:class:`Scenario`) and
  :func:`evaluate`;
* :mod:`~krang_dyn.sweep.sensors`, :mod:`~krang_dyn.sweep.disturbances`,
  :mod:`~krang_dyn.sweep.verdict`: delayed and noisy measurements, pushes,
  the balance verdict;
* :mod:`~krang_dyn.sweep.results`, :mod:`~krang_dyn.sweep.runner`: shards and
  the table; :func:`run_sweep` (Dask), :func:`run_serial`, :func:`rerun`.

Needs the ``sweep`` extra (``dask[distributed]``, ``pandas``, ``pyarrow``).
"""

from krang_dyn.sweep.disturbances import Push
from krang_dyn.sweep.results import ResultStore
from krang_dyn.sweep.runner import rerun, row_params, run_row, run_serial, run_sweep
from krang_dyn.sweep.scenario import Control, Scenario, evaluate
from krang_dyn.sweep.sensors import Sensed
from krang_dyn.sweep.space import Choice, Grid, Normal, RandomSpace, Run, Uniform
from krang_dyn.sweep.verdict import METRICS, balance_verdict, failure_verdict

__all__ = ["METRICS", "Choice", "Control", "Grid", "Normal", "Push", "RandomSpace", "ResultStore", "Run",
           "Scenario", "Sensed", "Uniform", "balance_verdict", "evaluate", "failure_verdict", "rerun",
           "row_params", "run_row", "run_serial", "run_sweep"]
