"""`avos sweep-report`: a sweep's trials, parameter importances, optimisation history and validation curves.

Written into ``SWEEP/report/``: ``report.md`` and a self-contained ``report.html`` (the page of `avos report`),
``history.png`` (each trial's value and the best so far) and ``curves.png`` (every trial's validation curve).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import optuna
from optuna.importance import PedAnovaImportanceEvaluator
from optuna.trial import FrozenTrial, TrialState

from avos.drawing.plots import plot_sweep_curves, plot_sweep_history
from avos.fileio import write_text_atomic
from avos.report.build import Block, render_html, render_markdown
from avos.report.tables import Cell, Table
from avos.sweep import BEST_FILE, open_study, trial_dir
from avos.training import read_curve

#: Complete trials below which parameter importances are not computed (on fewer they say nothing).
MIN_IMPORTANCE_TRIALS = 4
STATES = {TrialState.COMPLETE: "complete", TrialState.PRUNED: "pruned", TrialState.FAIL: "failed (redone)",
          TrialState.RUNNING: "running", TrialState.WAITING: "queued"}  # fmt: skip


@dataclass(frozen=True)
class SweepReport:
    """What `avos sweep-report` wrote and shows: the trials table, the importances (or why there are none), the
    best trial and the page's paths."""

    trials: Table
    importances: Table | str
    best: FrozenTrial | None
    markdown: Path
    html: Path


def _curve(out: Path, trial: FrozenTrial) -> list[dict[str, str]]:
    """The validation curve of a trial's (only) seed, [] without one."""
    curves = sorted(trial_dir(out, trial.number).glob("seed_*/curve.csv"))
    return read_curve(curves[0]) if curves else []


def _setting(value) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def trials_table(study: optuna.Study, out: Path) -> Table:
    """One row per trial: state, value (validation success of the kept checkpoint), steps, minutes, settings."""
    keys = list(dict.fromkeys(k for t in study.trials for k in t.params))
    best = _best(study)
    rows = []
    for t in study.trials:
        curve = _curve(out, t)
        last = curve[-1] if curve else {}
        value = f"{t.value:.3f}" if t.value is not None else "–"
        if t.state == TrialState.PRUNED and t.intermediate_values:
            value = f"– (best so far {max(t.intermediate_values.values()):.3f})"
        is_best = best is not None and t.number == best.number
        settings = (_setting(t.params[k]) if k in t.params else "–" for k in keys)
        cells = [str(t.number), STATES[t.state], value, last.get("steps", "–"), last.get("minutes", "–"), *settings]
        rows.append([Cell(c, bold=is_best) for c in cells])
    title = f"Trials of {study.study_name} (value: validation success; the best in bold)"
    return Table("trials", title, ["trial", "state", "value", "env steps", "minutes", *keys], rows, lead=2)


def _best(study: optuna.Study) -> FrozenTrial | None:
    return study.best_trial if study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) else None


def importances_table(study: optuna.Study) -> Table | str:
    """Each parameter's importance for the value (PED-ANOVA: how differently the best 10% of the complete trials
    set it from all of them; deterministic, needs no scikit-learn), or a sentence saying why there is none."""
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(complete) < MIN_IMPORTANCE_TRIALS:
        return (f"No parameter importances: {len(complete)} complete trial(s), at least {MIN_IMPORTANCE_TRIALS} "
                "are needed.")  # fmt: skip
    with warnings.catch_warnings():  # Optuna marks the evaluator experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        found = optuna.importance.get_param_importances(study, evaluator=PedAnovaImportanceEvaluator())
    rows = [[Cell(key), Cell(f"{share:.3f}")] for key, share in found.items()]
    title = f"Parameter importances (PED-ANOVA over {len(complete)} complete trials; they sum to 1)"
    return Table("importances", title, ["parameter", "importance"], rows)


def plot_history(study: optuna.Study, png: Path) -> None:
    """The optimisation history (:func:`avos.drawing.plots.plot_sweep_history`): complete trials' values, pruned
    ones' best validation, and trial 0's value (the config as given)."""
    done = [(t.number, t.value) for t in study.trials if t.state == TrialState.COMPLETE]
    pruned = [(t.number, max(t.intermediate_values.values())) for t in study.trials
              if t.state == TrialState.PRUNED and t.intermediate_values]  # fmt: skip
    given = study.trials[0] if study.trials and study.trials[0].state == TrialState.COMPLETE else None
    plot_sweep_history(done, pruned, None if given is None else given.value, png)


def plot_curves(study: optuna.Study, out: Path, png: Path) -> None:
    """Every complete or pruned trial's validation curve (:func:`avos.drawing.plots.plot_sweep_curves`)."""
    best = _best(study)
    curves = []
    for t in study.trials:
        curve = _curve(out, t)
        if curve and t.state in (TrialState.COMPLETE, TrialState.PRUNED):
            steps, success = [int(r["steps"]) for r in curve], [float(r["validation_success"]) for r in curve]
            curves.append((t.number, t.state == TrialState.PRUNED, steps, success))
    plot_sweep_curves(curves, None if best is None else best.number, png)


def build_sweep_report(sweep: str | Path) -> SweepReport:
    """Write the report of the sweep in ``sweep`` into ``sweep/report/``.

    Parameters
    ----------
    sweep
        A folder written by `avos sweep --out`.

    Raises
    ------
    AvosError
        For a folder without a study.
    """
    sweep = Path(sweep)
    study = open_study(sweep)
    out = sweep / "report"
    out.mkdir(exist_ok=True)
    trials, importances, best = trials_table(study, sweep), importances_table(study), _best(study)
    plot_history(study, out / "history.png")
    plot_curves(study, sweep, out / "curves.png")
    counts = {name: sum(t.state == s for t in study.trials) for s, name in STATES.items()}
    summary = ", ".join(f"{n} {name}" for name, n in counts.items() if n)
    chosen = (f"The best trial is {best.number} (validation success {best.value:.3f}); its config is "
              f"{sweep / BEST_FILE}." if best else "No trial has completed yet.")  # fmt: skip
    intro = (f"Study {study.study_name}: {summary}. Trial 0 is the config as given. {chosen} Values are "
             "validation success on the validation tasks; no test scan is read.")  # fmt: skip
    blocks = [
        Block("h1", f"avos sweep: {sweep}"),
        Block("p", intro),
        Block("table", trials),
        Block("h2", "Parameter importances"),
        Block("table", importances) if isinstance(importances, Table) else Block("p", importances),
        Block("h2", "Figures"),
        Block("image", out / "history.png", "Optimisation history: each trial's value and the best so far."),
        Block("image", out / "curves.png", "Validation curves of every trial (pruned ones dashed)."),
    ]
    markdown, page = out / "report.md", out / "report.html"
    write_text_atomic(markdown, render_markdown(blocks, out, {}))
    write_text_atomic(page, render_html(blocks, {}, title=f"avos sweep {sweep.name}"))
    return SweepReport(trials, importances, best, markdown, page)
