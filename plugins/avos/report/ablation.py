"""The ablation table: agent runs (configs) of one proposal type side by side, each over all its seeds.

Where two or more runs were evaluated with their seeds (``ours:RUN/seed_*``) on the same proposal type, each run
gets a row: the settings in which its ``config.yaml`` differs from the other runs', its validation success (the
mean over seeds that ``avos choose`` ranks by, and each seed's), and for every cell of Tables I, III and IV (Table
II splits Table I by difficulty) the mean over seeds with its 95% interval (Student-t over seeds,
:func:`~avos.report.intervals.seeds_interval`). Validation comes from the validation scans only (held out, or the
training scans of a store without them); the test columns show what a choice made there gives.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import yaml

from avos import AvosError
from avos.policy import parse_method
from avos.report.inputs import proposal_label
from avos.report.seeds import SeedCell, cell_sources
from avos.report.tables import Cell, Table, bold_columns, fmt_rate
from avos.selection import run_validation

TABLES = ("Table I", "Table III", "Table IV")  # the cells an ablation compares


def flat_settings(tree: dict, prefix: str = "") -> dict[str, object]:
    """A nested config as ``{"net.auxiliary": True, ...}``."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flat_settings(value, f"{name}."))
        else:
            out[name] = value
    return out


def _settings(run: Path) -> dict[str, object] | None:
    path = run / "config.yaml"
    return flat_settings(yaml.safe_load(path.read_text()) or {}) if path.is_file() else None


def differing_settings(runs: Sequence[Path]) -> dict[Path, str]:
    """Each run's values of the settings that are not the same in every run's ``config.yaml`` ("–" when none
    differ; "config.yaml not found" for a run folder without one)."""
    settings = {run: _settings(run) for run in runs}
    known = [s for s in settings.values() if s is not None]
    keys = sorted({k for s in known for k in s if any(k not in o or o[k] != s[k] for o in known)})
    texts = {}
    for run, s in settings.items():
        if s is None:
            texts[run] = "config.yaml not found"
        else:  # JSON spells values as the YAML reads them: true, null, 0.0003, [64]
            texts[run] = ", ".join(f"{k}={json.dumps(s.get(k))}" for k in keys) or "–"
    return texts


def _validation(run: Path) -> Cell:
    try:
        v = run_validation(run)
    except (AvosError, OSError):
        return Cell("–")
    seeds = " / ".join(fmt_rate(v.seeds[k]) for k in sorted(v.seeds))
    return Cell(f"{fmt_rate(v.mean)} ({seeds})", v.mean)


def ablation_tables(cells: Sequence[SeedCell]) -> list[Table]:
    """One table per proposal type with the seeds of two or more agent runs (see the module's docstring)."""
    cells = [c for c in cells if c.table in TABLES]
    tables = []
    for proposals in dict.fromkeys(c.contest.results.proposals for c in cells):
        mine = [c for c in cells if c.contest.results.proposals == proposals]
        by_run: dict[Path, dict[str, SeedCell]] = {}
        for c in mine:
            by_run.setdefault(parse_method(c.agent).run, {})[c.name] = c
        if len(by_run) < 2:
            continue
        names = list(dict.fromkeys(c.name for c in mine))
        settings = differing_settings(list(by_run))
        rows = []
        for run, found in by_run.items():
            tests = [Cell(found[n].mean_text(), found[n].mean) if n in found else Cell("–") for n in names]
            rows.append([Cell(str(run)), Cell(settings[run]), _validation(run), *tests])
        tables.append(Table(
            key=f"ablation-{proposals}",
            title=f"Ablation, {proposal_label(proposals)}: each run over its seeds. Validation: the "
                  "mean over seeds, then each seed; test cells: the mean over seeds with its 95% interval "
                  "(Student-t over seeds, seeds and tasks both treated as samples).",
            columns=["Run", "Settings that differ", "Validation success", *names],
            rows=bold_columns(rows, start=2),
            lead=2,
            sources=cell_sources(mine),
            name="Ablation",
        ))  # fmt: skip
    return tables
