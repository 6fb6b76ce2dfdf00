"""Robustness sweeps: many runs of one scenario over a parameter space, on Dask.

* :mod:`~krang_dyn.sweep.space`: the runs (:class:`~krang_dyn.sweep.space.Grid`,
  :class:`~krang_dyn.sweep.space.RandomSpace` of :class:`~krang_dyn.sweep.space.Uniform`,
  :class:`~krang_dyn.sweep.space.Normal`, :class:`~krang_dyn.sweep.space.Choice`), each with its seed;
* :mod:`~krang_dyn.sweep.scenario`: what one run is (:class:`~krang_dyn.sweep.scenario.Scenario`) and
  :func:`~krang_dyn.sweep.scenario.evaluate`;
* :mod:`~krang_dyn.sweep.sensors`, :mod:`~krang_dyn.sweep.disturbances`,
  :mod:`~krang_dyn.sweep.verdict`: delayed and noisy measurements, pushes,
  the balance verdict;
* :mod:`~krang_dyn.sweep.results`, :mod:`~krang_dyn.sweep.runner`: shards and
  the table; :func:`~krang_dyn.sweep.runner.run_sweep` (Dask), :func:`~krang_dyn.sweep.runner.run_serial`,
  :func:`~krang_dyn.sweep.runner.rerun`.

The public names are at the top level (``krang_dyn.run_sweep``, ``krang_dyn.RandomSpace``, ...).
Storing and running need the ``sweep`` extra (``dask[distributed]``, ``pandas``, ``pyarrow``);
describing a space and a scenario does not.
"""
