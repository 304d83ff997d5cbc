# Sized for 2 CPU cores: a smaller network, more updates per step, a 30-minute bound per seed.
net:
  branches: {objects: [128], view: [128], crop: [128]}
  pre_lstm: [256]
  lstm_hidden: 256
  lstm_layers: 1
  post_lstm: []
  value: [128]
  advantage: [128]
  advantage_extra_key: allowed
  action_mask: false
  input_noise: {objects: 0.1, view: 0.05, crop: 0.05}
  input_dropout: {objects: 0.1, view: 0.1, crop: 0.1}
drqn:
  learning_rate: 3.0e-4
  buffer_size: 3000
  min_episodes: 16
  batch_size: 16
  sampler: tail
  max_len: 30
  success_fraction: 0.5
  gamma: 1.0
  train_freq: 8
  target_update_interval: 200
  double_q: true
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.02
  exploration_steps: 100000
train:
  total_steps: 600000
  time_limit_minutes: 30
  n_envs: 16
  validation_tasks: 100
  validate_every: 25000
  checkpoint_every: 25000
