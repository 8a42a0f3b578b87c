# CrossQ (sb3-contrib) on TruckRoll-v0, rl_zoo3 format: batch-normalised critics and no target
# network; the paper's Adam betas and policy delay. A residual agent on LQR with steering
# feedforward, like hyperparams/sac.yml.
TruckRoll-v0: &truckroll
  n_timesteps: 120000
  policy: MlpPolicy
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    action_mode: antisymmetric
  env_wrapper:
    - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}
  learning_rate: 0.001
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 3
  ent_coef: auto
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], qf=[256, 256]))"

TruckRollPreview-v0: *truckroll

default:
  n_timesteps: 100000
  policy: MlpPolicy
  normalize: true
