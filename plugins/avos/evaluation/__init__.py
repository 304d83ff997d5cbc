"""Evaluation: task lists, protocol runners and metrics (docs/guides/task.md, "Baselines and evaluations").

- :mod:`~avos.evaluation.tasks`: the 3-column task CSV, :func:`make_tasks` and the test lists of ``avos make-tasks``;
- :mod:`~avos.evaluation.runner`: episodes of any method over a task list, in worker processes;
- :mod:`~avos.evaluation.search`: the search protocol (Tables I, II), :func:`evaluate_search`;
- :mod:`~avos.evaluation.subtasks`: exploration, approaching, termination, :func:`evaluate_subtask`;
- :mod:`~avos.evaluation.metrics`: success rate, mean successful length, SPL, intervals;
- :mod:`~avos.evaluation.names`: methods' display names ("Ours", "Random nav.") and the paper's row order;
- :mod:`~avos.evaluation.agent`: the trained DRQN as method ``ours:RUN``.
"""

from avos.evaluation.search import evaluate_search
from avos.evaluation.subtasks import evaluate_subtask
from avos.evaluation.tasks import make_tasks, read_tasks, write_tasks

__all__ = ["evaluate_search", "evaluate_subtask", "make_tasks", "read_tasks", "write_tasks"]
