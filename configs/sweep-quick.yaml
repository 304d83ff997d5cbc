# `avos sweep --config configs/quick.yaml --space configs/sweep-quick.yaml ...`: the DRQN settings that matter most.
# Each key is a dotted config key (as in --set) with {low, high} (log: true for log-uniform, type: int for integers)
# or {choices: [...]}. Every range holds configs/quick.yaml's own value, which trial 0 trains as given.

# Adam step (the paper's 1e-5 is for 2M steps; a 30-minute CPU run needs larger ones; the config's is 5e-4).
drqn.learning_rate: {low: 1.0e-4, high: 2.0e-3, log: true}
# Discount: 1.0 (the paper's) makes a young agent declare at once; the config's is 0.95.
drqn.gamma: {low: 0.9, high: 0.99}
# n-step returns: longer ones carry the ±50 declaration reward back faster, with more variance.
drqn.n_steps: {low: 1, high: 5, type: int}
# Share of successful episodes in each batch (the paper's 0.5): successes are rare in replay.
drqn.success_fraction: {low: 0.5, high: 0.9}
# ε schedule: where it starts and over how many steps it anneals.
drqn.exploration_initial_eps: {low: 0.05, high: 0.5}
drqn.exploration_steps: {low: 20000, high: 150000, type: int, log: true}
# Crop dropout: how much the agent may lean on the target crop's embedding (unlike any seen for a test object).
net.input_dropout.crop: {low: 0.1, high: 0.7}
# Network width: the LSTM's hidden size (the config's 128).
net.lstm_hidden: {choices: [64, 128, 256]}
