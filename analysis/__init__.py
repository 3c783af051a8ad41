"""Results of sweeps: load them, measure them, draw the paper's figures, write the report.

- :mod:`analysis.load`: ``load_sweep(dir)`` -> :class:`~analysis.load.SweepData` (runs, steps,
  events, candidates, SUMO's fcd/ssm/tripinfo/collisions as DataFrames, units in the names)
- :mod:`analysis.sumo_xml`: SUMO's XML outputs of one run as DataFrames
- :mod:`analysis.metrics`, :mod:`analysis.traffic`, :mod:`analysis.run_metrics`: the numbers
- :mod:`analysis.claims`: the paper's headline numbers against the sweep's, with verdicts
- :mod:`analysis.figures` (and ``figures_*``), :mod:`analysis.style`: the figures
- :mod:`analysis.report`: ``report.md`` / ``report.json``
- :mod:`analysis.cli`: ``rampctl figures``; :mod:`analysis.notebook_exec`: runs ``notebooks/``

Nothing is imported here, so ``rampctl`` (which imports :mod:`analysis.cli`) starts fast.
"""
