# A2C on TruckRoll-v0 (rl_zoo3 format): many trucks in the batched env, residual on LQR-FF.
TruckRoll-v0: &truckroll
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 16
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  env_wrapper:  # the residual agent: its action is added to LQR-FF's (agents/learning/residual.py)
    - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}
  n_steps: 8
  learning_rate: 0.0007
  gamma: 0.99
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

# the preview track (steering of the next 1 s in the observation): the same recipe
TruckRollPreview-v0: *truckroll

default:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 8
  normalize: true
