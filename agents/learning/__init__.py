"""Learning: policies trained with Stable-Baselines3, and everything a training run leaves behind.

* :mod:`~agents.learning.training`: ``train(RunSpec)``, the env stack and a clean save on Ctrl-C
  or SIGTERM (``train.py`` is its command line);
* :mod:`~agents.learning.hyperparams`: ``hyperparams/<algo>.yml`` in rl_zoo3's keys, and the
  values of the command line;
* :mod:`~agents.learning.callbacks`: saves beside their statistics, evaluation with the peak
  ``max|R|``, rollover metrics in TensorBoard;
* :mod:`~agents.learning.residual`: residual agents, a learned correction on a baseline;
* :mod:`~agents.learning.run_folder`: :class:`~agents.learning.run_folder.RunFolder`, the one
  owner of a run folder's files, ours and rl_zoo3's (the latest readable save, the model to
  evaluate); :mod:`~agents.learning.formats` their safe formats;
* :mod:`~agents.learning.checkpoint`: a trained model loaded safely, as a policy or to resume;
* :mod:`~agents.learning.sweep`: seeds and hyperparameter searches on Optuna
  (``python -m agents.learning.sweep``), one module per job.

A new learner (a differentiable-simulator learner, imitation of the MPC, ...) is a module or a
package here beside ``training``, writing its runs through ``RunFolder``.
"""
