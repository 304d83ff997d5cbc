"""``avos report``: Tables I–IV, Figs. 3–5 and one animated episode per method, as Markdown and one HTML page.

The report folder holds ``report.md`` (images beside it as PNG / GIF files), ``report.html`` (self-contained:
images inlined as data URIs; its only links are to the CSVs) and ``data/*.csv``, copies of the evaluations'
per-episode CSVs that every table links to.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from avos import AvosError
from avos.evaluation.subtasks import plot_approaching, plot_exploration
from avos.fileio import write_bytes_atomic, write_text_atomic
from avos.report.episodes import EpisodeChoice, choose_episode, replay, write_episode_files
from avos.report.inputs import (
    EvalOutput,
    find_outputs,
    method_label,
    method_order,
    proposal_label,
    results_of,
    scenario_label,
)
from avos.report.tables import Cell, Table, all_tables, to_html, to_markdown

INTRO = (
    "Each number comes from the evaluation named in the inputs table, on the store it ran on: numbers from a "
    "synthetic world are not results on the real AVD. ± is half the width of the 95% interval (Wilson for "
    "rates, Student-t for mean lengths); the tables link to the per-episode CSVs behind them."
)


@dataclass(frozen=True)
class Block:
    """A piece of the page: a heading, a paragraph, a table or an image (``value`` is the text, the table or
    the image's path; ``caption`` an image's)."""

    kind: str
    value: object
    caption: str = ""


def copy_csvs(outputs: Sequence[EvalOutput], out: Path) -> dict[Path, str]:
    """Copy each output's episodes.csv to ``out/data/``; returns folder → its relative link."""
    links, used = {}, set()
    for o in outputs:
        if o.csv is None:
            continue
        name = f"{o.protocol}-{o.proposals}"
        k = 2
        while name in used:
            name, k = f"{o.protocol}-{o.proposals}-{k}", k + 1
        used.add(name)
        write_bytes_atomic(out / "data" / f"{name}.csv", o.csv.read_bytes())
        links[o.folder] = f"data/{name}.csv"
    return links


def figure_results(outputs: Sequence[EvalOutput], protocol: str) -> dict:
    """The methods' results of ``protocol`` for its plot function; names get the proposal type when several."""
    merged = results_of(outputs, protocol)
    out = {}
    for r in merged:
        for method in method_order(r.methods):
            name = method if len(merged) == 1 else f"{method} [{proposal_label(r.proposals)}]"
            out[name] = r.methods[method]
    return out


def inputs_table(outputs: Sequence[EvalOutput]) -> Table:
    """What each input holds: protocol, proposal type, scenarios, store, tasks, seed and methods."""
    rows = []
    for o in outputs:
        s = o.summary
        names = list(o.methods)
        rows.append(
            [Cell(o.protocol), Cell(proposal_label(o.proposals)),
             Cell(scenario_label(s["scenario"]) if s.get("scenario") else "all"), Cell(str(s.get("store", "?"))),
             Cell(str(s.get("tasks", "?"))), Cell(str(s.get("seed", "?"))),
             Cell(", ".join(m if m.startswith("ours:") else method_label(m, names) for m in method_order(names)))]
        )  # fmt: skip
    return Table(
        key="inputs",
        title="Inputs.",
        columns=["Protocol", "Proposals", "Scenarios", "Store", "Tasks", "Seed", "Methods"],
        rows=rows,
        lead=7,
        sources=list(outputs),
    )


def episode_blocks(outputs, out: Path, episodes, on_progress) -> list[Block]:
    """The Fig. 3 snapshot and the GIFs, or a paragraph saying why there are none."""
    if episodes is False:
        return []
    if episodes is None or episodes is True:
        try:
            episodes = choose_episode(outputs)
        except AvosError as exc:
            return [Block("p", f"No episode is drawn: {str(exc).rstrip('.')}.")]
    if not isinstance(episodes, EpisodeChoice):
        raise AvosError(f"episodes: expected an EpisodeChoice, None or False, got {type(episodes).__name__}.")
    played, notes = replay(episodes, on_progress)
    names = list(episodes.methods)
    t = episodes.task
    where = f"{t.target} in {t.scan}, from {t.start} (task {episodes.index} of {episodes.store})"
    blocks = [Block("h2", "Episodes")]
    if played:
        snapshot, gifs = write_episode_files(played, out)
        first = played[0]
        blocks.append(Block("image", snapshot, f"Fig. 3-style snapshot: {method_label(first.method, names)} "
                                               f"searching for {where}, its last pose."))  # fmt: skip
        for e, gif in zip(played, gifs, strict=True):
            outcome = "success" if e.success else ("wrong declaration" if e.declared else "no declaration")
            actions = f"{e.steps} action" + ("s" if e.steps != 1 else "")
            blocks.append(Block("image", gif, f"{method_label(e.method, names)}: {actions}, {outcome}."))
    return blocks + [Block("p", note) for note in notes]


def report_blocks(outputs, out: Path, episodes, on_progress) -> list[Block]:
    """The page, top to bottom."""
    blocks = [Block("h1", "avos report"), Block("p", INTRO), Block("table", inputs_table(outputs))]
    tables = all_tables(outputs)
    if tables:
        blocks.append(Block("h2", "Tables"))
        blocks += [Block("table", t) for t in tables]
    figures = []
    if any(o.protocol == "exploration" for o in outputs):
        path = out / "fig4_exploration.png"
        plot_exploration(figure_results(outputs, "exploration"), path)
        figures.append(Block("image", path, "Fig. 4. Exploration success rate as a function of the number of actions."))
    if any(o.protocol == "approaching" for o in outputs):
        path = out / "fig5_approaching.png"
        plot_approaching(figure_results(outputs, "approaching"), path)
        figures.append(Block("image", path, "Fig. 5. Target classifier confidence as a function of the number of "
                                            "actions (tasks starting below 0.5)."))  # fmt: skip
    if figures:
        blocks += [Block("h2", "Figures"), *figures]
    return blocks + episode_blocks(outputs, out, episodes, on_progress)


def render_markdown(blocks: Sequence[Block], out: Path, links: dict) -> str:
    """The page as Markdown; images are linked files relative to ``out``."""
    parts = []
    for b in blocks:
        if b.kind == "h1":
            parts.append(f"# {b.value}\n")
        elif b.kind == "h2":
            parts.append(f"## {b.value}\n")
        elif b.kind == "p":
            parts.append(f"{b.value}\n")
        elif b.kind == "table":
            parts.append(to_markdown(b.value, links))
        else:
            parts.append(f"![{b.caption}]({Path(b.value).relative_to(out).as_posix()})\n\n*{b.caption}*\n")
    return "\n".join(parts)


STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 1em 0 0.3em; font-size: 0.9em; }
caption { text-align: left; font-weight: bold; padding-bottom: 0.4em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
th { background: #f2f2f2; }
td.num { text-align: right; white-space: nowrap; }
p.data { font-size: 0.85em; color: #555; }
figure { margin: 1.5em 0; }
figcaption { font-size: 0.9em; color: #444; }
img { max-width: 100%; }
"""
MIME = {".png": "image/png", ".gif": "image/gif"}


def render_html(blocks: Sequence[Block], links: dict) -> str:
    """The page as one self-contained HTML document (images as data URIs)."""
    e = html.escape
    body = []
    for b in blocks:
        if b.kind in ("h1", "h2"):
            body.append(f"<{b.kind}>{e(str(b.value))}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{e(str(b.value))}</p>")
        elif b.kind == "table":
            body.append(to_html(b.value, links))
        else:
            path = Path(b.value)
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            body.append(f'<figure><img alt="{e(b.caption)}" src="data:{MIME[path.suffix]};base64,{data}">'
                        f"<figcaption>{e(b.caption)}</figcaption></figure>")  # fmt: skip
    head = f'<meta charset="utf-8"><title>avos report</title><style>{STYLE}</style>'
    return f"<!DOCTYPE html>\n<html><head>{head}</head><body>\n" + "\n".join(body) + "\n</body></html>\n"


def build_report(
    inputs: Sequence[Path],
    out: Path,
    episodes: EpisodeChoice | bool | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write the report of the evaluations in ``inputs`` to ``out``; returns the HTML page's path.

    Parameters
    ----------
    inputs
        Output folders of ``avos eval`` / ``avos eval-subtasks`` (or folders above them).
    out
        The report folder: ``report.md``, ``report.html``, the PNGs and GIFs, ``data/*.csv``.
    episodes
        Which episode to draw (snapshot and one GIF per method): None picks one from the search outputs
        (:func:`avos.report.episodes.choose_episode`; a note replaces it when their store is gone), False
        draws none.
    on_progress
        Called with (methods replayed, methods) while the episodes are drawn.
    """
    outputs = find_outputs(inputs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    links = copy_csvs(outputs, out)
    blocks = report_blocks(outputs, out, episodes, on_progress)
    write_text_atomic(out / "report.md", render_markdown(blocks, out, links))
    page = out / "report.html"
    write_text_atomic(page, render_html(blocks, links))
    return page
