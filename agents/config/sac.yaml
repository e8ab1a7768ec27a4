# SAC hyperparameters per env id (rl-zoo style). Keys are SB3 SAC keywords plus n_timesteps / policy.
road_env/FullCar-v0:
  n_timesteps: 100000
  policy: MlpPolicy
  learning_rate: 0.001
  buffer_size: 100000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.02
  train_freq: 2
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
# The active-preview task (agents.tasks.active_preview): a residual force on the LQG. Its own keys go to its
# training hooks (agents.tasks.active_preview.hooks): zero_init_log_std (the policy's mean head zeroed, log std
# set), select_every (steps between evaluations on validation roads; the best policy is kept), and, when given,
# lagrangian_step and bc_episodes.
active-preview:
  n_timesteps: 60000
  select_every: 4000
  policy: MlpPolicy
  learning_rate: 0.0003
  buffer_size: 200000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  tau: 0.01
  train_freq: 2
  gradient_steps: 1
  ent_coef: auto
  zero_init_log_std: -2.5
  policy_kwargs:
    net_arch: [64, 64]
