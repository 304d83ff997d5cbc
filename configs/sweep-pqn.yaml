# `avos sweep --config configs/pqn.yaml --space configs/sweep-pqn.yaml ...`: the PQN settings that matter most.
# Each key is a dotted config key (as in --set) with {low, high} (log: true for log-uniform, type: int for integers)
# or {choices: [...]}. Every range holds configs/pqn.yaml's own value, which trial 0 trains as given.
# Size a trial with --minutes and --set train.total_steps=N: the learning rate decays and ε anneals over steps.

# Adam step: PQN without a target network is stable only with small enough steps; 3e-4 is the config's.
pqn.learning_rate: {low: 1.0e-4, high: 1.0e-3, log: true}
# Discount: with a -2 step cost a low discount makes long searches cheap; 1.0 makes a young agent declare at once.
pqn.gamma: {low: 0.9, high: 0.99}
# Q(λ): 0 is one-step Q-learning, 1 Monte Carlo returns over the 32-step rollout.
pqn.q_lambda: {low: 0.3, high: 0.95}
# Rollout length (the n of PQN's n-step rollouts that λ-returns are computed over).
pqn.n_steps: {choices: [16, 32, 64]}
# Epochs over each rollout: more learns more from each step, at the cost of time per update.
pqn.n_epochs: {low: 1, high: 4, type: int}
# ε schedule: steps to anneal from 1.0, and where it ends.
pqn.exploration_steps: {low: 200000, high: 1500000, type: int, log: true}
pqn.exploration_final_eps: {low: 0.005, high: 0.1, log: true}
# Crop dropout: how much the agent may lean on the target crop's embedding (unlike any seen for a test object).
net.input_dropout.crop: {low: 0.1, high: 0.7}
# Network width: the LSTM's hidden size (the config's 128).
net.lstm_hidden: {choices: [64, 128, 256]}
