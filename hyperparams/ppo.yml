# PPO on the TruckRoll tracks (rl_zoo3 format): many trucks in the batched env and large batches.
# Each block is the track's recipe; docs/training.md has the levers tried and the results over
# five seeds (`python -m agents.learning.sweep ... --seeds 0 1 2 3 4`, the commands beside them).

# causal track: a residual on LQR-FF (its zero residual is LQR-FF), 2 M steps (about 3 min on
# 2 cores alone, 5-6 min when shared)
TruckRoll-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 256
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  env_wrapper:  # the residual agent: its action is added to LQR-FF's (agents/learning/residual.py)
    - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}
  n_steps: 64
  batch_size: 4096
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

# preview track (1 s of true steering observed): from scratch, 6 M steps (the curve flattens
# after about 4 M; 2 M reach 0.657 on seed 0); a residual on LQR-FF, which ignores the preview,
# learns less
TruckRollPreview-v0:
  n_timesteps: 6000000
  policy: MlpPolicy
  n_envs: 256
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  n_steps: 64
  batch_size: 4096
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

# the three-axle truck on a rough road (TruckRollTandem-v0): a residual on its LQR-FF (the
# suite's baseline: six currents), on the env's reward (w_c = 0.02 s^4/m^2 unless --env-kwargs
# reward_weights:"{'comfort': ...}" sets another trade)
TruckRollTandem-v0:
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 64
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_wrapper:
    - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}
  n_steps: 128
  batch_size: 2048
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.5)"

default:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 8
  normalize: true
