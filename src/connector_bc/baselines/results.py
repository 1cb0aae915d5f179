"""``python -m connector_bc.baselines.results``: the baselines' results table (docs/results/baselines.md).

The command keeps this name (README, docs/results/baselines.md); the table itself is
``experiments/baseline_results.py``, in the experiments layer, since it rolls every baseline out in
the twin. Nothing imports this module: it is only run, and its one import is the layers contract's
listed exception (pyproject.toml, ``[tool.importlinter]``).
"""

if __name__ == "__main__":
    from connector_bc.experiments.baseline_results import main

    raise SystemExit(main())
