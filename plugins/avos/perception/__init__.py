"""Perception y = g(x, o) (docs/guides/task.md, "What the agent observes"): proposals, instance classifier, CNN
embeddings, feature store."""
