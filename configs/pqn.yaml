# PQN (batched recurrent Q(λ), no replay, no target network) sized for 2 CPU cores: 256 episodes stepped at
# once in index mode, the same network as configs/quick.yaml plus LayerNorm. Where it departs from the paper
# (which trains DRQN), and why:
# - the learner: PQN instead of DRQN with episode replay. The env serves millions of steps a second and DRQN
#   learns from a few hundred; PQN learns from every step it collects, once per epoch, in large batches.
# - LayerNorm after every hidden layer: what keeps Q-learning without a target network stable (PQN's finding).
# - discount 0.95, impossible moves masked, the previous action as an input, row_mlp, crop dropout 0.5: as in
#   configs/quick.yaml, for the same reasons (see its comments).
# - rewards scaled by 0.1 (the paper: 1): the ±50 declaration rewards then give Q-values of a few units, which
#   suits the MSE loss and a fixed learning rate.
# - ε from 1.0 to 0.02 over the first 1M steps (the paper: 0.1 to 0.001 over 100k): PQN's many envs explore
#   together, and an early fully random phase fills every rollout with varied episodes.
# - input noise on the object matrix only (the paper and quick.yaml also add it to the view and crop embeddings):
#   drawing Gaussian noise for two 1280-wide embeddings of every trained step took a third of an update's time.
# - 2 epochs over each rollout (PQN's references use 4): on 2 cores the update is the cost, and in 5-minute trials
#   on the small world 2 epochs reached the same validation success per minute as 4 with twice the env steps.
algorithm: pqn
net:
  branches: {objects: [128], view: [64], crop: [64]}
  row_mlp: {objects: [32]}
  pre_lstm: [128]
  lstm_hidden: 128
  lstm_layers: 1
  post_lstm: []
  value: [64]
  advantage: [64]
  advantage_extra_key: allowed
  action_mask: true
  previous_action: true
  layer_norm: true
  input_noise: {objects: 0.1}
  input_dropout: {objects: 0.1, view: 0.1, crop: 0.5}
pqn:
  learning_rate: 3.0e-4
  learning_rate_decay: true
  n_steps: 32
  n_epochs: 2
  n_minibatches: 4
  gamma: 0.95
  q_lambda: 0.65
  reward_scale: 0.1
  loss: mse
  max_grad_norm: 10.0
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.02
  exploration_steps: 1000000
train:
  total_steps: 6000000  # about what 20 minutes give on one core: the learning rate decays over them
  time_limit_minutes: 20
  n_envs: 256
  observation: index
  threads: 1
  validation_tasks: 1000
  validate_every: 250000
  checkpoint_every: 250000
