"""A sweep worker's settings: its command line as a :class:`SweepConfig`, and the error of bad input."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class SweepError(ValueError):
    """Bad sweep input: the message names the flag and the value."""



@dataclass
class SweepConfig:
    """One worker's command line (:func:`build_parser`); see the module docstring."""

    algo: str
    env_id: str
    study: str
    storage: str | None = None
    n_trials: int | None = None
    seeds: list[int] = field(default_factory=lambda: [0])
    search: bool = False
    pruner: str = "median"
    sampler_seed: int = 0
    val_episodes: int = 20
    report: bool = False
    baselines: list[str] | None = None
    n_timesteps: int | None = None
    n_envs: int | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    conf_file: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 10_000
    eval_episodes: int = 5
    log_folder: str = "logs"
    vec_env: str = "batched"
    device: str = "cpu"
    threads: int = 1
    verbose: int = 0

    def plan(self) -> dict[str, Any]:
        """What every worker of the study must agree on."""
        n = self.n_trials if self.search else len(self.seeds)
        return {"algo": self.algo, "env": self.env_id, "search": self.search,
                "seeds": list(self.seeds) if not self.search else list(self.seeds[:1]),
                "n_trials": n}  # fmt: skip

    @property
    def run_folder_root(self) -> Path:
        return Path(self.log_folder) / self.study

