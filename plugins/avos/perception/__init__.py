"""Perception y = g(x, o) (SPEC §2): proposals, instance classifier, CNN embeddings, feature store."""
