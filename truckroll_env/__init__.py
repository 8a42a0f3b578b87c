"""TruckRoll: learning-based active anti-roll control of heavy trucks.

Importing the package registers the two tracks of the benchmark with Gymnasium (idempotently):

* ``TruckRoll-v0``: causal, the controller sees the truck and the steering so far;
* ``TruckRollPreview-v0``: the same, with the steering of the next 1 s in the observation
  (``steering_preview=1.0``), what a driver model or a planned path could tell it.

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

for _env_id, _kwargs in TRACKS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="truckroll_env.env:TruckRollEnv",
            vector_entry_point="truckroll_env.vector:TruckRollVectorEnv",
            max_episode_steps=episode_steps(),  # EPISODE_SECONDS at the default dt
            kwargs=dict(_kwargs),
        )
