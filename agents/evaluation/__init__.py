"""Evaluation: every policy on the same cases, scored alike.

* :mod:`~agents.evaluation.suite`: the fixed cases (seeds 10 000 and up, reserved for it);
* :mod:`~agents.evaluation.evaluate`: policies on cases, their metrics, tables, CSV, JSON and
  plots (``python -m agents.evaluation``);
* :mod:`~agents.evaluation.tracks`: policies per track on the bounds' scenario set
  (``--tracks``);
* :mod:`~agents.evaluation.seeds`: results over seeds, with bootstrap intervals;
* :mod:`~agents.evaluation.watch`: policies side by side as a GIF, an MP4 or a window
  (``python -m agents.evaluation.watch``);
* :mod:`~agents.evaluation.tandem`: ``TruckRollTandem-v0``'s baselines on its own fixed suite
  (seeds 11 000 and up) and the rollover-comfort Pareto front of its linear controllers
  (``python -m agents.evaluation.tandem {suite,pareto,tune}``);
* :mod:`~agents.evaluation.baselines`: the baselines' tuning sweeps and measurements
  (``python -m agents.evaluation.baselines``).

A new metric is a field of :class:`~agents.evaluation.evaluate.EpisodeResult` and a column of
the summary.
"""
