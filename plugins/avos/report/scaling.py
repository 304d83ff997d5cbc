"""Success against the number of training scans (``avos scaling``): one figure and its tables from the evaluations
of agents trained on worlds of several sizes.

The inputs are output folders of ``avos eval`` (search) and ``avos eval-subtasks --kind termination``, or folders
above them; other protocols' evaluations among them are passed over. Nothing about them is typed by hand:

- an evaluation's **size** is the number of training scans of the store it ran on (``store.json``'s
  ``splits.train``);
- the **scans** of an episode are its episodes.csv ``scenario``, the store's split of its scan: the training scans
  (``train``), a test scenario (``test_arrangement``, ``test_apartment``; Table IV pools them) or, for any other
  split, the validation scans.

So one method may be evaluated on the training, validation and test tasks in one folder or in several. At each
size, proposal type and protocol, the agent (``ours:RUN``, its kept seed, and ``ours:RUN/seed_K``) is the mean over
its evaluated seeds with a 95% interval over seeds, and each seed's success (the kept seed
alone where no seed was evaluated); a baseline is its success rate with its Wilson interval. The figure draws the
agent on the test, validation and training scans (the generalisation gap is the distance between them) and the
reference baselines (:data:`REFERENCES`) on the test scans; the tables give every number, and how the search
episodes end (found, declared wrongly, out of actions) at each size.

Inputs that do not fit together are refused in one line: an evaluation without its episodes.csv or whose store is
gone, two stores at one size and proposal type, one method's episodes on the same scans in two folders, two agent
runs at one size and proposal type, or test tasks that differ between sizes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.drawing.plots import SizeCurve, plot_scaling
from avos.evaluation.metrics import Rate
from avos.evaluation.names import method_label, method_order
from avos.fileio import write_text_atomic
from avos.policy import parse_method
from avos.report.build import Block, render_html, render_markdown
from avos.report.inputs import PROPOSAL_LABELS, EvalOutput, collect_outputs, proposal_label, task_key
from avos.report.intervals import seeds_interval
from avos.report.outcomes import outcome_cells
from avos.report.tables import Cell, Table, fmt_rate, rate_cell

# the scans each protocol's success is shown on, in the tables' order; the test ones are the figure's panels
PARTS = {
    "search": ("train", "validation", "test_arrangement", "test_apartment"),
    "termination": ("train", "validation", "test"),
}
PART_LABELS = {
    "train": "Training scans",
    "validation": "Validation scans",
    "test_arrangement": "New arrangement",
    "test_apartment": "New apartment",
    "test": "Test scans",
}
REFERENCES = ("bayesian", "random-threshold", "certainty-threshold")  # the baselines the figure draws
KEPT, SEEDS = "kept seed", "seeds"  # the agent's rows (any other row is a baseline's method id)

INTRO = (
    "Success against the number of training scans. Each size's evaluations ran on a store of that many training "
    "scans; an episode's scans (training, validation, test) are its scan's split in that store. Ours: the mean over "
    "the evaluated seeds with its 95% interval over seeds, each seed, and the kept seed; a "
    "baseline: its success rate ± half its 95% Wilson interval."
)
CAPTION = (
    "Test success (solid), validation success (dashed) and training-scan success (dotted) of ours against the "
    "number of training scans, with the reference baselines on the test scans."
)


def scans_part(split: str, protocol: str) -> str:
    """The part of the curve that an episode on a scan of ``split`` feeds: ``train``, its test scenario (search) or
    ``test`` (termination: Table IV pools them), else ``validation`` (any other split holds held-out scans)."""
    if split == "train":
        return "train"
    if split.startswith("test"):
        return split if protocol == "search" else "test"
    return "validation"


def row_of(method: str) -> str:
    """The table row of method id ``method``: :data:`KEPT` or :data:`SEEDS` for the agent, else the id itself."""
    spec = parse_method(method)
    return (KEPT if spec.seed is None else SEEDS) if spec.is_agent else method


@dataclass(frozen=True)
class Episodes:
    """One method's episodes (episodes.csv rows) on one part of one size's scans, all from one evaluation."""

    source: EvalOutput
    rows: list[dict]

    @property
    def method(self) -> str:
        return self.rows[0]["method"]

    @property
    def rate(self) -> Rate:
        return Rate.of_episodes([r["success"] for r in self.rows], [task_key(r) for r in self.rows])

    def per_task(self) -> dict[tuple, float]:
        """Task → the share of its episodes (repeats) that succeed."""
        outcomes: dict[tuple, list[bool]] = {}
        for r in self.rows:
            outcomes.setdefault(task_key(r), []).append(r["success"])
        return {k: sum(v) / len(v) for k, v in outcomes.items()}


@dataclass(frozen=True)
class AgentPoint:
    """The agent at one size, proposal type, protocol and part: the kept seed's success (None: not evaluated),
    each evaluated seed's, their mean and its 95% interval over seeds (None when the seeds ran
    different tasks); with no seed evaluated, the mean is the kept seed's and there is no interval."""

    kept: float | None
    seeds: dict[int, float]
    mean: float
    interval: tuple[float, float] | None


Key = tuple[int, str, str, str, str]  # size, proposals, protocol, part, method


@dataclass(frozen=True)
class ScalingData:
    """The episodes of every (size, proposals, protocol, part, method) of the inputs, and each evaluation's size."""

    episodes: dict[Key, Episodes]
    sizes_of: dict[Path, int]
    outputs: list[EvalOutput]

    @property
    def sizes(self) -> list[int]:
        return sorted({k[0] for k in self.episodes})

    @property
    def proposals(self) -> list[str]:
        """The proposal types, in the paper's order (RPN first, GT last)."""
        order = list(PROPOSAL_LABELS)
        found = {k[1] for k in self.episodes}
        return sorted(found, key=lambda p: (order.index(p) if p in order else len(order), p))

    def has(self, proposals: str, protocol: str, part: str | None = None) -> bool:
        return any(k[1:3] == (proposals, protocol) and part in (None, k[3]) for k in self.episodes)

    def pick(self, size: int, proposals: str, protocol: str, part: str, row: str) -> list[Episodes]:
        """The episodes of one table row: the agent's kept seed (:data:`KEPT`), its evaluated seeds
        (:data:`SEEDS`) or a baseline (its method id)."""
        where = (size, proposals, protocol, part)
        return [e for key, e in self.episodes.items() if key[:4] == where and row_of(key[4]) == row]

    def baselines(self, size: int) -> list[str]:
        """The baselines evaluated at ``size``, in the paper's order."""
        return method_order([k[4] for k in self.episodes if k[0] == size and not parse_method(k[4]).is_agent])

    def agent(self, size: int, proposals: str, protocol: str, part: str) -> AgentPoint | None:
        """The agent's :class:`AgentPoint` (None: not evaluated there)."""
        kept = self.pick(size, proposals, protocol, part, KEPT)
        seeds = {parse_method(e.method).seed: e for e in self.pick(size, proposals, protocol, part, SEEDS)}
        if not kept and not seeds:
            return None
        kept_rate = kept[0].rate.success_rate if kept else None
        if not seeds:
            return AgentPoint(kept_rate, {}, kept_rate, None)
        by_seed = {k: seeds[k].rate.success_rate for k in sorted(seeds)}
        tasks = [seeds[k].per_task() for k in sorted(seeds)]
        interval = None
        if all(t.keys() == tasks[0].keys() for t in tasks):
            interval = seeds_interval(np.array([[t[key] for key in tasks[0]] for t in tasks]))
        return AgentPoint(kept_rate, by_seed, float(np.mean(list(by_seed.values()))), interval)


def training_scans(output: EvalOutput) -> int:
    """The number of training scans of the store that ``output`` ran on (its ``store.json``'s ``splits.train``)."""
    store = Path(output.summary.store)
    try:
        return len(json.loads((store / "store.json").read_text(encoding="utf-8"))["splits"]["train"])
    except (OSError, ValueError, KeyError, TypeError):
        raise AvosError(
            f"{output.folder / 'summary.json'}: its store {store} is not on disk, or its store.json has no "
            "splits.train; the training-set size is read from there, so give evaluations whose store is at hand."
        ) from None


def read_scaling(inputs: Sequence[Path]) -> ScalingData:
    """The search and termination episodes of the evaluations in ``inputs``, by size and scans.

    Raises
    ------
    AvosError
        For inputs that do not fit together (the module docstring says which).
    """
    outputs = [o for o in collect_outputs(inputs) if o.protocol in PARTS]
    if not outputs:
        raise AvosError(f"{', '.join(map(str, inputs))}: no search or termination evaluation; give the --out folders "
                        "of `avos eval` and `avos eval-subtasks --kind termination`.")  # fmt: skip
    episodes, sizes, stores = {}, {}, {}
    for o in outputs:
        if o.csv is None:
            raise AvosError(f"{o.folder}: no episodes.csv, which the curve is read from; rerun the evaluation.")
        size = sizes[o.folder] = training_scans(o)
        first = stores.setdefault((size, o.proposals), o)
        if Path(first.summary.store).resolve() != Path(o.summary.store).resolve():
            raise AvosError(
                f"{o.folder / 'summary.json'}: ran on store {o.summary.store}, {first.folder / 'summary.json'} on "
                f"{first.summary.store}, both of {size} training scans and {o.proposals} proposals; give one store's "
                "evaluations per size and proposal type."
            )
        grouped: dict[tuple[str, str], list[dict]] = {}
        for k, r in enumerate(o.rows, start=2):  # the header is line 1
            if not r.get("scenario"):
                raise AvosError(
                    f"{o.csv}, line {k}: scan {r.get('scan')!r} is in none of its store's splits, so it is no "
                    "training, validation or test scan; evaluate tasks of split scans."
                )
            grouped.setdefault((scans_part(r["scenario"], o.protocol), r["method"]), []).append(r)
        for (part, method), rows in grouped.items():
            key = (size, o.proposals, o.protocol, part, method)
            if key in episodes:
                raise AvosError(
                    f"{o.csv}: {method}'s {o.protocol} episodes on the {PART_LABELS[part].lower()} ({size} training "
                    f"scans, {o.proposals} proposals) are also in {episodes[key].source.csv}; give only one of them."
                )
            episodes[key] = Episodes(o, rows)
    data = ScalingData(episodes, sizes, outputs)
    _check_agents(data)
    _check_test_tasks(data)
    return data


def _check_agents(data: ScalingData) -> None:
    """One agent run per size and proposal type (its kept seed and seeds)."""
    runs: dict[tuple[int, str], dict] = {}
    for (size, proposals, *_, method), episodes in data.episodes.items():
        spec = parse_method(method)
        if spec.is_agent:
            runs.setdefault((size, proposals), {}).setdefault(spec.run, episodes.source)
    for (size, proposals), found in runs.items():
        if len(found) > 1:
            (a, first), (b, second) = list(found.items())[:2]
            raise AvosError(
                f"{second.csv}: agent run {b} and, in {first.csv}, run {a} both at {size} training scans with "
                f"{proposals} proposals; give one run per size and proposal type (its kept seed and its seeds)."
            )


def _check_test_tasks(data: ScalingData) -> None:
    """Every size and method of a test panel ran the same test tasks, so the sizes are compared on one list."""
    first: dict[tuple[str, str, str], tuple[Key, Episodes, set]] = {}
    for key, episodes in data.episodes.items():
        size, proposals, protocol, part, _ = key
        if part.startswith("test"):
            tasks = set(episodes.per_task())
            seen_key, seen, seen_tasks = first.setdefault((proposals, protocol, part), (key, episodes, tasks))
            if tasks != seen_tasks:
                raise AvosError(
                    f"{episodes.source.csv}: {key[4]}'s {protocol} tasks on the {PART_LABELS[part].lower()} ({size} "
                    f"training scans, {proposals} proposals) are not those of {seen_key[4]} in {seen.source.csv} "
                    f"({seen_key[0]} training scans); evaluate every size on the same test task list."
                )


def _agent_cells(point: AgentPoint | None) -> list[Cell]:
    """The agent's three rows in one column: the mean over seeds (its interval), the kept seed, each seed."""
    if point is None:
        return [Cell("–")] * 3
    mean = "–"
    if point.seeds:
        spread = "" if point.interval is None else f" ({fmt_rate(point.interval[0])}–{fmt_rate(point.interval[1])})"
        mean = fmt_rate(point.mean) + spread
    seeds = ", ".join(f"{k}: {fmt_rate(v)}" for k, v in point.seeds.items()) or "–"
    return [Cell(mean), Cell(fmt_rate(point.kept)), Cell(seeds)]


def _groups(data: ScalingData) -> list[tuple[str, str]]:
    """The (proposals, protocol) column groups of the curve's table."""
    return [(p, protocol) for p in data.proposals for protocol in PARTS if data.has(p, protocol)]


def _group_label(proposals: str, protocol: str) -> str:
    return f"{proposal_label(proposals)} · {'search' if protocol == 'search' else 'Table IV (termination)'}"


def curve_table(data: ScalingData) -> Table:
    """The figure's numbers: per size, the agent's rows and each baseline's, per proposal type and protocol on the
    training, validation and test scans."""
    groups = _groups(data)
    rows = []
    for size in data.sizes:
        agent = [[] for _ in range(3)]  # the mean over seeds, the kept seed, each seed
        for proposals, protocol in groups:
            for part in PARTS[protocol]:
                for row, cell in zip(agent, _agent_cells(data.agent(size, proposals, protocol, part)), strict=True):
                    row.append(cell)
        labels = ["Ours, mean over seeds (95% interval)", "Ours, kept seed", "Ours, each seed"]
        block = [[Cell(label), *cells] for label, cells in zip(labels, agent, strict=True)]
        for method in data.baselines(size):
            cells = []
            for proposals, protocol in groups:
                for part in PARTS[protocol]:
                    found = data.pick(size, proposals, protocol, part, method)
                    cells.append(rate_cell(found[0].rate) if found else Cell("–"))
            block.append([Cell(method_label(method)), *cells])
        rows += [[Cell(str(size) if k == 0 else ""), *row] for k, row in enumerate(block)]
    return Table(
        key="scaling",
        title="Success against the number of training scans, on the training, validation and test scans.",
        columns=["Size (training scans)", "Method"]
        + [PART_LABELS[part] for _, protocol in groups for part in PARTS[protocol]],
        rows=rows,
        lead=2,
        groups=[(_group_label(p, protocol), len(PARTS[protocol])) for p, protocol in groups],
        name="Scaling",
    )


def outcomes_by_size(data: ScalingData) -> Table | None:
    """How the search episodes end (found, declared wrongly, out of actions) per size, scans and method, one column
    group per proposal type (outcomes pooled over the agent's seeds on the "all seeds" row); None without search."""
    search = [p for p in data.proposals if data.has(p, "search")]
    if not search:
        return None
    rows = []
    for size in data.sizes:
        methods = [(KEPT, "Ours, kept seed"), (SEEDS, "Ours, all seeds")]
        methods += [(m, method_label(m)) for m in data.baselines(size)]
        block = []
        for part in PARTS["search"]:
            part_rows = []
            for row, label in methods:
                picks = [data.pick(size, p, "search", part, row) for p in search]
                if any(picks):
                    cells = [c for found in picks for c in outcome_cells([r for e in found for r in e.rows])]
                    part_rows.append([Cell(PART_LABELS[part] if not part_rows else ""), Cell(label), *cells])
            block += part_rows
        rows += [[Cell(str(size) if k == 0 else ""), *row] for k, row in enumerate(block)]
    return Table(
        key="scaling-outcomes",
        title="How the search episodes end at each size: the share that found the target, declared wrongly, or ran "
        "out of actions.",
        columns=["Size (training scans)", "Scans", "Method"]
        + ["Found", "Declared wrongly", "Out of actions"] * len(search),
        rows=rows,
        lead=3,
        groups=[(proposal_label(p), 3) for p in search],
        name="Scaling outcomes",
    )


def inputs_table(data: ScalingData) -> Table:
    """Each evaluation read: its size, protocol, proposal type, the scans its episodes lie on, folder and store."""
    rows = []
    for o in sorted(data.outputs, key=lambda o: data.sizes_of[o.folder]):
        parts = [part for part in PARTS[o.protocol] if any(e.source is o and k[3] == part
                                                           for k, e in data.episodes.items())]  # fmt: skip
        rows.append([Cell(str(data.sizes_of[o.folder])), Cell(o.protocol), Cell(proposal_label(o.proposals)),
                     Cell(", ".join(PART_LABELS[p].lower() for p in parts)), Cell(str(o.folder)),
                     Cell(o.summary.store)])  # fmt: skip
    return Table(
        key="scaling-inputs",
        title="Inputs.",
        columns=["Size (training scans)", "Protocol", "Proposals", "Scans", "Evaluation", "Store"],
        rows=rows,
        lead=6,
    )


def figure_panels(data: ScalingData) -> list[tuple[str, list[SizeCurve]]]:
    """One panel per proposal type and test part: the agent on the test, validation and training scans, and the
    reference baselines on the test scans."""
    panels = []
    for proposals in data.proposals:
        for protocol, parts in PARTS.items():
            for test in [p for p in parts if p.startswith("test") and data.has(proposals, protocol, p)]:
                curves = []
                for scans, part in (("test", test), ("validation", "validation"), ("train", "train")):
                    found = [(n, a) for n in data.sizes if (a := data.agent(n, proposals, protocol, part))]
                    if not found:
                        continue
                    sizes, points = zip(*found, strict=True)
                    ends = [p.interval or (math.nan, math.nan) for p in points]
                    curves.append(SizeCurve(
                        f"Ours, {'test scans' if scans == 'test' else PART_LABELS[part].lower()} (mean over seeds)",
                        sizes, [p.mean for p in points], scans, agent=True,
                        **(dict(low=[lo for lo, _ in ends], high=[hi for _, hi in ends],
                                seeds=[(n, v) for n, p in found for v in p.seeds.values()],
                                kept=[(n, p.kept) for n, p in found if p.kept is not None]) if scans == "test" else {}),
                    ))  # fmt: skip
                for method in REFERENCES:
                    found = [(n, e[0].rate.success_rate) for n in data.sizes
                             if (e := data.pick(n, proposals, protocol, test, method))]  # fmt: skip
                    if found:
                        sizes, rates = zip(*found, strict=True)
                        curves.append(SizeCurve(f"{method_label(method)}, test scans", sizes, rates))
                where = PART_LABELS[test] if protocol == "search" else "Table IV (termination)"
                panels.append((f"{proposal_label(proposals)} · {where}", curves))
    return panels


def build_scaling(inputs: Sequence[Path], out: Path) -> Path:
    """Write the curve of the evaluations in ``inputs`` to ``out``: ``scaling.png`` (the figure), ``scaling.md`` and
    ``scaling.html`` (the figure, its table, the search outcomes per size and the inputs); returns the HTML page.

    Raises
    ------
    AvosError
        For inputs that do not fit together (the module docstring says which), before anything is written.
    """
    data = read_scaling(inputs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "scaling.png"
    plot_scaling(figure_panels(data), figure)
    outcomes = outcomes_by_size(data)
    blocks = [Block("h1", "avos scaling"), Block("p", INTRO), Block("image", figure, CAPTION),
              Block("table", curve_table(data)), *([Block("table", outcomes)] if outcomes else []),
              Block("table", inputs_table(data))]  # fmt: skip
    write_text_atomic(out / "scaling.md", render_markdown(blocks, out, {}))
    page = out / "scaling.html"
    write_text_atomic(page, render_html(blocks, {}, "avos scaling"))
    return page
