# PPO hyperparameters per env id (rl-zoo style). Keys are SB3 PPO keywords plus n_timesteps / policy.
road_env/FullCar-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_steps: 1250
  batch_size: 250
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.95
  gae_lambda: 0.9
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0
# The active-preview task (agents.tasks.active_preview): a residual force on the LQG. Its own keys go to its
# training hooks (agents.tasks.active_preview.hooks): zero_init_log_std (the policy's mean head zeroed, log std
# set), select_every (steps between evaluations on validation roads; the best policy is kept), and, when given,
# lagrangian_step and bc_episodes.
active-preview:
  n_timesteps: 150000
  select_every: 6000
  policy: MlpPolicy
  n_steps: 2000
  batch_size: 250
  n_epochs: 10
  learning_rate: 0.0001
  gamma: 0.98
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0
  zero_init_log_std: -2.0
  policy_kwargs:
    net_arch: [64, 64]
