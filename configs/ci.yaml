# Tiny: for tests and `avos demo --fast`.
net:
  branches: {objects: [32], view: [16], crop: [16]}
  pre_lstm: [32]
  lstm_hidden: 32
  lstm_layers: 1
  value: [32]
  advantage: [32]
drqn:
  learning_rate: 1.0e-3
  buffer_size: 200
  min_episodes: 2
  batch_size: 4
  max_len: 10
  train_freq: 16
  target_update_interval: 50
  exploration_initial_eps: 0.5
  exploration_final_eps: 0.05
  exploration_steps: 2000
train:
  total_steps: 3000
  n_envs: 8
  validation_tasks: 10
  validate_every: 1000
  checkpoint_every: 1000
