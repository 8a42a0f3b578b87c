args:
  algo: apg
  env_id: TruckRoll-v0
  n_timesteps: 2400000
  seed: 2
  log_folder: logs
  eval_freq: 400000
  eval_episodes: 32
  save_freq: -1
  tensorboard_log: null
  conf_file: null
  env_kwargs: {}
  n_envs: null
  vec_env: batched
  trained_agent: null
  device: cpu
  progress: null
  threads: 1
  final_evaluation: false
  verbose: 1
  trust_checkpoint: false
hyperparams:
  policy: MlpPolicy
  normalize: false
  residual:
    base: lqr_ff
    scale: 2.0
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)
env_kwargs:
  action_mode: antisymmetric
n_timesteps: 2400000
n_envs: 32
apg:
  batch_episodes: 32
  learning_rate: 0.002
  learning_rate_final: 0.0002
  tau_start: 0.03
  tau_end: 0.005
  pressure_barrier: 0.95
  pressure_weight: 30.0
  stop_weight: 10.0
  rate_weight: 0.001
  max_grad_norm: 1.0
  net_arch:
  - 64
  - 64
  exploration_std: 0.05
command: train.py --algo apg --seed 2 --eval-freq 400000 --eval-episodes 32 --no-final-evaluation
versions:
  truckroll: 0.1.0
  python: 3.11.7
  numpy: 2.4.6
  gymnasium: 1.4.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
