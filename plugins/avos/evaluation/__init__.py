"""Evaluation: task lists, protocol runners and metrics (SPEC §5)."""

from avos.evaluation.tasks import read_tasks, write_tasks

__all__ = ["read_tasks", "write_tasks"]
