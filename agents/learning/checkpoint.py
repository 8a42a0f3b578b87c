"""Loading trained checkpoints as policies, with their normalisation and residual base, safely.

A checkpoint is a run folder (``logs/sac/TruckRoll-v0_1``: its ``best_model.zip``, else the final
model) or a model file ``X.zip``; which files it holds, ours or rl_zoo3's, and which of them to
load is :mod:`agents.learning.run_folder`'s (:func:`~agents.learning.run_folder.resolve`,
:func:`~agents.learning.run_folder.latest_save`).

Loading runs no code from the files. A model zip's ``data`` entry is JSON, but SB3 stores some of
its fields (``":serialized:"``: the spaces, the policy class, schedules, ...) as cloudpickle, which
``load`` would unpickle; here every such field is rebuilt instead (:func:`safe_custom_objects`:
from the env, the algorithm and ``config.yml``'s hyperparameters) and handed to SB3 as
``custom_objects``, which SB3 2.9 uses in place of the pickled value without reading it. The
network tensors are read by SB3 with ``torch.load(..., weights_only=True)``, which refuses any
pickle that is not plain tensors. The statistics and replay buffers are ``.npz`` read with
``allow_pickle=False`` (:mod:`agents.learning.formats`). The older pickled files, and zip fields that cannot be
rebuilt, are read only for a trusted checkpoint (``trusted=True``, ``--trust-checkpoint``).

Every failure (missing or corrupt file, spaces that do not match the env, an untrusted pickle) is a
``ValueError`` that says what is wrong.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.controllers.policy import BasePolicy
from agents.controllers.registry import make_baseline
from agents.learning.formats import TRUST_FLAG, read_model_data
from agents.learning.hyperparams import ALGOS, LEARNERS, algo_kwargs_from, describe_run
from agents.learning.residual import check_scale, combine
from agents.learning.run_folder import (
    CheckpointFiles,
    find_replay_buffer,
    find_stats,
    latest_save,
    resolve,
    stats_for,
    vecnormalize_path,
)
from truckroll_env import TANDEM_ENV_ID

#: env arguments that set the policy's interface (``reward``: the peak reward's observed running
#: peak; the suite's metric does not depend on the reward); the rest (the plant) must match
INTERFACE_KWARGS = ("action_mode", "observation", "sensor_noise", "steering_preview",
                    "steering_history", "reward")  # fmt: skip
#: plant arguments a checkpoint may be evaluated under although trained with another value: the
#: valve's flow law and its resolution, a transfer test of model error (a policy trained on the
#: seed paper's linearised valve run on the orifice law it linearises), as the linear controllers
#: and the MPC designed on the linear model are run on either law
TRANSFER_KWARGS = ("valve_flow", "valve_substeps")
#: env arguments that shape only the training signal: neither the plant nor what the policy sees
#: (a policy trained on another reward weighting is evaluated on the suite's plant as it is; the
#: suite's metrics do not read the reward)
REWARD_KWARGS = ("reward_weights",)

#: the rollout's running state in a zip: ``None``, which the next ``learn`` resets (the episode
#: info windows start empty after a resume: only the ``rollout/ep_*`` logs see it)
ROLLOUT_STATE = ("_last_obs", "_last_episode_starts", "_last_original_obs", "ep_info_buffer",
                 "ep_success_buffer")  # fmt: skip

#: the ``":serialized:"`` fields of SB3 2.9's zips that :func:`safe_custom_objects` rebuilds
REBUILT_FIELDS = ("observation_space", "action_space", "policy_class", "lr_schedule",
                  "learning_rate", "clip_range", "clip_range_vf", "train_freq",
                  "replay_buffer_class", "rollout_buffer_class", "action_noise",
                  "policy_kwargs", "target_entropy", *ROLLOUT_STATE)  # fmt: skip




def serialized_fields(data: dict[str, Any]) -> list[str]:
    """The fields of a zip's data that SB3 would unpickle (``{":serialized:": ...}``)."""
    return [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]



def _guess_algos(data: dict[str, Any], config: dict[str, Any]) -> list[str]:
    """The algorithm of a zip: config.yml's, else the one whose policies module the JSON names."""
    algo = (config.get("args") or {}).get("algo")
    algo = LEARNERS.get(algo, algo)
    if algo in ALGOS:
        return [algo]
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    guess = [name for name, cls in ALGOS.items() if cls.__module__.rsplit(".", 1)[0] in module]
    return guess + [name for name in ALGOS if name not in guess]


def _check_spaces(data: dict[str, Any], env: gym.Env | VecEnv, label: str) -> None:
    for space in ("observation_space", "action_space"):
        entry = data.get(space)
        shape = entry.get("_shape") if isinstance(entry, dict) else None
        expected = getattr(env, space).shape
        if isinstance(shape, list) and tuple(shape) != tuple(expected):
            raise ValueError(f"checkpoint {label}: its {space} has shape {tuple(shape)}, the "
                             f"env's {expected}")  # fmt: skip


def safe_custom_objects(
    cls: type[BaseAlgorithm],
    data: dict[str, Any],
    env: gym.Env | VecEnv,
    hyperparams: dict[str, Any],
    trusted: bool = False,
    label: str = "",
) -> dict[str, Any]:
    """A replacement for every ``":serialized:"`` field of ``data``, so that SB3 unpickles none.

    The replacements are the attributes of a fresh ``cls`` on ``env`` built from the run's
    hyperparameters and not set up (no networks): the env's spaces, the algorithm's policy class
    for the ``policy`` alias, constant schedules of the hyperparameters' values, the buffer
    classes, the train frequency, the action noise of ``noise_type`` (else none), the policy
    keyword arguments (``net_arch`` from the JSON when the hyperparameters give none), and
    ``None`` for the rollout's running state (:data:`ROLLOUT_STATE`).

    :raises ValueError: a serialized field outside :data:`REBUILT_FIELDS` (unless ``trusted``:
        then SB3 unpickles it, after a warning), or a bad hyperparameter.
    """
    fields = serialized_fields(data)
    unknown = [k for k in fields if k not in REBUILT_FIELDS and k != "env"]
    if unknown and not trusted:
        raise ValueError(
            f"checkpoint {label}: cannot rebuild its serialized field(s) {', '.join(unknown)} "
            f"without unpickling them, which can run arbitrary code; pass {TRUST_FLAG} "
            "(trusted=True in the API) only if you trust its source"
        )
    if unknown:
        warnings.warn(f"checkpoint {label}: unpickling its field(s) {', '.join(unknown)} because "
                      "it is trusted: a pickle can run arbitrary code", UserWarning, stacklevel=2)  # fmt: skip
    policy = hyperparams.get("policy", "MlpPolicy")
    if not isinstance(policy, str) or policy not in cls.policy_aliases:
        raise ValueError(f"policy {policy!r} is not one of {cls.__name__}'s "
                         f"{', '.join(cls.policy_aliases)}")  # fmt: skip
    kwargs = algo_kwargs_from(hyperparams, int(np.prod(env.action_space.shape)))
    if not issubclass(cls, OffPolicyAlgorithm):
        kwargs.pop("action_noise", None)
    try:
        with warnings.catch_warnings():  # a throwaway instance: its advice (batch sizes) is noise
            warnings.simplefilter("ignore")
            fresh = cls(policy, env, _init_setup_model=False, **kwargs)  # type: ignore[call-arg]
        fresh._setup_lr_schedule()
        if isinstance(fresh, OffPolicyAlgorithm):
            fresh._convert_train_freq()
    except (TypeError, ValueError, AssertionError) as exc:
        raise ValueError(f"bad hyperparameter for {cls.__name__.lower()}: {exc}") from None
    objects: dict[str, Any] = {}
    for key in fields:
        if key not in REBUILT_FIELDS:
            continue
        value = None if key in ROLLOUT_STATE else getattr(fresh, key, None)
        if key == "target_entropy":  # TQC keeps it as a numpy scalar; set up with the networks
            wanted = kwargs.get("target_entropy", "auto")
            value = np.float32(-np.prod(env.action_space.shape) if wanted == "auto" else wanted)
        if key == "policy_kwargs":
            value = dict(value or {})
            net_arch = data[key].get("net_arch")
            if "net_arch" not in value and isinstance(net_arch, (list, dict)):
                value["net_arch"] = net_arch
        objects[key] = value
    if "env" in data:  # SB3 saves none; a name here would be gym.make-d (importing its module)
        objects["env"] = None
    return objects


def load_model(
    files: CheckpointFiles,
    env: gym.Env | VecEnv,
    device: str = "cpu",
    trusted: bool = False,
    algos: list[str] | None = None,
    attach_env: bool = False,
    hyperparams: dict[str, Any] | None = None,
    **kwargs: Any,
) -> BaseAlgorithm:
    """Load ``files.model`` with no field unpickled (see :func:`safe_custom_objects`).

    :param env: the env the model acts in (its spaces replace the zip's).
    :param algos: the algorithms to try (default: the run's, else all, the likeliest first).
    :param attach_env: pass ``env`` to SB3's ``load`` (to train on), else load for prediction.
    :param hyperparams: the hyperparameters the rebuilt fields come from (default: the run's
        ``config.yml``; resuming gives the new run's).
    :param kwargs: attributes to override, as SB3's ``load`` takes them.
    """
    data = read_model_data(files.model)
    _check_spaces(data, env, files.label)
    if hyperparams is None:
        hyperparams = dict(files.config.get("hyperparams") or {})
    errors = []
    for name in algos or _guess_algos(data, files.config):
        cls = ALGOS[name]
        objects = safe_custom_objects(cls, data, env, hyperparams, trusted, files.label)
        try:
            return cls.load(files.model, env=env if attach_env else None, device=device,
                            custom_objects=objects, **kwargs)  # fmt: skip
        except Exception as exc:  # noqa: BLE001 (try the next algorithm, report all)
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    raise ValueError(f"cannot load {str(files.model)!r} as an SB3 model ({'; '.join(errors)})")


def _canonical(value: Any) -> Any:
    """Compare settings across a YAML round-trip: sequences as tuples, numbers as floats."""
    if isinstance(value, (list, tuple)):
        return tuple(_canonical(v) for v in value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return value


def plant_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env arguments that define the plant and the episodes (all but the interface)."""
    return {k: v for k, v in env_kwargs.items() if k not in INTERFACE_KWARGS and k != "randomize"}


def _env_defaults(env_id: str = "TruckRoll-v0") -> dict[str, Any]:
    """The env's arguments and their defaults: the fields of its configuration."""
    if env_id == TANDEM_ENV_ID:
        from truckroll_env.tandem.simulation import TandemConfig as Config
    else:
        from truckroll_env.simulation import EnvConfig as Config

    return {f.name: getattr(Config(), f.name) for f in dataclasses.fields(Config)}


def trained_env_id(config: dict[str, Any]) -> str:
    """The env a run trained on (``config.yml``'s ``args.env_id``; ``TruckRoll-v0`` for a model
    without a run folder, or a track: the track's own arguments are in its ``env_kwargs``)."""
    env_id = (config.get("args") or {}).get("env_id") or "TruckRoll-v0"
    return TANDEM_ENV_ID if env_id == TANDEM_ENV_ID else "TruckRoll-v0"



class CheckpointPolicy(BasePolicy):
    """A trained SB3 model as a policy on the raw env observation.

    Applies the saved observation normalisation, then the model, then (for a residual agent)
    adds the scaled residual to its baseline's action.

    :param path: a run folder or a model ``.zip``.
    :param device: torch device for the network.
    :param env_kwargs: the evaluation env's plant arguments; a checkpoint trained on another plant
        (another ``dt``, variant, ...) is refused, but for the valve's flow law and resolution
        (:data:`TRANSFER_KWARGS`: a transfer test).
    :param trusted: also read what only a pickle can hold (old ``.pkl`` statistics, zip fields
        that cannot be rebuilt): only for files from a trusted source, since a pickle can run code.
    :param model: of a run folder, ``"best"`` (``best_model.zip``) or ``"final"`` (the model at
        the end of training): :func:`resolve`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        device: str = "cpu",
        env_kwargs: dict[str, Any] | None = None,
        trusted: bool = False,
        model: str = "best",
    ) -> None:
        self.files = resolve(path, model)
        self.name = self.files.label
        #: what the policy is, in words (for titles): :func:`describe_run`
        self.description = describe_run(self.files.config)
        trained_kwargs = dict(self.files.config.get("env_kwargs") or {})
        suite_kwargs = dict(env_kwargs or {})
        #: the env it acts in: ``TruckRoll-v0`` (either track) or ``TruckRollTandem-v0``
        self.env_id = trained_env_id(self.files.config)
        defaults = _env_defaults(self.env_id)
        for key in sorted(set(trained_kwargs) | set(suite_kwargs)):
            if (key in INTERFACE_KWARGS or key in TRANSFER_KWARGS or key in REWARD_KWARGS
                    or key == "randomize"):  # fmt: skip
                continue
            trained = trained_kwargs.get(key, defaults.get(key))
            evaluated = suite_kwargs.get(key, defaults.get(key))
            if _canonical(trained) != _canonical(evaluated):
                raise ValueError(
                    f"checkpoint {self.name} was trained with {key}={trained!r}, "
                    f"the evaluation runs {key}={evaluated!r}"
                )
        self.env_kwargs = {
            **suite_kwargs,
            **{k: v for k, v in trained_kwargs.items() if k in INTERFACE_KWARGS},
        }
        env = gym.make(self.env_id, **self.env_kwargs)
        try:
            _check_spaces(read_model_data(self.files.model), env, self.name)
        except ValueError as exc:
            raise ValueError(f"{exc} (env arguments {self.env_kwargs})") from None
        self.model = load_model(self.files, env, device, trusted)
        #: the deterministic actor in numpy where the network allows it (:func:`numpy_actor`)
        self.fast_actor = numpy_actor(self.model) if device == "cpu" else None
        self.stats = stats_for(self.files, trusted)
        residual = (self.files.config.get("hyperparams") or {}).get("residual")
        self.base: BasePolicy | None = None
        self.scale = 0.0
        if residual:
            self.base = make_baseline(residual.get("base", "lqr_ff"), env.unwrapped)
            self.scale = check_scale(residual.get("scale", 0.3))
        super().__init__(env.observation_space.shape[0], env.action_space.shape[0])

    def reset(self) -> None:
        if self.base is not None:
            self.base.reset()

    def prepare(self, observation: np.ndarray) -> None:
        """The network's first call (torch builds its kernels lazily) and the base's design, before
        the episode's first step; changes no episode memory."""
        obs = np.asarray(observation, dtype=np.float32).reshape(1, -1)
        self.model.predict(self.stats.normalize_obs(obs) if self.stats is not None else obs,
                           deterministic=True)  # fmt: skip
        if self.base is not None:
            self.base.prepare(observation)

    def act(self, observations: np.ndarray) -> np.ndarray:
        obs = observations.astype(np.float32)
        model_obs = self.stats.normalize_obs(obs) if self.stats is not None else obs
        if self.fast_actor is not None:
            action = self.fast_actor(model_obs)
        else:
            action, _ = self.model.predict(model_obs, deterministic=True)
        if self.base is None:
            return action
        base_action, _ = self.base.predict(observations)
        return combine(base_action, action, self.scale)


class _NumpyMLP:
    """A Gaussian actor's mean in float32 numpy, clipped to the action box as SB3's predict."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray, Any]], low: np.ndarray,
                 high: np.ndarray) -> None:  # fmt: skip
        self.layers, self.low, self.high = layers, low, high

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        x = np.asarray(observations, dtype=np.float32).reshape(-1, self.layers[0][0].shape[0])
        for weight, bias, activation in self.layers:
            x = x @ weight + bias
            if activation is not None:
                x = activation(x)
        return np.clip(x, self.low, self.high)


def numpy_actor(model: BaseAlgorithm) -> _NumpyMLP | None:
    """The deterministic action of an on-policy ``MlpPolicy`` (PPO, A2C: a diagonal Gaussian on a
    box, the flatten extractor, tanh or ReLU layers) as a float32 numpy function, or ``None``
    for any other policy. It is SB3's ``predict(obs, deterministic=True)`` to float32 round-off
    (a test), without the torch call overhead of a batch of one: a step in microseconds, not a
    millisecond, which is what a controller on a truck's 20 ms period can afford."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = getattr(model, "policy", None)
    if not (isinstance(policy, ActorCriticPolicy)
            and isinstance(policy.action_space, spaces.Box)
            and isinstance(policy.observation_space, spaces.Box)
            and len(policy.observation_space.shape) == 1
            and isinstance(policy.action_dist, DiagGaussianDistribution)
            and isinstance(policy.pi_features_extractor, FlattenExtractor)
            and not policy.squash_output):  # fmt: skip
        return None
    activations = {torch.nn.Tanh: np.tanh, torch.nn.ReLU: lambda x: np.maximum(x, 0.0)}
    layers: list[tuple[np.ndarray, np.ndarray, Any]] = []
    for module in [*policy.mlp_extractor.policy_net, policy.action_net]:
        if isinstance(module, torch.nn.Linear):
            weight = module.weight.detach().cpu().numpy().astype(np.float32).T.copy()
            bias = (module.bias.detach().cpu().numpy().astype(np.float32) if module.bias is not None
                    else np.zeros(weight.shape[1], dtype=np.float32))  # fmt: skip
            layers.append((weight, bias, None))
        elif type(module) in activations and layers and layers[-1][2] is None:
            layers[-1] = (*layers[-1][:2], activations[type(module)])
        else:
            return None
    space = policy.action_space
    return _NumpyMLP(layers, space.low.astype(np.float32), space.high.astype(np.float32))


@dataclass(frozen=True)
class Resumed:
    """A model loaded to go on training, and what came with it."""

    model: BaseAlgorithm
    files: CheckpointFiles
    buffer_file: Path | None
    buffer_transitions: int

    def summary(self) -> str:
        """One line: what was loaded."""
        buffer = (f"replay buffer {self.buffer_transitions} transitions ({self.buffer_file.name})"
                  if self.buffer_file else "no replay buffer")  # fmt: skip
        stats = self.files.vecnormalize.name if self.files.vecnormalize else "none"
        return (f"resuming from {self.files.model} at {self.model.num_timesteps} steps; "
                f"{buffer}; statistics {stats}")  # fmt: skip


def load_for_training(
    path: str | os.PathLike[str],
    algo: str,
    venv: VecEnv,
    device: str,
    tensorboard_log: str | None,
    seed: int | None = None,
    hyperparams: dict[str, Any] | None = None,
    trusted: bool = False,
) -> Resumed:
    """Resume (``-i``) from a run's latest save (:func:`latest_save`) or a model file: the model
    on the new training env, with its statistics, the new run's ``hyperparams`` (all but the
    network's architecture; default: the saved run's), the seed and, for off-policy algorithms,
    the replay buffer saved beside it.

    :raises ValueError: another algorithm, a bad hyperparameter, a missing statistics file of a
        normalised run, an untrusted pickle, a replay buffer of another size or env count.
    """
    files = latest_save(path)
    trained_algo = (files.config.get("args") or {}).get("algo")
    saved_as = LEARNERS.get(trained_algo, trained_algo)  # an apg run is a ppo model
    if trained_algo and saved_as != algo:
        raise ValueError(f"checkpoint {files.label} is a {saved_as} model, not {algo}")
    if isinstance(venv, VecNormalize):
        stats = find_stats(files.model, trusted)
        if stats is None:
            raise ValueError(
                f"checkpoint {files.label} has no normalisation statistics "
                f"({vecnormalize_path(files.model).name}) but the run normalises observations"
            )
        stats.apply(venv)
    if hyperparams is None:
        hyperparams = dict(files.config.get("hyperparams") or {})
    kwargs = algo_kwargs_from(hyperparams, int(np.prod(venv.action_space.shape)))
    kwargs.pop("policy_kwargs", None)  # the network is the saved one
    model = load_model(files, venv, device, trusted, algos=[algo], attach_env=True,
                       hyperparams=hyperparams, seed=seed, tensorboard_log=tensorboard_log,
                       **kwargs)  # fmt: skip
    buffer_file, transitions = find_replay_buffer(model, files.model, trusted)
    return Resumed(model, files, buffer_file, transitions)
