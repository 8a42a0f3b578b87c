# SAC on TruckRoll-v0, rl_zoo3 format. The default budget finishes in 12 min 18 s (measured, one other job on the cores) on 2 CPU
# cores (64x64 networks, one torch thread). A residual agent: it learns a correction on top of LQR
# with steering feedforward (see agents/learning/residual.py and docs/training.md for what was tried).
TruckRoll-v0: &truckroll
  n_timesteps: 120000
  policy: MlpPolicy
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  env_wrapper:  # the residual agent: its action is added to LQR-FF's (agents/learning/residual.py)
    - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}
  learning_rate: 0.0003
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[64, 64])"

# the preview track (steering of the next 1 s in the observation): the same recipe
TruckRollPreview-v0: *truckroll

default:
  n_timesteps: 100000
  policy: MlpPolicy
  normalize: true
  policy_kwargs: "dict(net_arch=[64, 64])"
