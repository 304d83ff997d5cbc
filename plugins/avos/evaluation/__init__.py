"""Evaluation: task lists, protocol runners and metrics (SPEC §5)."""

from avos.evaluation.tasks import make_tasks, read_tasks, write_tasks

__all__ = ["make_tasks", "read_tasks", "write_tasks"]
