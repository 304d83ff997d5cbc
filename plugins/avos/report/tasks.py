"""Per-task successes of a table cell's methods, from the episodes of the evaluations behind it (read once, with
the inputs: :attr:`avos.report.inputs.EvalOutput.rows`)."""

from __future__ import annotations

from avos.report.inputs import EvalOutput, task_key
from avos.report.tables import Contest


def succeeded(row: dict, protocol: str, budget: int) -> bool:
    """Whether an episode counts as a success in ``protocol`` (exploration: the target came into view within
    ``budget`` actions; otherwise its ``success`` column)."""
    if protocol == "exploration":
        return 0 <= row["first_in_view"] <= budget
    return row["success"]


def source_of(contest: Contest, method: str) -> EvalOutput | None:
    """The evaluation of the contest's cell that holds ``method`` (None: none does)."""
    return next((o for o in contest.results.sources if method in o.methods), None)


def task_outcomes(contest: Contest, method: str) -> dict[tuple, list[bool]] | None:
    """Task → the successes of its episodes (one, or a random method's repeats) for ``method`` in the contest's
    cell; None when its evaluation has no CSV naming the tasks."""
    source = source_of(contest, method)
    if source is None or source.rows is None:
        return None
    rows = [r for r in source.rows if r.get("method") == method]
    if not rows or "task" not in rows[0]:
        return None
    outcomes: dict[tuple, list[bool]] = {}
    for r in rows:
        if all(r.get(k) == v for k, v in contest.where.items()) and all(r[k] < v for k, v in contest.below.items()):
            outcomes.setdefault(task_key(r), []).append(succeeded(r, contest.results.protocol, source.summary.budget))
    return outcomes


def per_task(contest: Contest, method: str) -> dict[tuple, float] | None:
    """Task → the share of its episodes that succeed, for ``method`` in the contest's cell (see
    :func:`task_outcomes`)."""
    outcomes = task_outcomes(contest, method)
    return None if outcomes is None else {k: sum(v) / len(v) for k, v in outcomes.items()}
