"""Controllers, bounds, learners and their evaluation for TruckRoll, one package per concern.

* :mod:`agents.controllers`: designed policies (zero current, LQR, LQR-FF, LQG, preview LQR, MPC)
  behind one interface, and their registry by name;
* :mod:`agents.bounds`: the clairvoyant, causal and preview bounds, linear programs on one builder;
* :mod:`agents.learning`: Stable-Baselines3 training, residual agents, checkpoints, the run
  folder and its files, sweeps over seeds and hyperparameters;
* :mod:`agents.evaluation`: the fixed suite, its metrics and tables, statistics over seeds, the
  rear-view videos, and the baselines' tuning sweeps;
* :mod:`agents.analysis`: the seed paper's frequency responses and double lane change.

Controllers import no other package of ``agents``; bounds import no learning; ``truckroll_env``
imports none of it (``tests/test_layout.py`` checks every direction).
"""
