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
