# TD3 on TruckRoll-v0 (rl_zoo3 format): residual on LQR with feedforward, Gaussian exploration.
TruckRoll-v0: &truckroll
  n_timesteps: 120000
  policy: MlpPolicy
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  env_wrapper:  # the residual agent: its action is added to LQR-FF's (agents/learning/residual.py)
    - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}
  noise_type: normal
  noise_std: 0.1
  learning_rate: 0.001
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"

# the preview track (steering of the next 1 s in the observation): the same recipe
TruckRollPreview-v0: *truckroll

default:
  n_timesteps: 100000
  policy: MlpPolicy
  normalize: true
  noise_type: normal
  noise_std: 0.1
