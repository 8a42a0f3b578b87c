"""The residual wrapper's stable import path: ``agents.residual.ResidualWrapper``.

rl_zoo3 builds a yml's ``env_wrapper`` by importing it by its dotted path, and that path is written
into ``hyperparams/*.yml`` and into the ``<env_id>/config.yml`` of every run folder, old ones
included; it stays importable here so that ``python -m rl_zoo3.train`` and ``rl_zoo3.enjoy`` keep
working on all of them. The residual agents themselves live in :mod:`agents.learning.residual`.
"""

from agents.learning.residual import ResidualWrapper

__all__ = ["ResidualWrapper"]
