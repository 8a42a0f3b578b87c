# TQC (sb3-contrib) on TruckRoll-v0, rl_zoo3 format: SAC's recipe (hyperparams/sac.yml) with
# truncated quantile critics. A residual agent on LQR with steering feedforward.
TruckRoll-v0: &truckroll
  n_timesteps: 120000
  policy: MlpPolicy
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  env_wrapper:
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
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[64, 64], n_critics=2, n_quantiles=25)"

TruckRollPreview-v0: *truckroll

default:
  n_timesteps: 100000
  policy: MlpPolicy
  normalize: true
