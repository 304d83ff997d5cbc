"""``avos report``: a verdict per table, Tables I–IV, the seeds and ablation tables, Figs. 3–5, one episode per
method (a poster and an animated GIF) and the world's pictures, as Markdown and one HTML page.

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
from avos.drawing.frames import png_bytes
from avos.drawing.plots import plot_approaching, plot_exploration
from avos.drawing.topdown import legend_image
from avos.evaluation.names import THRESHOLD_METHODS, method_label, method_order
from avos.fileio import write_bytes_atomic, write_text_atomic
from avos.policy import parse_method
from avos.report.ablation import ablation_tables
from avos.report.episodes import EpisodeChoice, choose_episode, replay, write_episode_files
from avos.report.inputs import EvalOutput, find_outputs, proposal_label, results_of, scenario_label
from avos.report.intervals import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED
from avos.report.outcomes import outcomes_table
from avos.report.seeds import seed_cells, seeds_table
from avos.report.tables import Cell, Table, all_tables, to_html, to_markdown
from avos.report.verdict import verdicts

INTRO = (
    "Each number comes from the evaluation named in the inputs table, on the store it ran on: numbers from a "
    "synthetic world are not results on the real AVD. Every interval is a 95% one that counts tasks, not episodes "
    "(a random method plays each task several times, and its repeats of one task are not independent): ± is half "
    "the width of the Wilson interval of a success rate at its effective number of episodes (n = tasks where a "
    "task's repeats agree); a mean length is followed by its Student-t interval over tasks (cluster-robust, clipped "
    "at one action). The mean over seeds has a Student-t interval over seeds, seeds and tasks both treated as "
    "samples. The tables link to the per-episode CSVs behind them."
)


VERDICT_INTRO = (
    "For each table, the agent's success rate minus each baseline's in each cell (the best baseline first), with its "
    "95% interval paired on the tasks both ran: for the kept agent a percentile bootstrap over tasks "
    f"({BOOTSTRAP_RESAMPLES:,} resamples, seed {BOOTSTRAP_SEED}), for its mean over seeds a Student-t over seeds × "
    "the same tasks; the agent is better (worse) where the whole interval lies above (below) zero. The probability "
    "of improvement is the chance that the agent does better on a task drawn at random, ties counting half (for "
    "success it is (1 + the difference) / 2)."
)

EPISODES_INTRO = (
    "Each picture is the episode's last frame (its declaration, when it declared); its animation plays the episode "
    "from the start. A frame shows the camera image with the top box of each class (the target's in green), the "
    "top-down map and the target's product image."
)


@dataclass(frozen=True)
class Block:
    """A piece of the page (``kind``, ``value``): "h1" / "h2" / "p" (text), "table" (a :class:`Table`),
    "image" (a path), "gallery" (a list of (path, caption)), "episode" ((poster path, GIF path)) or "verdict"
    (a list of (table name, summary, cell lines)); ``caption`` is an image's or an episode's."""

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


def figure_results(outputs: Sequence[EvalOutput], protocol: str) -> tuple[dict, dict[str, str]]:
    """The methods' results of ``protocol`` for its plot function, and their legend texts (display names,
    with the proposal type when there are several)."""
    merged = results_of(outputs, protocol)
    names = [m for r in merged for m in r.methods]
    results, labels = {}, {}
    for r in merged:
        for method in method_order(r.methods):
            key = method if len(merged) == 1 else f"{method} [{r.proposals}]"
            results[key] = r.methods[method]
            labels[key] = method_label(method, names)
            if len(merged) > 1:
                labels[key] += f" [{proposal_label(r.proposals)}]"
    return results, labels


def inputs_table(outputs: Sequence[EvalOutput]) -> Table:
    """What each input holds: protocol, proposal type, scenarios, store, tasks, seed, methods, the threshold the
    threshold baselines declared above and the agent's run folder."""
    rows = []
    for o in outputs:
        s = o.summary
        names = method_order(o.methods)
        specs = [parse_method(m) for m in o.methods]
        seeds = [spec for spec in specs if spec.seed is not None]  # kept out of method_order
        agents = [spec for spec in map(parse_method, names) if spec.is_agent] + seeds
        several = len({spec.run for spec in agents}) > 1  # then a seed's label names its run
        labels = [method_label(m, names) for m in names] + [
            f"Ours ({f'{spec.run.name}, ' if several else ''}seed {spec.seed})" for spec in seeds
        ]
        runs = ", ".join(dict.fromkeys(str(spec.run) for spec in agents)) or "–"
        thresholded = s.baselines_config and any(m in THRESHOLD_METHODS for m in o.methods)
        threshold = f"{s.baselines_config['threshold']:g}" if thresholded else "–"
        rows.append(
            [Cell(o.protocol), Cell(proposal_label(o.proposals)),
             Cell(scenario_label(s.scenario) if s.scenario else "all"), Cell(s.store),
             Cell(str(s.tasks)), Cell(str(s.seed)),
             Cell(", ".join(labels)), Cell(threshold), Cell(runs)]
        )  # fmt: skip
    return Table(
        key="inputs",
        title="Inputs.",
        columns=["Protocol", "Proposals", "Scenarios", "Store", "Tasks", "Seed", "Methods", "Threshold", "Agent run"],
        rows=rows,
        lead=8,
        sources=list(outputs),
    )


def episode_blocks(outputs, out: Path, episodes, on_progress) -> list[Block]:
    """One poster and GIF per method (the first poster is the Fig. 3-style snapshot) and the map's legend, or a
    paragraph saying why there are none."""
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
        blocks.append(Block("p", f"Every method searching for {where}. {EPISODES_INTRO}"))
        legend = out / "episodes" / "map_legend.png"
        write_bytes_atomic(legend, png_bytes(legend_image()))
        blocks.append(Block("image", legend, "Legend of the top-down map in each frame."))
        for k, (e, files) in enumerate(zip(played, write_episode_files(played, out), strict=True)):
            outcome = "success" if e.success else ("wrong declaration" if e.declared else "no declaration")
            actions = f"{e.steps} action" + ("s" if e.steps != 1 else "")
            fig3 = "Fig. 3-style snapshot: " if k == 0 else ""
            caption = f"{fig3}{method_label(e.method, names)}, its last frame: {actions}, {outcome}."
            blocks.append(Block("episode", files, caption))
    return blocks + [Block("p", note) for note in notes]


def world_pictures(world_stats: Path | None) -> list[Path]:
    """The contact sheet and the scan maps (``map_*.png``) of an ``avos world-stats`` folder (none for None).

    Raises
    ------
    AvosError
        When the folder holds no ``contact_sheet.png``.
    """
    if world_stats is None:
        return []
    sheet = Path(world_stats) / "contact_sheet.png"
    if not sheet.is_file():
        raise AvosError(f"{world_stats}: no contact_sheet.png; give the --out folder of `avos world-stats WORLD`.")
    return [sheet, *sorted(sheet.parent.glob("map_*.png"))]


def world_blocks(pictures: Sequence[Path], out: Path) -> list[Block]:
    """The world's contact sheet and scan maps (:func:`world_pictures`), copied to ``out/world``."""
    if not pictures:
        return []
    copies = []
    for path in pictures:
        copies.append(out / "world" / path.name)
        write_bytes_atomic(copies[-1], path.read_bytes())
    maps = [(p, f"{p.stem.removeprefix('map_')}: top-down map.") for p in copies[1:]]
    return [
        Block("h2", "World"),
        Block("p", f"The world the evaluations ran on, as avos world-stats drew it in {pictures[0].parent}: sample "
                   "views of every scan with their ground-truth boxes, and each scan's top-down map."),
        Block("image", copies[0], "Contact sheet: sample views of each scan, ground-truth boxes drawn."),
        *([Block("gallery", maps)] if maps else []),
    ]  # fmt: skip


def report_blocks(
    outputs, out: Path, episodes, on_progress, world: Sequence[Path] = (), unpaired: bool = False
) -> list[Block]:
    """The page, top to bottom: the verdict, the inputs, the tables, the figures, the episodes, the world."""
    tables = all_tables(outputs)
    blocks = [Block("h1", "avos report")]
    found = verdicts(tables, unpaired)
    if found:
        blocks += [Block("h2", "Verdict"), Block("p", VERDICT_INTRO), Block("verdict", found)]
    blocks += [Block("p", INTRO), Block("table", inputs_table(outputs))]
    if tables:
        blocks.append(Block("h2", "Tables"))
        blocks += [Block("table", t) for t in tables]
        outcomes = outcomes_table(outputs)
        if outcomes is not None:
            blocks.append(Block("table", outcomes))
        cells = seed_cells(tables)
        seeds = seeds_table(cells)
        if seeds is not None:
            blocks.append(Block("table", seeds))
        blocks += [Block("table", t) for t in ablation_tables(cells)]
    figures = []
    if any(o.protocol == "exploration" for o in outputs):
        path = out / "fig4_exploration.png"
        results, labels = figure_results(outputs, "exploration")
        plot_exploration(results, path, labels)
        figures.append(Block("image", path, "Fig. 4. Exploration success rate as a function of the number of actions."))
    if any(o.protocol == "approaching" for o in outputs):
        path = out / "fig5_approaching.png"
        results, labels = figure_results(outputs, "approaching")
        plot_approaching(results, path, labels, [m for m in results if parse_method(m).is_agent])
        figures.append(Block("image", path, "Fig. 5. Target classifier confidence as a function of the number of "
                                            "actions (tasks starting below 0.5)."))  # fmt: skip
    if figures:
        blocks += [Block("h2", "Figures"), *figures]
    return blocks + episode_blocks(outputs, out, episodes, on_progress) + world_blocks(world, out)


def render_markdown(blocks: Sequence[Block], out: Path, links: dict) -> str:
    """The page as Markdown; images are linked files relative to ``out`` (a poster links to its GIF)."""

    def rel(path) -> str:
        return Path(path).relative_to(out).as_posix()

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
        elif b.kind == "verdict":
            parts.append("".join(f"- **{name}**: {summary}\n" + "".join(f"  - {line}\n" for line in lines)
                                 for name, summary, lines in b.value))  # fmt: skip
        elif b.kind == "episode":
            poster, gif = map(rel, b.value)
            parts.append(f"[![{b.caption}]({poster})]({gif})\n\n*{b.caption}* [Play the episode]({gif}).\n")
        elif b.kind == "gallery":
            parts += [f"![{caption}]({rel(path)})\n\n*{caption}*\n" for path, caption in b.value]
        else:
            parts.append(f"![{b.caption}]({rel(b.value)})\n\n*{b.caption}*\n")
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
ul.verdict li { margin: 0.3em 0; }
ul.verdict ul { font-size: 0.9em; color: #333; }
details summary { cursor: pointer; color: #1a4f9c; margin: 0.4em 0; }
div.gallery { display: flex; flex-wrap: wrap; gap: 1em; }
div.gallery figure { margin: 0.5em 0; }
"""
MIME = {".png": "image/png", ".gif": "image/gif"}


def _img(path, alt: str) -> str:
    """An ``<img>`` with the file inlined as a data URI."""
    path = Path(path)
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:{MIME[path.suffix]};base64,{data}">'


def _figure(path, caption: str, extra: str = "") -> str:
    return f"<figure>{_img(path, caption)}<figcaption>{html.escape(caption)}</figcaption>{extra}</figure>"


def render_html(blocks: Sequence[Block], links: dict, title: str = "avos report") -> str:
    """The page as one self-contained HTML document (images as data URIs; an episode's GIF opens under its
    poster), titled ``title``."""
    e = html.escape
    body = []
    for b in blocks:
        if b.kind in ("h1", "h2"):
            body.append(f"<{b.kind}>{e(str(b.value))}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{e(str(b.value))}</p>")
        elif b.kind == "table":
            body.append(to_html(b.value, links))
        elif b.kind == "verdict":
            items = [f"<li><b>{e(name)}</b>: {e(summary)}<ul>" + "".join(f"<li>{e(x)}</li>" for x in lines)
                     + "</ul></li>" for name, summary, lines in b.value]  # fmt: skip
            body.append('<ul class="verdict">' + "".join(items) + "</ul>")
        elif b.kind == "episode":
            poster, gif = b.value
            play = f"<details><summary>Play the episode from its start</summary>{_img(gif, b.caption)}</details>"
            body.append(_figure(poster, b.caption, play))
        elif b.kind == "gallery":
            body.append('<div class="gallery">' + "".join(_figure(p, c) for p, c in b.value) + "</div>")
        else:
            body.append(_figure(b.value, b.caption))
    head = f'<meta charset="utf-8"><title>{e(title)}</title><style>{STYLE}</style>'
    return f"<!DOCTYPE html>\n<html><head>{head}</head><body>\n" + "\n".join(body) + "\n</body></html>\n"


def build_report(
    inputs: Sequence[Path],
    out: Path,
    episodes: EpisodeChoice | bool | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    world_stats: Path | None = None,
    unpaired: bool = False,
) -> Path:
    """Write the report of the evaluations in ``inputs`` to ``out``; returns the HTML page's path.

    Parameters
    ----------
    inputs
        Output folders of ``avos eval`` / ``avos eval-subtasks`` (or folders above them).
    out
        The report folder: ``report.md``, ``report.html``, the PNGs and GIFs, ``data/*.csv``.
    episodes
        Which episode to draw (one poster and GIF per method): None picks one from the search outputs
        (:func:`avos.report.episodes.choose_episode`; a note replaces it when their store is gone), False
        draws none.
    on_progress
        Called with (methods replayed, methods) while the episodes are drawn.
    world_stats
        An ``avos world-stats`` output folder: its contact sheet and maps end the report (None: no world
        section).
    unpaired
        Compare two methods of a cell that did not run the same tasks with Newcombe's unpaired interval (said in
        the verdict's line) instead of refusing them.
    """
    outputs = find_outputs(inputs)
    world = world_pictures(world_stats)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    links = copy_csvs(outputs, out)
    blocks = report_blocks(outputs, out, episodes, on_progress, world, unpaired)
    write_text_atomic(out / "report.md", render_markdown(blocks, out, links))
    page = out / "report.html"
    write_text_atomic(page, render_html(blocks, links))
    return page
