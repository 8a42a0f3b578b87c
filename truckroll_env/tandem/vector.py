"""A natively batched TruckRollTandem-v0: N tandem trucks stepped with array operations.

``gymnasium.make_vec("TruckRollTandem-v0", num_envs=N, vectorization_mode="vector_entry_point")``.
The two-axle batched env (:class:`truckroll_env.vector.TruckRollVectorEnv`: seeding ``seed + i``
as :class:`gymnasium.vector.SyncVectorEnv` does, autoreset by ``autoreset_mode``) over the tandem
truck's core (:class:`truckroll_env.tandem.core.TandemBatch`): sub-env ``i`` steps exactly as a
single ``TruckRollTandem-v0`` reset with ``seed + i``.
"""

from __future__ import annotations

from truckroll_env.tandem.core import TANDEM_INFO_KEYS, TANDEM_INFO_VECTORS, TandemBatch
from truckroll_env.tandem.simulation import check_tandem_options, tandem_config_from_kwargs
from truckroll_env.vector import TruckRollVectorEnv

#: per-step info arrays of the batched tandem env
TANDEM_VECTOR_INFO_KEYS: tuple[str, ...] = (*TANDEM_INFO_KEYS, *TANDEM_INFO_VECTORS, "speed")


class TruckRollTandemVectorEnv(TruckRollVectorEnv):
    """N TruckRollTandem-v0 trucks in arrays. Takes the keyword arguments of
    :class:`truckroll_env.tandem.env.TruckRollTandemEnv`, and ``num_envs``,
    ``max_episode_steps`` and ``autoreset_mode`` as :class:`truckroll_env.vector.TruckRollVectorEnv`.
    """

    make_config = staticmethod(tandem_config_from_kwargs)
    core_class = TandemBatch
    info_keys = TANDEM_VECTOR_INFO_KEYS
    check_options = staticmethod(check_tandem_options)


__all__ = ["TANDEM_VECTOR_INFO_KEYS", "TruckRollTandemVectorEnv"]
