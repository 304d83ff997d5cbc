# configs/pqn.yaml with the settings of the best trial of `avos sweep --config configs/pqn.yaml
# --space configs/sweep-pqn.yaml` on the small world's GT store (12 trials, chosen on validation tasks of the
# training scans: .996 against pqn.yaml's .800). Only what the sweep changed is here; the rest is pqn.yaml's.
# A wider LSTM, 3 epochs over shorter rollouts: an env step costs about twice as much as with pqn.yaml.
extends: pqn.yaml
net:
  lstm_hidden: 256
  input_dropout: {crop: 0.4}
pqn:
  learning_rate: 2.9e-4
  gamma: 0.943
  q_lambda: 0.52
  n_steps: 16
  n_epochs: 3
  exploration_steps: 675000
  exploration_final_eps: 0.079
