# The paper's network and training (docs/guides/task.md, "The network"): for a GPU. On 2 CPU cores it does ~700 updates an hour.
net:
  branches: {objects: [512, 512], view: [512], crop: [512]}
  pre_lstm: [1536]          # reference code: an extra FC 1536 before the LSTM
  lstm_hidden: 1536
  lstm_layers: 3
  post_lstm: []
  value: [1024]             # the FC 2048 split 1024/1024 into the two streams
  advantage: [1024]
  advantage_extra_key: allowed
  action_mask: false
  input_noise: {objects: 0.1, view: 0.05, crop: 0.05}
  input_dropout: {objects: 0.1, view: 0.1, crop: 0.1}
drqn:
  learning_rate: 1.0e-5
  buffer_size: 7500         # episodes per memory (successful / unsuccessful)
  min_episodes: 48
  batch_size: 16            # 8 successful + 8 unsuccessful
  sampler: tail
  max_len: 30
  success_fraction: 0.5
  gamma: 1.0
  train_freq: 25
  target_update_interval: 200
  double_q: false
  exploration_initial_eps: 0.1
  exploration_final_eps: 0.001
  exploration_steps: 100000
train:
  total_steps: 20000000
  n_envs: 16
  validation_tasks: 500
  validate_every: 100000
  checkpoint_every: 100000
