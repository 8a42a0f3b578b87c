"""How the baselines were tuned and measured: their sweeps and comparisons, one module each.

* :mod:`~agents.evaluation.baselines.cases`: the training episodes every sweep scores on (seeds
  below the evaluation suite's), and one episode's summary.
* :mod:`~agents.evaluation.baselines.lqr`: the LQR and LQR-FF weight sweep.
* :mod:`~agents.evaluation.baselines.lqr_preview`: the preview LQR's weight sweep.
* :mod:`~agents.evaluation.baselines.lqg`: the LQG against LQR-FF, and its process-noise sweep.
* :mod:`~agents.evaluation.baselines.mpc`: the MPCs against LQR-FF and the clairvoyant bound;
* :mod:`~agents.evaluation.baselines.bound`: the clairvoyant bound on the suite's cases.

Run ``python -m agents.evaluation.baselines {lqr,lqr_preview,lqg,mpc,bound} ...``. A new controller's
tuning sweep is a module here; the controller itself lives in :mod:`agents.controllers`.
"""
