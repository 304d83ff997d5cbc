"""Tables I–IV of the paper (and the numbers of Fig. 5) from evaluation summaries, as Markdown and HTML.

Rates are printed as in the paper (``.609``) with ``± h``, half the width of the 95% Wilson interval over tasks
(:mod:`avos.evaluation.metrics`); mean lengths with one decimal and their 95% interval itself (``21.2 (18.0–24.4)``:
Student-t over tasks, clipped at one action, so it can be lopsided and never reaches below the shortest possible
episode). The best success rate of
each column (of each scenario block in Table I; of each row in Table IV, whose columns are the methods) is bold, ties
included. Each such group of rates is also kept as a :class:`Contest`, from which :mod:`avos.report.verdict`
writes the report's opening lines.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass, field

from avos.evaluation.metrics import ConfidenceCurve, Rate, SearchStats
from avos.evaluation.names import method_label, method_order
from avos.evaluation.subtasks import APPROACH_BELOW
from avos.policy import parse_method
from avos.report.inputs import (
    EvalOutput,
    Results,
    difficulty_label,
    difficulty_order,
    proposal_label,
    results_of,
    scenario_label,
    scenario_order,
)


@dataclass(frozen=True)
class Cell:
    """One table cell; ``value`` is the number that decides which cell is best (None: not a success rate)."""

    text: str
    value: float | None = None
    bold: bool = False


@dataclass(frozen=True)
class Contest:
    """The success rates a table compares in one cell group (those of which the best is bold), for the verdict.

    ``label`` names the group as the table does; ``where`` selects its episodes in the CSVs (column → value,
    e.g. ``{"scenario": "test_arrangement"}``) and ``below`` further (column → the bound its value stays under,
    e.g. ``{"conf_0": 0.5}``); ``rates`` maps each method id to its (rate, interval), in the table's row order.
    """

    label: str
    results: Results
    where: dict[str, str]
    rates: dict[str, tuple[float, list]]
    below: dict[str, float] = field(default_factory=dict)


@dataclass
class Table:
    """A table with an optional top header row of groups spanning the data columns.

    ``lead`` label columns come first; ``groups`` are (label, span) over the remaining columns; ``sources`` are
    the evaluations whose CSVs hold the numbers; ``contests`` the success rates it compares (for the verdict);
    ``name`` its short name ("Table I").
    """

    key: str
    title: str
    columns: list[str]
    rows: list[list[Cell]]
    lead: int = 1
    groups: list[tuple[str, int]] = field(default_factory=list)
    sources: list[EvalOutput] = field(default_factory=list)
    contests: list[Contest] = field(default_factory=list)
    name: str = ""


# -- numbers -------------------------------------------------------------------------------------------
def fmt_rate(x: float | None) -> str:
    """A rate as in the paper: ``.609``; ``–`` when undefined."""
    if x is None:
        return "–"
    text = f"{x:.3f}"
    return text[1:] if text.startswith("0") else text


def _half(ci) -> float | None:
    lo, hi = ci if ci else (None, None)
    if lo is None or hi is None or lo != lo or hi != hi:  # None or NaN
        return None
    return (hi - lo) / 2


def rate_cell(rate: Rate) -> Cell:
    """A success rate with ``± half-interval``."""
    x, half = rate.success_rate, _half(rate.success_rate_ci)
    text = fmt_rate(x) if half is None or x is None else f"{fmt_rate(x)} ± {fmt_rate(half)}"
    return Cell(text, None if x is None else round(x, 3))


def length_cell(x: float | None, ci) -> Cell:
    """A mean length with one decimal and its interval ``(lo–hi)`` (none for fewer than two episodes)."""
    if x is None:
        return Cell("–")
    return Cell(f"{x:.1f}" if _half(ci) is None else f"{x:.1f} ({ci[0]:.1f}–{ci[1]:.1f})")


def bold_best(cells: Sequence[Cell]) -> list[Cell]:
    """``cells`` with the highest ``value`` bold (all of them when tied)."""
    values = [c.value for c in cells if c.value is not None]
    best = max(values) if values else None
    return [Cell(c.text, c.value, c.value is not None and c.value == best) for c in cells]


def bold_columns(rows: list[list[Cell]], start: int = 0) -> list[list[Cell]]:
    """Bold the best rate in every column of ``rows`` (from column ``start``)."""
    if not rows:
        return rows
    columns = [bold_best([row[j] for row in rows]) for j in range(start, len(rows[0]))]
    return [row[:start] + [col[i] for col in columns] for i, row in enumerate(rows)]


def _methods(results: Sequence[Results]) -> list[str]:
    return method_order([m for r in results for m in r.methods])


def _rows(results: Sequence[Results]) -> list[tuple[str, dict[str, str]]]:
    """The method rows of a table: (label, proposal type → method name), in the paper's order.

    The agent is one row "Ours" when each proposal type has at most one run (one agent is trained per proposal
    type), else one row per run.
    """
    names = _methods(results)
    ours = [m for m in names if parse_method(m).is_agent]
    rows = []
    if all(sum(m in ours for m in r.methods) <= 1 for r in results):
        picks = {r.proposals: m for r in results for m in r.methods if m in ours}
        rows += [("Ours", picks)] if picks else []
    else:
        rows += [(method_label(m, ours), {r.proposals: m for r in results if m in r.methods}) for m in ours]
    for m in names:
        if not parse_method(m).is_agent:
            rows.append((method_label(m, names), {r.proposals: m for r in results if m in r.methods}))
    return rows


def _result(r: Results, picks: dict[str, str]) -> dict | None:
    """The result of a row's method in ``r`` (None when the method did not run there)."""
    return r.methods.get(picks.get(r.proposals, ""))


def contest(label: str, r: Results, rows, where: dict[str, str], rate_of) -> Contest:
    """The contest of ``r`` among the table's ``rows`` (:func:`_rows`) in one cell group; ``rate_of`` takes a
    method's result to its ``{"success_rate", ...}`` group, or None."""
    rates = {}
    for _, picks in rows:
        group = rate_of(_result(r, picks))
        rate = Rate.from_json(group) if group is not None else None
        if rate is not None and rate.success_rate is not None:
            rates[picks[r.proposals]] = (rate.success_rate, rate.success_rate_ci)
    return Contest(label, r, where, rates)


def _sources(results: Sequence[Results]) -> list[EvalOutput]:
    return [o for r in results for o in r.sources]


def _dig(result: dict | None, *keys: str) -> dict | None:
    """``result["by"][k1]["by"][k2]...``, ``"all"`` taking the group's own summary; None where missing."""
    for key in keys:
        if result is None:
            return None
        result = result.get("all") if key == "all" else result.get("by", {}).get(key)
    return result


def _scenarios(search: Sequence[Results]) -> list[str]:
    return scenario_order(s for r in search for m in r.methods.values() for s in m.get("by", {}))


# -- Table I and II: search ----------------------------------------------------------------------------
def search_cells(result: dict | None) -> list[Cell]:
    """Success rate and mean length of successful episodes of one search group (``{"success_rate", ...}``)."""
    if result is None:
        return [Cell("–"), Cell("–")]
    return [
        rate_cell(stats := SearchStats.from_json(result)),
        length_cell(stats.mean_success_length, stats.mean_success_length_ci),
    ]


def table_one(outputs: Sequence[EvalOutput]) -> Table | None:
    """Table I: search success and successful length per scenario and method, one column pair per proposal type."""
    search = results_of(outputs, "search")
    if not search:
        return None
    rows, contests = [], []
    for scenario in _scenarios(search):
        block = []
        for r in search:
            label = f"{scenario_label(scenario)} · {proposal_label(r.proposals)}"
            where = {"scenario": scenario}
            contests.append(contest(label, r, _rows(search), where, lambda m, s=scenario: _dig(m, s, "all")))
        for label, picks in _rows(search):
            cells = [Cell(scenario_label(scenario) if not block else ""), Cell(label)]
            for r in search:
                cells += search_cells(_dig(_result(r, picks), scenario, "all"))
            block.append(cells)
        rows += bold_columns(block, start=2)
    return Table(
        key="table1",
        title="Table I. Object search success rate and length of successful episodes. Best success in bold.",
        columns=["Scenario", "Method"] + ["Success rate", "Length of successful episodes"] * len(search),
        rows=rows,
        lead=2,
        groups=[(proposal_label(r.proposals), 2) for r in search],
        sources=_sources(search),
        contests=contests,
        name="Table I",
    )


def table_two(outputs: Sequence[EvalOutput]) -> list[Table]:
    """Table II: search success (SR) and length per difficulty, column pairs per proposal type and difficulty;
    for the new object arrangement (as in the paper) and any other scenario of several difficulties."""
    search = results_of(outputs, "search")
    tables = []
    for scenario in _scenarios(search):
        columns = []  # (results, difficulty)
        for r in search:
            found = [d for m in r.methods.values() for d in (_dig(m, scenario) or {}).get("by", {})]
            columns += [(r, d) for d in difficulty_order(found)]
        # the paper's table is the new arrangement's; another scenario's only adds to Table I when it has
        # several difficulties
        if not columns or (scenario != "test_arrangement" and len({d for _, d in columns}) < 2):
            continue
        rows = []
        contests = [
            contest(f"{proposal_label(r.proposals)} · {difficulty_label(d)}", r, _rows(search),
                    {"scenario": scenario, "difficulty": d}, lambda m, d=d, s=scenario: _dig(m, s, d, "all"))
            for r, d in columns
        ]  # fmt: skip
        for label, picks in _rows(search):
            cells = [Cell(label)]
            for r, d in columns:
                cells += search_cells(_dig(_result(r, picks), scenario, d, "all"))
            rows.append(cells)
        tables.append(
            Table(
                key=f"table2_{scenario}",
                title="Table II. Search success rate (SR) and length of successful episodes "
                f"({scenario_label(scenario).lower()} scenario). Best success rates in bold.",
                columns=["Method"] + ["SR", "Length"] * len(columns),
                rows=bold_columns(rows, start=1),
                groups=[(f"{proposal_label(r.proposals)} · {difficulty_label(d)}", 2) for r, d in columns],
                sources=_sources(search),
                contests=contests,
                name=f"Table II ({scenario_label(scenario).lower()})",
            )
        )
    return tables


# -- Table III: exploration ----------------------------------------------------------------------------
def table_three(outputs: Sequence[EvalOutput]) -> Table | None:
    """Table III: exploration success within the budget per difficulty (and over all), per proposal type."""
    explore = results_of(outputs, "exploration")
    if not explore:
        return None
    columns, groups = [], []  # (results, group); (label, span)
    for r in explore:
        found = difficulty_order(g for m in r.methods.values() for g in m if g != "all")
        found += ["all"] if len(found) != 1 else []  # over all difficulties, when there are several
        columns += [(r, d) for d in found]
        groups.append((proposal_label(r.proposals), len(found)))
    rows = []
    contests = [
        contest(f"{proposal_label(r.proposals)} · {'All' if g == 'all' else difficulty_label(g)}", r, _rows(explore),
                {} if g == "all" else {"difficulty": g}, lambda m, g=g: (m or {}).get(g))
        for r, g in columns
    ]  # fmt: skip
    for label, picks in _rows(explore):
        cells = [Cell(label)]
        for r, group in columns:
            g = (_result(r, picks) or {}).get(group)
            cells.append(rate_cell(Rate.from_json(g)) if g else Cell("–"))
        rows.append(cells)
    budgets = sorted({b for r in explore for b in r.budgets}, key=str)
    return Table(
        key="table3",
        title=f"Table III. Exploration success rate within {', '.join(map(str, budgets))} actions w.r.t. difficulty.",
        columns=["Method"] + ["All" if g == "all" else difficulty_label(g) for _, g in columns],
        rows=bold_columns(rows, start=1),
        groups=groups,
        sources=_sources(explore),
        contests=contests,
        name="Table III",
    )


# -- Table IV: termination -----------------------------------------------------------------------------
def table_four(outputs: Sequence[EvalOutput]) -> Table | None:
    """Table IV: active termination success, one row per proposal type, one column per method (best bold per
    row)."""
    term = results_of(outputs, "termination")
    if not term:
        return None
    methods = _rows(term)
    rows = []
    for r in term:
        cells = []
        for _, picks in methods:
            result = _result(r, picks)
            cells.append(rate_cell(Rate.from_json(result["all"])) if result else Cell("–"))
        rows.append([Cell(proposal_label(r.proposals))] + bold_best(cells))
    return Table(
        key="table4",
        title="Table IV. Success rate in active termination. Best in bold.",
        columns=["Object proposals"] + [label for label, _ in methods],
        rows=rows,
        sources=_sources(term),
        contests=[contest(proposal_label(r.proposals), r, methods, {}, lambda m: (m or {}).get("all")) for r in term],
        name="Table IV",
    )


# -- Fig. 5 in numbers ---------------------------------------------------------------------------------
def approaching_table(outputs: Sequence[EvalOutput]) -> Table | None:
    """The numbers of Fig. 5: per method (the agent's successful and unsuccessful cases apart), the tasks
    starting below 0.5 confidence, their share and the mean confidence at the start and after the last action.

    Its contests hold the agents' shares of successful tasks, one per proposal type, so that the seeds table shows
    them over seeds; they compare no baseline (the paper compares the approaching baselines by their curves).
    """
    approach = results_of(outputs, "approaching")
    if not approach:
        return None
    rows, contests = [], []
    for r in approach:
        shares = {}  # agent → (its share of successful tasks, no interval)
        suffix = f" ({proposal_label(r.proposals)})" if len(approach) > 1 else ""
        for label, picks in _rows(approach):
            method = picks.get(r.proposals)
            if method is None:
                continue
            result = r.methods[method]
            agent = parse_method(method).is_agent
            parts = ("all", "successful", "unsuccessful") if agent else ("all",)
            if agent and result.get("share_successful") is not None:
                shares[method] = (result["share_successful"], [None, None])
            for part in parts:
                p = ConfidenceCurve.from_json(result[part])
                curve = p.mean_confidence or [None]
                share = result.get("share_successful")
                if share is not None and part == "unsuccessful":
                    share = 1 - share
                rows.append(
                    [
                        Cell(label + suffix if part == "all" else ""),
                        Cell(part),
                        Cell(str(p.episodes)),
                        Cell("" if part == "all" else fmt_rate(share)),
                        Cell(fmt_rate(curve[0])),
                        Cell(fmt_rate(curve[-1])),
                    ]
                )
        label = f"{proposal_label(r.proposals)} · share successful"
        contests.append(Contest(label, r, {}, shares, below={"conf_0": APPROACH_BELOW}))
    return Table(
        key="fig5_numbers",
        title="Fig. 5 in numbers: the tasks whose initial target confidence is below 0.5.",
        columns=["Method", "Cases", "Tasks", "Share", "Confidence at start", "after the last action"],
        rows=rows,
        lead=2,
        sources=_sources(approach),
        contests=contests,
        name="Fig. 5",
    )


def all_tables(outputs: Sequence[EvalOutput]) -> list[Table]:
    """Every table the outputs can fill, in the paper's order."""
    tables = [table_one(outputs), *table_two(outputs), table_three(outputs), approaching_table(outputs)]
    return [t for t in [*tables, table_four(outputs)] if t is not None]


# -- rendering -----------------------------------------------------------------------------------------
def _header(table: Table) -> list[str]:
    """One header line for Markdown: group and column names joined."""
    names = list(table.columns[: table.lead])
    j = table.lead
    for label, span in table.groups:
        names += [f"{label} · {c}" for c in table.columns[j : j + span]]
        j += span
    return names + table.columns[j:]


def to_markdown(table: Table, links: dict) -> str:
    """The table as GitHub Markdown, its title above and links to its CSVs below (``links``: folder → href; none
    for a table without sources)."""

    def cell(c: Cell) -> str:
        text = c.text.replace("|", "\\|")
        return f"**{text}**" if c.bold else text

    header = _header(table)
    lines = [f"**{table.title}**", "", "| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join([":--"] * table.lead + ["--:"] * (len(header) - table.lead)) + "|")
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in table.rows]
    lines += ["", "Data: " + _links(table, links, markdown=True)] if table.sources else []
    return "\n".join(lines) + "\n"


def to_html(table: Table, links: dict) -> str:
    """The table as an HTML ``<table>`` with a caption, grouped headers and links to its CSVs."""
    e = html.escape
    out = [f'<table id="{e(table.key)}">', f"<caption>{e(table.title)}</caption>", "<thead>"]
    if table.groups:
        out.append("<tr>" + "".join(f'<th rowspan="2">{e(c)}</th>' for c in table.columns[: table.lead]))
        out[-1] += "".join(f'<th colspan="{span}">{e(label)}</th>' for label, span in table.groups) + "</tr>"
        out.append("<tr>" + "".join(f"<th>{e(c)}</th>" for c in table.columns[table.lead :]) + "</tr>")
    else:
        out.append("<tr>" + "".join(f"<th>{e(c)}</th>" for c in table.columns) + "</tr>")
    out.append("</thead><tbody>")
    for row in table.rows:
        tds = []
        for j, c in enumerate(row):
            text = f"<b>{e(c.text)}</b>" if c.bold else e(c.text)
            tds.append(f'<td class="{"label" if j < table.lead else "num"}">{text}</td>')
        out.append("<tr>" + "".join(tds) + "</tr>")
    out.append("</tbody></table>")
    if table.sources:
        out.append(f'<p class="data">Data: {_links(table, links, markdown=False)}</p>')
    return "\n".join(out) + "\n"


def _links(table: Table, links: dict, markdown: bool) -> str:
    parts = []
    for o in table.sources:
        name = f"{o.protocol}, {proposal_label(o.proposals)} ({o.folder.name})"
        href = links.get(o.folder)
        if href is None:
            parts.append(f"{name} (episodes.csv missing in {o.folder})" if markdown else html.escape(
                f"{name} (episodes.csv missing in {o.folder})"))  # fmt: skip
        elif markdown:
            parts.append(f"[{name}]({href})")
        else:
            parts.append(f'<a href="{html.escape(href)}">{html.escape(name)}</a>')
    return ", ".join(parts) or "none"
