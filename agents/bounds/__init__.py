"""Bounds: the least peak load transfer any policy can reach, each a linear program on one builder.

* :mod:`~agents.bounds.lp`: the one LP builder (scaled plant, peak and travel rows, the relief
  bounds, the HiGHS solve, the sizes and times every result reports);
* :mod:`~agents.bounds.clairvoyant`: the clairvoyant bound of one episode, its replay through the
  env, and open-loop sequences on the simulator core;
* :mod:`~agents.bounds.scenarios`: scenario sets (drawn, mirrored, the fixed library);
* :mod:`~agents.bounds.preview`: the causal and preview bounds over a scenario set.

Run ``python -m agents.bounds`` (one case, or ``--suite``) and ``python -m agents.bounds preview``.
A new bound is a module here on :mod:`agents.bounds.lp`. Bounds import ``truckroll_env``, the
policy interface and no learning.
"""
