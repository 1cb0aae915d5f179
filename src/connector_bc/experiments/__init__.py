"""The paper's empirical study (§IV) in the twin: ``connector-bc study NAME`` and ``study report DIR``.

- :mod:`~connector_bc.experiments.scales`: ``paper`` (the exact protocol), ``cpu`` (a documented
  2-core reduction), ``tiny`` (tests); every reduction is printed in the report header.
- :mod:`~connector_bc.experiments.cells`: a cell is one (config, seed): collect (cached per
  dataset spec), train, evaluate; keyed by a hash of its config, so studies share and resume cells.
- :mod:`~connector_bc.experiments.studies`: the studies as stages of cells, and the runner.
- :mod:`~connector_bc.experiments.backends`: a local process pool or Ray tasks.
- :mod:`~connector_bc.experiments.report`: tables (with the paper's numbers beside them), CSV,
  figures, the claims, and one HTML page; each kind of page renders in its own ``*_report.py``
  (``report.RENDERERS``), on the shared pieces of ``report_tables.py``. The paper's numbers are
  data: ``paper_values.toml``.

Heavy modules (torch, MuJoCo, Ray, matplotlib) are imported inside the functions that need them.
"""
