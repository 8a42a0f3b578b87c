"""The callbacks of a training run: saves beside their statistics, evaluation with the peak
``max|R|``, and the rollover metrics in TensorBoard.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from agents.learning.run_folder import drop_replay_buffer, save_model


class SaveWithStats(BaseCallback):
    """Checkpoints every ``save_freq`` steps as ``checkpoints/step_<n>.zip`` (+ statistics, and
    the replay buffer of the newest checkpoint only: one buffer on disk, not one per save)."""

    def __init__(self, save_freq: int, checkpoint: Callable[[int], Path]) -> None:
        """:param checkpoint: the path of the checkpoint after a number of steps
        (:meth:`agents.learning.run_folder.RunFolder.checkpoint`)."""
        super().__init__()
        self.save_freq, self.checkpoint = save_freq, checkpoint
        self.last: Path | None = None

    def _on_step(self) -> bool:
        if (
            self.save_freq > 0
            and self.n_calls % max(self.save_freq // self.training_env.num_envs, 1) == 0
        ):
            path = self.checkpoint(self.num_timesteps)
            path.parent.mkdir(parents=True, exist_ok=True)
            save_model(self.model, path, replay_buffer=True)
            if self.last is not None and self.last != path:
                drop_replay_buffer(self.last)
            self.last = path
        return True


class SaveBest(BaseCallback):
    """On a new best evaluation, save ``best_model.zip`` and its statistics beside it, each
    atomically (SB3's own ``best_model_save_path`` writes the zip in place)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        save_model(self.model, self.path)
        return True


class Reseed(BaseCallback):
    """After each evaluation, reseed the evaluation env: every evaluation sees the same episodes."""

    def __init__(self, eval_env: VecEnv, seed: int) -> None:
        super().__init__()
        self.eval_env, self.seed = eval_env, seed

    def _on_step(self) -> bool:
        self.eval_env.seed(self.seed)
        return True


class PeakEvalCallback(EvalCallback):
    """SB3's ``EvalCallback`` that also keeps the evaluation episodes' peak ``max|R|``.

    After each evaluation, :attr:`last_mean_peak_R` is the mean peak over its episodes (NaN
    until the first evaluation, or when the env reports no ``episode_peak_R``): what the callbacks
    run after an evaluation (their ``parent``) read, e.g. a sweep's pruning.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._peaks: list[float] = []

    @property
    def last_mean_peak_R(self) -> float:
        return float(np.mean(self._peaks)) if self._peaks else float("nan")

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        if locals_["done"] and "episode_peak_R" in locals_["info"]:
            self._peaks.append(float(locals_["info"]["episode_peak_R"]))

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self._peaks = []  # this evaluation's episodes only
        return super()._on_step()


class RolloverMetrics(BaseCallback):
    """TensorBoard scalars of rollover risk: episode peak ``max|R|`` and the rollover rate."""

    def __init__(self, window: int = 100) -> None:
        super().__init__()
        self.window = window
        self.peaks: list[float] = []
        self.rollovers: list[bool] = []

    def _on_training_start(self) -> None:
        from stable_baselines3.common.logger import TensorBoardOutputFormat

        for fmt in self.logger.output_formats:
            if isinstance(fmt, TensorBoardOutputFormat):
                from torch.utils.tensorboard.summary import custom_scalars

                layout = {"rollover": {
                    "episode peak |R|": ["Multiline", ["rollover/episode_peak_R"]],
                    "rollover rate": ["Multiline", ["rollover/rate"]],
                }}  # fmt: skip
                fmt.writer.file_writer.add_summary(custom_scalars(layout))

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done and "episode_peak_R" in info:
                self.peaks.append(float(info["episode_peak_R"]))
                self.rollovers.append(bool(info.get("rollover", info.get("lift_off", False))))
        if self.peaks:
            self.peaks, self.rollovers = self.peaks[-self.window :], self.rollovers[-self.window :]
            self.logger.record("rollover/episode_peak_R", float(np.mean(self.peaks)))
            self.logger.record("rollover/rate", float(np.mean(self.rollovers)))
        return True


class FreezeActor(BaseCallback):
    """Hold an actor-critic policy's actor (its policy network, action head and log std) for the
    first ``steps`` environment steps, so that a fine-tuned policy's new critic learns its values
    before the first policy update acts on them (a fresh critic's advantages would move a good
    policy at random).

    :param steps: environment steps with the actor held.
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = int(steps)
        self._held: list[Any] = []

    def _on_training_start(self) -> None:
        policy = self.model.policy
        parts = [policy.mlp_extractor.policy_net, policy.action_net]
        self._held = [p for part in parts for p in part.parameters() if p.requires_grad]
        if getattr(policy, "log_std", None) is not None and policy.log_std.requires_grad:
            self._held.append(policy.log_std)
        for p in self._held:
            p.requires_grad_(False)

    def _on_step(self) -> bool:
        if self._held and self.num_timesteps >= self.steps:
            for p in self._held:
                p.requires_grad_(True)
            self._held = []
        return True
