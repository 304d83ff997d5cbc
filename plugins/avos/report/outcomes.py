"""How the search episodes end, per scenario and method: found the target, declared wrongly, or ran out of actions.

Read from the episodes CSVs behind the search tables (read once, with the inputs), so it works
on any evaluation, old ones included. Where the agent loses, it tells a wrong declaration from a search that did not
reach the target.
"""

from __future__ import annotations

from collections.abc import Sequence

from avos.report.inputs import EvalOutput, proposal_label, results_of, scenario_label
from avos.report.tables import Cell, Table, _rows, _scenarios, _sources, fmt_rate


def _by_method_and_scenario(sources: Sequence[EvalOutput]) -> dict[tuple[str, str], list[dict]]:
    """The episodes.csv rows of ``sources`` grouped by (method, scenario)."""
    grouped: dict[tuple[str, str], list[dict]] = {}
    for source in sources:
        for r in source.rows or []:
            grouped.setdefault((r.get("method", ""), r.get("scenario", "")), []).append(r)
    return grouped


def outcome_cells(rows: Sequence[dict]) -> list[Cell]:
    """The shares of search episodes that found the target (a correct declaration), declared on something else,
    or used up their actions without declaring."""
    if not rows:
        return [Cell("–")] * 3
    found = sum(r["success"] for r in rows)
    wrong = sum(r.get("declared", False) and not r["success"] for r in rows)
    return [Cell(fmt_rate(n / len(rows))) for n in (found, wrong, len(rows) - found - wrong)]


def outcomes_table(outputs: Sequence[EvalOutput]) -> Table | None:
    """The outcomes table (the three shares add up to 1 in each cell group); None without search CSVs."""
    search = [r for r in results_of(outputs, "search") if any(o.rows is not None for o in r.sources)]
    if not search:
        return None
    episodes = [_by_method_and_scenario(r.sources) for r in search]
    rows = []
    for scenario in _scenarios(search):
        for k, (label, picks) in enumerate(_rows(search)):
            cells = [Cell(scenario_label(scenario) if k == 0 else ""), Cell(label)]
            for r, grouped in zip(search, episodes, strict=True):
                cells += outcome_cells(grouped.get((picks.get(r.proposals, ""), scenario), []))
            rows.append(cells)
    return Table(
        key="outcomes",
        title="How the search episodes end: the share that found the target, declared wrongly, or ran out of actions.",
        columns=["Scenario", "Method"] + ["Found", "Declared wrongly", "Out of actions"] * len(search),
        rows=rows,
        lead=2,
        groups=[(proposal_label(r.proposals), 3) for r in search],
        sources=_sources(search),
        name="Search outcomes",
    )
