"""The batched TruckRollTandem-v0 as a Stable-Baselines3 ``VecEnv``.

>>> from truckroll_env.tandem.sb3 import TruckRollTandemSB3VecEnv
>>> venv = TruckRollTandemSB3VecEnv(num_envs=2)
>>> venv.seed(0)
[0, 1]
>>> venv.reset().shape
(2, 44)
"""

from __future__ import annotations

from typing import Any

from truckroll_env.sb3 import TruckRollSB3VecEnv
from truckroll_env.tandem.simulation import COMFORT_AXES, LOAD_TRANSFERS
from truckroll_env.tandem.vector import TruckRollTandemVectorEnv


class TruckRollTandemSB3VecEnv(TruckRollSB3VecEnv):
    """N tandem trucks behind SB3's ``VecEnv`` interface, as
    :class:`truckroll_env.sb3.TruckRollSB3VecEnv` for the two-axle truck: an episode's last info
    holds ``terminal_observation``, ``TimeLimit.truncated``, ``episode_peak_R`` (peak
    ``max_i |R_i|``), ``rollover`` (a wheel lifted off), and its comfort: ``episode_a_v`` (the
    ISO 2631-1 total value, m/s^2) and ``episode_a_w_<axis>``.

    :param num_envs: number of trucks.
    :param max_episode_steps: truncation after this many steps (default: the episode length).
    :param kwargs: the arguments of :class:`truckroll_env.tandem.env.TruckRollTandemEnv`.
    """

    vector_class = TruckRollTandemVectorEnv
    load_transfer_keys = LOAD_TRANSFERS

    def _episode_metrics(self, step_info: dict[str, Any], i: int) -> dict[str, Any]:
        metrics = {"episode_a_v": float(step_info["a_v"][i])}
        for axis in COMFORT_AXES:
            metrics[f"episode_a_w_{axis}"] = float(step_info[f"a_w_{axis}"][i])
        return metrics


__all__ = ["TruckRollTandemSB3VecEnv"]
