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
