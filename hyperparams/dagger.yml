# DAgger on the MPC (agents.learning.imitation; Ross, Gordon, Bagnell, AISTATS 2011): behaviour
# cloning, then rounds in which the learner drives (mixed with the expert by beta), the MPC labels
# the states it visits in the shadow, and the network is refitted on everything labelled so far.
# The budget is split evenly over the 1 + dagger_iterations rounds.
TruckRoll-v0:
  n_timesteps: 125000                 # labelled environment steps: 5 rounds of 40 episodes
  expert: mpc
  residual: {base: lqr_ff, scale: 2.0}   # --hyperparams residual:None: the plain actor
  env_kwargs: {action_mode: antisymmetric}
  dagger_iterations: 4
  beta: 0.5                           # the expert's share in round 1, halved every round
  beta_decay: 0.5
  batch_episodes: 20
  epochs: 20
  minibatch_size: 256
  learning_rate: !!float 1e-3
  learning_rate_final: !!float 1e-4
  weight_decay: 0.0
  warm_start: true
  net_arch: [64, 64]

TruckRollPreview-v0:
  n_timesteps: 125000
  expert: mpc_preview
  residual: {base: lqr_ff, scale: 2.0}   # --hyperparams residual:None: the plain actor
  env_kwargs: {action_mode: antisymmetric}
  dagger_iterations: 4
  beta: 0.5
  beta_decay: 0.5
  batch_episodes: 20
  epochs: 20
  minibatch_size: 256
  learning_rate: !!float 1e-3
  learning_rate_final: !!float 1e-4
  weight_decay: 0.0
  warm_start: true
  net_arch: [64, 64]
