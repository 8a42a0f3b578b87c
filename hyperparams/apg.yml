# Analytic policy gradients through the simulator (agents.learning.apg): a residual on LQR-FF,
# trained by backpropagation through whole episodes. train.py reads this file; rl_zoo3 does not
# know the learner (its runs are PPO models: rl_zoo3 and train.py --algo ppo -i RUN read them).
TruckRoll-v0:
  n_timesteps: !!float 2.4e6          # environment steps: 120 batches of 32 episodes of 625 steps
  residual: {base: lqr_ff, scale: 2.0}
  env_kwargs: {action_mode: antisymmetric}
  batch_episodes: 32
  learning_rate: !!float 2e-3
  learning_rate_final: !!float 2e-4
  tau_start: 0.03
  tau_end: 0.005
  pressure_barrier: 0.95
  pressure_weight: 30.0
  stop_weight: 10.0
  rate_weight: !!float 1e-3
  max_grad_norm: 1.0
  net_arch: [64, 64]

TruckRollPreview-v0:
  n_timesteps: !!float 2.4e6          # the preview of 1 s is in the observation (the track's)
  residual: {base: lqr_ff, scale: 2.0}
  env_kwargs: {action_mode: antisymmetric}
  batch_episodes: 32
  learning_rate: !!float 2e-3
  learning_rate_final: !!float 2e-4
  tau_start: 0.03
  tau_end: 0.005
  pressure_barrier: 0.95
  pressure_weight: 30.0
  stop_weight: 10.0
  rate_weight: !!float 1e-3
  max_grad_norm: 1.0
  net_arch: [64, 64]
