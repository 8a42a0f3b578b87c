"""TruckRoll-v0 is unchanged bit for bit: episodes recorded before the step became generic over
plants (the two-axle and the tandem truck on one core, issue 21) are replayed and compared.

Three recordings (``tests/data/two_axle_recorded.npz``): a single env under strong alternating
currents (relief valves open and shut, the bump stops are met), the batched env with random
actions and autoresets, and the orifice flow law with the antisymmetric action and the sensor
observation. On the machine and library versions that recorded them the states, rewards and
observations must be equal to the last bit; elsewhere (another CPU's BLAS kernels round
differently) to 1e-12 of each column's range.

Re-record (only on purpose, with the step unchanged): ``python -m tests.test_recorded``.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import scipy

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from truckroll_env.vector import TruckRollVectorEnv

DATA = Path(__file__).parent / "data" / "two_axle_recorded.npz"
STEPS = 300


def fingerprint() -> str:
    """The CPU and the numerical libraries: where these are the recording's, bits must match."""
    cpu = platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return f"{cpu} | numpy {np.__version__} | scipy {scipy.__version__}"


def _push(k: int, n: int) -> np.ndarray:
    """Full antisymmetric currents that change side every 0.5 s, with a small common-mode
    ripple: the body is pressed onto a stop, relief valves open and shut, wheels lift."""
    side = 1.0 if (k // 25) % 2 else -1.0
    base = np.array([1.0, -1.0, 1.0, -1.0] if n == 4 else [-1.0, 1.0])
    return np.clip(side * base + 0.1 * np.sin(0.37 * k), -1.0, 1.0).astype(np.float32)


def _single(kwargs: dict, options: dict, seed: int) -> dict[str, np.ndarray]:
    env = gym.make("TruckRoll-v0", **kwargs)
    obs, _ = env.reset(seed=seed, options=options)
    n = env.action_space.shape[0]
    states, rewards, observations, flags = [], [], [obs], []
    for k in range(STEPS):
        obs, reward, terminated, truncated, info = env.step(_push(k, n))
        states.append(env.unwrapped.state.copy())
        rewards.append([reward, info["cost"], info["R_f"], info["R_r"]])
        observations.append(obs)
        flags.append([info["relief_active"], info["travel_violation"], info["lift_off"]])
        if terminated or truncated:
            obs, _ = env.reset()
            observations.append(obs)
    return {"state": np.array(states), "reward": np.array(rewards),
            "obs": np.array(observations), "flags": np.array(flags)}  # fmt: skip


def _vector() -> dict[str, np.ndarray]:
    venv = TruckRollVectorEnv(3)
    obs, _ = venv.reset(seed=11)
    rng = np.random.default_rng(5)
    states, rewards, observations = [], [], [obs]
    for _ in range(STEPS):
        obs, reward, terminated, truncated, info = venv.step(rng.uniform(-1, 1, (3, 4)))
        states.append(venv.state.copy())
        rewards.append(np.concatenate([reward, info["cost"], terminated, truncated]))
        observations.append(obs)
    return {"state": np.array(states), "reward": np.array(rewards), "obs": np.array(observations)}


def record() -> dict[str, np.ndarray]:
    """Every recorded array by name."""
    runs = {
        "single": _single({}, {"manoeuvre": "step", "speed_kmh": 60,
                               "target_peak_load_transfer": 0.3}, 0),  # fmt: skip
        "vector": _vector(),
        "orifice": _single({"valve_flow": "orifice", "action_mode": "antisymmetric",
                            "observation": "sensors"}, {"manoeuvre": "fishhook"}, 8),  # fmt: skip
    }
    return {f"{run}_{key}": value for run, arrays in runs.items() for key, value in arrays.items()}


def test_recorded_two_axle_episodes_are_unchanged() -> None:
    stored = np.load(DATA)
    meta = json.loads(str(stored["meta"]))
    now = record()
    assert sorted(now) == sorted(k for k in stored.files if k != "meta")
    # the recording itself: relief valves opened and stops were met, so the test sees both
    flags = stored["single_flags"].sum(axis=0)  # relief, on a stop, lift-off
    assert flags[0] > 200 and flags[1] > 50 and flags[2] > 5
    exact = meta["fingerprint"] == fingerprint()
    for key, value in now.items():
        ref = stored[key]
        assert value.shape == ref.shape, key
        if exact:
            assert np.array_equal(value, ref), f"{key}: not bit for bit ({fingerprint()})"
        else:  # pragma: no cover - another machine's BLAS
            # in float64 (a float32 column's range plus 1e-300 would round to 0, and 0 / 0 is
            # NaN); a float32 array (the observations) may round a last bit the other way
            tolerance = 1e-12 if ref.dtype == np.float64 else 2.0**-22
            ref64, value64 = ref.astype(np.float64), value.astype(np.float64)
            scale = np.abs(ref64).max(axis=0) + 1e-300
            np.testing.assert_array_less(np.abs(value64 - ref64) / scale, tolerance, err_msg=key)


if __name__ == "__main__":
    DATA.parent.mkdir(exist_ok=True)
    arrays = record()
    np.savez_compressed(DATA, meta=json.dumps({"fingerprint": fingerprint(), "steps": STEPS}),
                        **arrays)  # fmt: skip
    print(f"recorded {len(arrays)} arrays on {fingerprint()} into {DATA}")
    if not any(np.isnan(v).any() for v in arrays.values()):
        pytest.main([__file__, "-q", "-p", "no:cacheprovider"])
