"""The matplotlib figures: exploration success (Fig. 4), target confidence while approaching (Fig. 5), learning
curves, a sweep's history and trial curves, and success against the number of training scans. Each takes the
numbers it draws (summary dicts, curve rows) and writes one PNG atomically."""

from __future__ import annotations

import io
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos.fileio import write_bytes_atomic


def pyplot():
    """:mod:`matplotlib.pyplot` on the Agg backend (files only: no display is needed or opened)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(figure, path: str | Path) -> None:
    """Write ``figure`` as a PNG (120 dpi, cropped to its content) atomically, then close it."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    write_bytes_atomic(path, buffer.getvalue())
    pyplot().close(figure)


def plot_exploration(results: Mapping[str, dict], path: Path, labels: Mapping[str, str]) -> None:
    """Fig. 4: exploration success against the number of actions, one panel per difficulty.

    Parameters
    ----------
    results
        Per method, per group (difficulty, or ``"all"``): ``{"curve": [success within 1, 2, ... actions]}``.
    path
        The PNG to write.
    labels
        The legend text of each key of ``results``.
    """
    plt = pyplot()
    panels = list(dict.fromkeys(g for groups in results.values() for g in groups if g != "all")) or ["all"]
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), sharey=True, squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=True):
        for method, groups in results.items():
            if panel in groups:
                curve = groups[panel]["curve"]
                ax.plot(np.arange(1, len(curve) + 1), curve, label=labels[method])
        ax.set(title=panel, xlabel="actions", ylim=(0, 1.02))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success (target in view)")
    axes[0][-1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1))  # beside the panels, over no curve
    save_figure(fig, path)


def plot_approaching(
    results: Mapping[str, dict], path: Path, labels: Mapping[str, str], apart: Collection[str] = ()
) -> None:
    """Fig. 5: mean target confidence per action (tasks whose initial confidence is below 0.5).

    Parameters
    ----------
    results
        Per method, per part (``"all"``, ``"successful"``, ``"unsuccessful"``): ``{"mean_confidence": [conf
        at 0, 1, ... actions] or None}``; a part without episodes (None) is not drawn.
    path
        The PNG to write.
    labels
        The legend text of each key of ``results``.
    apart
        The keys whose successful and unsuccessful episodes are drawn as two curves (the agent's); the others
        draw all their episodes as one.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for method, parts in results.items():
        for part in ("successful", "unsuccessful") if method in apart else ("all",):
            curve = parts[part]["mean_confidence"]
            if curve is not None:
                label = labels[method] if part == "all" else f"{labels[method]} ({part})"
                ax.plot(np.arange(len(curve)), curve, marker="o", markersize=3, label=label)
    ax.set(xlabel="actions", ylabel="target confidence", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1))  # beside the axes, over no curve
    save_figure(fig, path)


def plot_learning_curve(rows: Sequence[Mapping[str, str]], png: Path) -> None:
    """One seed's learning curve: validation and training success (ε-greedy, last 100 episodes) per env step.

    Parameters
    ----------
    rows
        The rows of the seed's ``curve.csv`` (:func:`avos.training.read_curve`); the last row's ``note``, if
        any, is written on the picture (the run has not learned yet).
    png
        The picture to write.
    """
    plt = pyplot()
    steps = [int(r["steps"]) for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for column, label in (("validation_success", "validation (greedy)"),
                          ("train_success", "training episodes (ε-greedy)")):  # fmt: skip
        ax.plot(steps, [float(r[column]) for r in rows], marker="o", markersize=3, label=label)
    ax.set(xlabel="environment steps", ylabel="success rate", ylim=(0, 1))
    note = rows[-1].get("note") if rows else None
    if note:  # the run has not learned yet: say so on the picture, as the progress line does
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", fontsize=8, color="0.3")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, png)


def plot_validation_curves(
    runs: Sequence[tuple[str, Mapping[str, Sequence[Mapping[str, str]]]]], png: Path, x: str = "minutes"
) -> None:
    """The validation success of every seed of several runs in one plot, against wall-clock minutes or steps.

    Parameters
    ----------
    runs
        Per run, its name and its seeds' curve rows (seed label → rows of ``curve.csv``); each seed is one line,
        coloured by run, labelled ``RUN SEED``.
    png
        The picture to write.
    x
        ``"minutes"`` (wall clock, validation included) or ``"steps"`` (environment steps).
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, (run, seeds) in enumerate(runs):
        for seed, rows in seeds.items():
            xs = [float(r[x] or "nan") for r in rows]
            ax.plot(xs, [float(r["validation_success"]) for r in rows], color=f"C{k}", marker="o", markersize=2,
                    alpha=0.85, label=f"{run} {seed}")  # fmt: skip
    xlabel = "wall-clock minutes (validation included)" if x == "minutes" else "environment steps"
    ax.set(xlabel=xlabel, ylabel="validation success (greedy)", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    save_figure(fig, png)


def plot_sweep_history(
    complete: Sequence[tuple[int, float]], pruned: Sequence[tuple[int, float]], given: float | None, path: Path
) -> None:
    """A sweep's optimisation history: each complete trial's value against its number, pruned trials at their
    best validation (crosses), the best so far, and ``given`` (trial 0, the config as given) as a level to beat."""
    from matplotlib.ticker import MaxNLocator

    fig, ax = pyplot().subplots(figsize=(6, 3.4))
    ax.plot([n for n, _ in complete], [v for _, v in complete], "o", color="C0", label="complete")
    ax.plot([n for n, _ in pruned], [v for _, v in pruned], "x", color="0.5",
            label="pruned (best validation before it stopped)")  # fmt: skip
    ordered = sorted(complete)
    ax.step([n for n, _ in ordered], np.maximum.accumulate([v for _, v in ordered]) if ordered else [], where="post",
            color="C3", label="best so far")  # fmt: skip
    if given is not None:
        ax.axhline(given, color="0.4", linestyle=":", label="trial 0: the config as given")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlabel="trial", ylabel="validation success", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def plot_sweep_curves(
    curves: Sequence[tuple[int, bool, Sequence[int], Sequence[float]]], best: int | None, path: Path
) -> None:
    """Every trial's validation curve, ``(trial number, pruned, env steps, success)``, against env steps:
    complete trials in colour, pruned ones grey and dashed, trial ``best`` thick and black."""
    fig, ax = pyplot().subplots(figsize=(7, 4.2))
    for number, was_pruned, steps, success in curves:
        if number == best:
            ax.plot(steps, success, color="black", linewidth=2.5, label=f"trial {number} (best)", zorder=3)
        elif was_pruned:
            ax.plot(steps, success, color="0.6", linestyle="--", linewidth=1)
        else:
            ax.plot(steps, success, color=pyplot().cm.tab20(number % 20), linewidth=1.2, label=f"trial {number}")
    ax.plot([], [], color="0.6", linestyle="--", label="pruned trials")
    ax.set(xlabel="environment steps", ylabel="validation success", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    save_figure(fig, path)


def plot_threshold_tuning(
    points: Sequence[tuple[float, float, float, float]],
    chosen: float,
    method: str,
    path: Path,
    setting: str = "threshold",
) -> None:
    """Validation success against a method's tuned ``setting`` (a baseline's threshold, the agent's declare
    margin), ``(value, success, low, high)`` per candidate, with the 95% intervals as a band and the chosen value
    marked."""
    fig, ax = pyplot().subplots(figsize=(5, 3.2))
    t, success, low, high = (np.array(column, dtype=float) for column in zip(*points, strict=True))
    ax.fill_between(t, low, high, color="C0", alpha=0.2, label="95% interval")
    ax.plot(t, success, "o-", color="C0", label=method)
    ax.axvline(chosen, color="C3", linestyle=":", label=f"chosen: {chosen:g}")
    ax.set(xlabel=setting.replace("_", " "), ylabel="validation success", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


@dataclass(frozen=True)
class SizeCurve:
    """One line of a panel of :func:`plot_scaling`: success at each training-set size.

    ``scans`` says where its tasks lie (``test``, ``validation``, ``train``: the line's style); an ``agent`` line
    is blue, with an optional 95% band on the test scans (``low``, ``high``), each seed's point (``seeds``) and the
    kept seed's (``kept``); any other line is a reference method's, one colour per label across the figure.
    """

    label: str
    sizes: Sequence[int]
    success: Sequence[float]
    scans: str = "test"
    agent: bool = False
    low: Sequence[float] | None = None
    high: Sequence[float] | None = None
    seeds: Sequence[tuple[int, float]] = ()
    kept: Sequence[tuple[int, float]] = ()


SCANS_STYLE = {"test": ("-", "o"), "validation": ("--", "s"), "train": (":", "^")}  # line style, marker


def plot_scaling(panels: Sequence[tuple[str, Sequence[SizeCurve]]], path: Path, columns: int = 3) -> None:
    """Success against the number of training scans (log scale, a tick at each size), one panel per (title,
    curves), ``columns`` panels a row, one legend below them all."""
    plt = pyplot()
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4 * columns, 3.2 * rows), sharey=True, squeeze=False)
    references = list(dict.fromkeys(c.label for _, curves in panels for c in curves if not c.agent))
    handles = {}
    for ax, (title, curves) in zip(axes.flat, panels, strict=False):  # the last row may have empty places
        sizes = sorted({n for c in curves for n in c.sizes})
        for c in curves:
            line, marker = SCANS_STYLE[c.scans]
            colour = "C0" if c.agent else f"C{1 + references.index(c.label)}"
            (handles[c.label],) = ax.plot(c.sizes, c.success, linestyle=line, marker=marker, color=colour,
                                          label=c.label)  # fmt: skip
            if c.low is not None and c.high is not None:
                handles["Ours, test scans: 95% interval"] = ax.fill_between(c.sizes, c.low, c.high, color=colour,
                                                                             alpha=0.2)  # fmt: skip
            if c.seeds:
                handles["Ours, each seed"] = ax.scatter(*zip(*c.seeds, strict=True), s=12, color=colour, alpha=0.5)
            if c.kept:
                handles["Ours, kept seed"] = ax.scatter(*zip(*c.kept, strict=True), s=70, marker="*", color=colour,
                                                        edgecolors="black", linewidths=0.5, zorder=3)  # fmt: skip
        ax.set_xscale("log", base=2)
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.minorticks_off()
        ax.set(title=title, xlabel="training scans", ylim=(0, 1.02))
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("success rate")
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.legend(handles.values(), handles.keys(), loc="upper center", bbox_to_anchor=(0.5, 0), ncol=3, fontsize=8)
    save_figure(fig, path)
