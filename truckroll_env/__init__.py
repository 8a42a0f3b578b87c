"""TruckRoll: learning-based active anti-roll control of heavy trucks.

Importing the package registers the envs with Gymnasium (idempotently):

* ``TruckRoll-v0``: causal, the controller sees the truck and the steering so far;
* ``TruckRollPreview-v0``: the same, with the steering of the next 1 s in the observation
  (``steering_preview=1.0``), what a driver model or a planned path could tell it;
* ``TruckRollTandem-v0``: the three-axle truck on a rough road, six actuators, rollover risk
  against ride comfort (:mod:`truckroll_env.tandem.env`), on the same core.

``gymnasium.make("truckroll_env:TruckRoll-v0")`` imports the package by itself.
"""

from gymnasium.envs.registration import register, registry

# the episode's timing only: the package imports no model, so `python -m truckroll_env.model`
# runs that module once, as the script
from truckroll_env.manoeuvres import episode_steps

__version__ = "0.1.0"

ENV_ID = "TruckRoll-v0"
PREVIEW_ENV_ID = "TruckRollPreview-v0"
PREVIEW_SECONDS = 1.0  # s, the preview track's steering preview
#: the benchmark's tracks: id -> the env arguments that make it
TRACKS: dict[str, dict[str, float]] = {
    ENV_ID: {},
    PREVIEW_ENV_ID: {"steering_preview": PREVIEW_SECONDS},
}

TANDEM_ENV_ID = "TruckRollTandem-v0"
#: the envs with a batched twin and an SB3 adapter, by id: (batched env, SB3 adapter) entry points
BATCHED: dict[str, tuple[str, str]] = {
    **{env_id: ("truckroll_env.vector:TruckRollVectorEnv", "truckroll_env.sb3:TruckRollSB3VecEnv")
       for env_id in TRACKS},
    TANDEM_ENV_ID: ("truckroll_env.tandem.vector:TruckRollTandemVectorEnv",
                    "truckroll_env.tandem.sb3:TruckRollTandemSB3VecEnv"),
}  # fmt: skip

if TANDEM_ENV_ID not in registry:
    register(
        id=TANDEM_ENV_ID,
        entry_point="truckroll_env.tandem.env:TruckRollTandemEnv",
        vector_entry_point="truckroll_env.tandem.vector:TruckRollTandemVectorEnv",
        max_episode_steps=episode_steps(),
        kwargs={},
    )

for _env_id, _kwargs in TRACKS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="truckroll_env.env:TruckRollEnv",
            vector_entry_point="truckroll_env.vector:TruckRollVectorEnv",
            max_episode_steps=episode_steps(),  # EPISODE_SECONDS at the default dt
            kwargs=dict(_kwargs),
        )
