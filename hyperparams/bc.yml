# Behaviour cloning of the MPC (agents.learning.imitation): the network fitted to the MPC's
# currents on the MPC's own trajectories. train.py reads this file; rl_zoo3 does not know the
# learner (its runs are PPO models: rl_zoo3 and train.py --algo ppo -i RUN read them).
TruckRoll-v0:
  n_timesteps: 125000                 # labelled environment steps: 200 episodes of 625 steps
  expert: mpc
  residual: {base: lqr_ff, scale: 2.0}   # --hyperparams residual:None: the plain actor
  env_kwargs: {action_mode: antisymmetric}
  dagger_iterations: 0
  batch_episodes: 16
  epochs: 20
  minibatch_size: 256
  learning_rate: !!float 1e-3
  learning_rate_final: !!float 1e-4
  weight_decay: 0.0
  net_arch: [64, 64]

TruckRollPreview-v0:
  n_timesteps: 125000                 # the preview of 1 s is in the observation (the track's)
  expert: mpc_preview
  residual: {base: lqr_ff, scale: 2.0}   # --hyperparams residual:None: the plain actor
  env_kwargs: {action_mode: antisymmetric}
  dagger_iterations: 0
  batch_episodes: 16
  epochs: 20
  minibatch_size: 256
  learning_rate: !!float 1e-3
  learning_rate_final: !!float 1e-4
  weight_decay: 0.0
  net_arch: [64, 64]
