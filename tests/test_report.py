"""`avos report`: the verdict, Tables I–IV from evaluation summaries (best in bold), a self-contained HTML page,
the figures (display names in their legends), replayed episodes as posters and GIFs, the world's pictures, and
the refusals of folders that hold no evaluation."""

import csv
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from avos import AvosError
from avos.drawing.frames import GIF_FRAMES
from avos.evaluation.metrics import mean_interval, wilson_interval
from avos.evaluation.runner import CONFIDENCE_COLUMNS, write_csv
from avos.evaluation.search import evaluate_search, summarize_search
from avos.evaluation.subtasks import summarize_approaching, summarize_exploration, summarize_termination
from avos.fileio import write_json_atomic
from avos.report.build import build_report
from avos.report.episodes import choose_episode, replay
from avos.report.inputs import find_outputs
from avos.report.intervals import newcombe_interval, paired_bootstrap, paired_seeds_interval
from avos.report.tables import fmt_rate
from avos.report.verdict import fmt_signed
from PIL import Image
from typer.testing import CliRunner

from avos_cli.main import app
from tests.test_eval import make_store, some_tasks

OURS = "ours:runs/gt"
OURS_RPN = "ours:runs/ss"  # one agent per proposal type, as in the paper: one row "Ours"


def search_rows(successes: dict[tuple[str, str, str], list[int | None]]) -> list[dict]:
    """Episodes of (method, scenario, difficulty): one per entry, its steps on success, None on failure; entry k
    of a (scenario, difficulty) is the same task for every method."""
    rows, groups = [], {}
    for (method, scenario, difficulty), outcomes in successes.items():
        first = groups.setdefault((scenario, difficulty), 100 * len(groups))
        for k, steps in enumerate(outcomes):
            rows.append({"task": first + k, "repeat": 0, "method": method, "scenario": scenario,
                         "difficulty": difficulty, "success": steps is not None, "steps": steps or 125,
                         "shortest": 5})  # fmt: skip
    return rows


def write_output(folder: Path, protocol: str, proposals: str, rows: list[dict], methods: dict) -> Path:
    """An eval output folder in the evaluation code's format: its CSV writer, its summary keys."""
    write_csv(folder / "episodes.csv", rows)
    summary = {"protocol": protocol, "store": "nowhere", "proposals": proposals, "seed": 0, "budget": 125,
               "repeats_random": 1, "tasks": len(rows), "baselines_config": None, "methods": methods}  # fmt: skip
    write_json_atomic(folder / "summary.json", summary)
    return folder


# hand-made outcomes: in GT ours wins the new arrangement, in RPN Bayesian does; random ties ours in the
# new apartment with RPN
GT = {
    (OURS, "test_arrangement", "simple"): [10, 12, 14, None],
    (OURS, "test_arrangement", "hard"): [20, None, None, None],
    ("bayesian", "test_arrangement", "simple"): [30, None, None, None],
    ("bayesian", "test_arrangement", "hard"): [None, None, None, None],
    ("random", "test_arrangement", "simple"): [5, None, None, None],
    ("random", "test_arrangement", "hard"): [4, None, None, None],
    (OURS, "test_apartment", "medium"): [8, 9, None, None],
    ("bayesian", "test_apartment", "medium"): [None, None, None, None],
    ("random", "test_apartment", "medium"): [6, None, None, None],
}
RPN = {
    (OURS_RPN, "test_arrangement", "simple"): [11, None, None, None],
    ("bayesian", "test_arrangement", "simple"): [40, 41, None, None],
    (OURS_RPN, "test_apartment", "medium"): [7, None, None, None],
    ("random", "test_apartment", "medium"): [3, None, None, None],
}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """Fake outputs of `avos eval` (GT and RPN), and of eval-subtasks for each kind."""
    root = tmp_path_factory.mktemp("evals")
    folders = []
    for name, proposals, outcomes in (("gt", "gt", GT), ("rpn", "selective-search", RPN)):
        rows = search_rows(outcomes)
        methods = list(dict.fromkeys(m for m, _, _ in outcomes))
        folders.append(write_output(root / name, "search", proposals, rows, summarize_search(rows, methods)))
    explore = [{"task": k, "method": m, "difficulty": d, "first_in_view": f}
               for m, firsts in ((OURS, [0, 3, 30, -1]), ("rotating", [0, 2, -1, -1]))
               for k, (d, f) in enumerate(zip(["simple", "simple", "hard", "hard"], firsts, strict=True))]  # fmt: skip
    folders.append(write_output(root / "explore", "exploration", "gt", explore,
                                summarize_exploration(explore, [OURS, "rotating"], 125)))  # fmt: skip
    approach = [{"task": k, "method": m, "success": s,
                 **dict(zip(CONFIDENCE_COLUMNS, [c0 + 0.03 * t for t in range(11)], strict=True))}
                for k, (m, s, c0) in enumerate(((OURS, True, 0.2), (OURS, False, 0.1),
                                                ("aic", False, 0.3)))]  # fmt: skip
    folders.append(write_output(root / "approach", "approaching", "gt", approach,
                                summarize_approaching(approach, [OURS, "aic"])))  # fmt: skip
    for proposals, ours in (("gt", OURS), ("selective-search", OURS_RPN)):
        term = [{"task": k, "method": m, "swapped": k % 2 == 1, "success": s}
                for m, wins in ((ours, [1, 1, 1, 0]), ("certainty-threshold", [1, 0, 1, 0]))
                for k, s in enumerate(map(bool, wins))]  # fmt: skip
        folders.append(write_output(root / f"term-{proposals}", "termination", proposals, term,
                                    summarize_termination(term, [ours, "certainty-threshold"])))  # fmt: skip
    return folders


@pytest.fixture(scope="module")
def report(outputs, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    page = build_report(outputs, out, episodes=False)
    return out, page


def table_rows(markdown: str, title_start: str) -> list[list[str]]:
    """The body rows of the Markdown table whose bold title starts with ``title_start``."""
    lines = markdown.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"**{title_start}"))
    body = []
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        body.append([c.strip() for c in line.strip("|").split("|")])
    return body


def rate_text(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{fmt_rate(k / n)} ± {fmt_rate((hi - lo) / 2)}"


def test_table_one_numbers_and_bold_per_scenario_column(report):
    markdown = (report[0] / "report.md").read_text()
    rows = table_rows(markdown, "Table I.")
    assert [r[1] for r in rows] == ["Ours", "Bayesian", "Random"] * 2  # paper order, both scenarios
    assert rows[0][0] == "New object arrangement" and rows[3][0] == "New apartment"
    ours, bayesian, random = rows[0], rows[1], rows[2]
    # columns: RPN success, RPN length, GT success, GT length (RPN first, as in the paper)
    assert ours[4] == f"**{rate_text(4, 8)}**" and bayesian[4] == rate_text(1, 8) and random[4] == rate_text(2, 8)
    length, lo, hi = mean_interval([10, 12, 14, 20])
    assert ours[5] == f"{length:.1f} ({lo:.1f}–{hi:.1f})"
    assert bayesian[2] == f"**{rate_text(2, 4)}**" and ours[2] == rate_text(1, 4)
    assert random[2] == "–" and random[3] == "–"  # random did not run with RPN on this scenario
    apartment = rows[3:]
    assert apartment[0][2] == apartment[2][2] == f"**{rate_text(1, 4)}**"  # a tie: both bold
    assert apartment[0][4] == f"**{rate_text(2, 4)}**" and not apartment[2][4].startswith("**")


def test_table_two_per_difficulty_and_tables_three_four(report):
    markdown = (report[0] / "report.md").read_text()
    two = table_rows(markdown, "Table II.")
    header = next(line for line in markdown.splitlines() if line.startswith("| Method | RPN"))
    assert "RPN (selective search) · Simple · SR" in header and "Ground truth · Hard · Length" in header
    ours = two[0]  # RPN simple SR, length; GT simple SR, length; GT hard SR, length
    assert ours[3] == f"**{rate_text(3, 4)}**" and ours[5] == f"**{rate_text(1, 4)}**"
    three = table_rows(markdown, "Table III.")
    assert [r[0] for r in three] == ["Ours", "Rotating"]
    assert three[0][1:] == [f"**{rate_text(2, 2)}**", f"**{rate_text(1, 2)}**", f"**{rate_text(3, 4)}**"]
    assert three[1][1] == f"**{rate_text(2, 2)}**" and three[1][2] == rate_text(0, 2)
    four = table_rows(markdown, "Table IV.")
    assert [r[0] for r in four] == ["RPN (selective search)", "Ground truth"]
    assert four[0][1:] == four[1][1:] == [f"**{rate_text(3, 4)}**", rate_text(2, 4)]  # best of each row
    fig5 = table_rows(markdown, "Fig. 5 in numbers")
    assert fig5[0][:4] == ["Ours", "all", "2", ""] and fig5[1][:4] == ["", "successful", "1", ".500"]
    assert fig5[0][4] == fmt_rate(0.15) and fig5[3][0] == "AIC"


class Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        self.refs += [(tag, name, value) for name, value in attrs if name in ("src", "href")]


def test_html_is_self_contained_with_csv_links(report, outputs):
    out, page = report
    text = page.read_text()
    parser = Links()
    parser.feed(text)
    srcs = [v for tag, name, v in parser.refs if name == "src"]
    hrefs = [v for tag, name, v in parser.refs if name == "href"]
    assert len(srcs) == 2 and all(s.startswith("data:image/png;base64,") for s in srcs)  # Figs. 4 and 5
    assert hrefs and all(h.endswith(".csv") and not re.match(r"^[a-z]+:|^/", h) for h in hrefs)
    assert all((out / h).is_file() for h in hrefs)
    assert {Path(h).name for h in hrefs} >= {"search-gt.csv", "search-selective-search.csv", "termination-gt.csv"}
    assert "<b>" in text and 'id="table1"' in text and 'colspan="2">RPN (selective search)' in text
    # the Markdown links the same CSVs and the figure files it shows exist
    markdown = (out / "report.md").read_text()
    for target in re.findall(r"\]\(([^)]+)\)", markdown):
        assert (out / target).is_file(), target
    assert (out / "data" / "search-gt.csv").read_bytes() == (outputs[0] / "episodes.csv").read_bytes()


def test_episodes_replay_the_csv_and_animate(tmp_path):
    store = make_store(tmp_path / "store")
    evaluate_search(store, some_tasks(store, per_scan=2), ["random", "random-threshold"], tmp_path / "eval",
                    repeats_random=1)  # fmt: skip
    [output] = find_outputs([tmp_path / "eval"])
    choice = choose_episode([output])
    episodes, notes = replay(choice)
    assert not notes and [e.method for e in episodes] == ["random", "random-threshold"]
    with open(tmp_path / "eval" / "episodes.csv", newline="") as fh:
        rows = {r["method"]: r for r in csv.DictReader(fh) if int(r["task"]) == choice.index}
    for e in episodes:  # the replay is the CSV's episode
        assert e.steps == int(rows[e.method]["steps"]) and str(e.success) == rows[e.method]["success"]
        assert len(e.frames) == min(e.steps + 1, GIF_FRAMES)
    (tmp_path / "run").mkdir()  # a training run's summary beside the eval is passed over
    (tmp_path / "run" / "summary.json").write_text('{"seeds": []}')
    page = build_report([tmp_path], tmp_path / "report")  # the parent folder finds the eval
    folder = tmp_path / "report" / "episodes"
    gifs = sorted(folder.glob("*.gif"))
    assert [g.name for g in gifs] == ["0_random.gif", "1_random-threshold.gif"]
    longest = max(episodes, key=lambda e: e.steps)
    assert longest.steps >= 2
    with Image.open(gifs[[e.method for e in episodes].index(longest.method)]) as gif:
        assert gif.n_frames == min(longest.steps + 1, GIF_FRAMES) and gif.n_frames > 1
        assert gif.size[0] >= 800  # its text is readable without zooming
    for e, gif in zip(episodes, gifs, strict=True):  # each poster is its episode's last frame, at full size
        with Image.open(gif.with_suffix(".png")) as poster:
            assert poster.size == (960, 560) and np.array_equal(np.asarray(poster.convert("RGB")), e.last)
    text = page.read_text()
    assert text.count("data:image/gif;base64,") == 2 and text.count("<details>") == 2
    # the poster shows first, its GIF under it; captions use display names
    assert text.index("Fig. 3-style snapshot: Random, its last frame") < text.index("data:image/gif;base64,")
    assert "Random + threshold, its last frame" in text
    markdown = (tmp_path / "report" / "report.md").read_text()
    assert "](episodes/0_random.png)](episodes/0_random.gif)" in markdown  # the poster links to its GIF
    assert (folder / "map_legend.png").is_file() and "](episodes/map_legend.png)" in markdown


def test_several_runs_of_the_agent_get_a_row_each(tmp_path):
    rows = [{"task": 0, "method": m, "swapped": False, "success": True}
            for m in ("ours:runs/a", "ours:runs/b", "random")]  # fmt: skip
    summary = summarize_termination(rows, ["ours:runs/a", "ours:runs/b", "random"])
    folder = write_output(tmp_path / "term", "termination", "gt", rows, summary)
    build_report([folder], tmp_path / "r", episodes=False)
    lines = (tmp_path / "r" / "report.md").read_text().splitlines()
    header = next(line for line in lines if "Object proposals" in line)
    assert header == "| Object proposals | Ours (a) | Ours (b) | Random |"


def test_missing_store_is_a_note_not_a_failure(outputs, tmp_path):
    page = build_report(outputs[:1], tmp_path / "r")
    assert "No episode is drawn" in page.read_text() and "nowhere is not on disk" in page.read_text()


def test_folders_without_evaluations_are_refused(outputs, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(AvosError, match="holds no summary.json"):
        build_report([tmp_path / "empty"], tmp_path / "r")
    with pytest.raises(AvosError, match="no such folder"):
        find_outputs([tmp_path / "missing"])
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "summary.json").write_text('{"protocol": "training"}')
    with pytest.raises(AvosError, match="key 'protocol' is 'training'"):
        find_outputs([tmp_path / "bad"])
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "summary.json").write_bytes((outputs[0] / "summary.json").read_bytes())
    with pytest.raises(AvosError, match="is also in"):
        find_outputs([outputs[0], copy])
    assert len(find_outputs([outputs[0], outputs[0]])) == 1


def test_cli(outputs, tmp_path):
    result = CliRunner().invoke(app, ["report", *map(str, outputs), "--out", str(tmp_path / "r"), "--no-episodes"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "r" / "report.html").is_file() and "report.html" in result.output
    (tmp_path / "empty").mkdir()
    result = CliRunner().invoke(app, ["report", str(tmp_path / "empty"), "--out", str(tmp_path / "r2")])
    assert result.exit_code == 2 and "holds no summary.json" in result.output
    args = ["report", str(outputs[0]), "--out", str(tmp_path / "r3"), "--world-stats", str(tmp_path / "empty")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2 and "no contact_sheet.png" in result.output


def test_figure_legends_use_display_names(outputs, tmp_path, legends):
    build_report(outputs, tmp_path / "r", episodes=False)
    assert legends["fig4_exploration.png"] == ["Ours", "Rotating"]
    assert legends["fig5_approaching.png"] == ["Ours (successful)", "Ours (unsuccessful)", "AIC"]


def search_output(folder: Path, wins: dict[str, list[bool]]) -> Path:
    """A search eval on the new arrangement: method → success per task (task k is the same task for all)."""
    rows = [{"task": k, "repeat": 0, "method": m, "scenario": "test_arrangement", "difficulty": "simple",
             "success": won, "steps": 10, "shortest": 5} for m, outcomes in wins.items()
            for k, won in enumerate(outcomes)]  # fmt: skip
    return write_output(folder, "search", "gt", rows, summarize_search(rows, list(wins)))


def verdict_lines(markdown: str) -> list[str]:
    lines = markdown.splitlines()
    return lines[lines.index("## Verdict") : lines.index("**Inputs.**")]


def test_verdict_pairs_the_tasks(tmp_path):
    # both succeed on the same 20 of 40 tasks, the agent on 4 more: paired, a clear gain; unpaired, none
    base = [k < 20 for k in range(40)]
    folder = search_output(tmp_path / "eval", {OURS: [k < 24 for k in range(40)], "random-threshold": base,
                                               "random": [k < 3 for k in range(40)]})  # fmt: skip
    build_report([folder], tmp_path / "r", episodes=False)
    lines = verdict_lines((tmp_path / "r" / "report.md").read_text())
    table_one = lines.index("- **Table I**: of 1 cell (success rates), the agent is better than the best baseline in "
                            "1, worse in 0, not clearly different in 0; better than every baseline in 1.")  # fmt: skip
    cell, other = lines[table_one + 1], lines[table_one + 2]
    assert cell.startswith("  - New object arrangement · Ground truth: Ours .600 vs Random + threshold .500, +.100")
    assert "paired bootstrap over 40 tasks" in cell and cell.endswith(": better; probability of improvement .550.")
    assert other.startswith("  - New object arrangement · Ground truth: Ours .600 vs Random .075, +.525")
    unpaired = newcombe_interval(0.6, wilson_interval(24, 40), 0.5, wilson_interval(20, 40))
    assert unpaired[0] < 0  # the same rates as independent samples would not separate


def test_verdict_says_worse_and_pairs_every_protocol(report):
    lines = verdict_lines((report[0] / "report.md").read_text())
    table_one = [line for line in lines if line.startswith("  - New object arrangement")]
    # RPN: Bayesian .500 against ours .250, on the same 4 tasks
    assert table_one[0].startswith("  - New object arrangement · RPN (selective search): Ours .250 vs Bayesian .500")
    assert "paired bootstrap over 4 tasks" in table_one[0]
    # termination: ours wins rows 0-2, the baseline rows 0 and 2, on the same 4 tasks
    term = next(line for line in lines if line.startswith("  - Ground truth: Ours .750 vs Certainty threshold .500"))
    assert "paired bootstrap over 4 tasks" in term and "Newcombe" not in "\n".join(lines)
    assert term.endswith(": no clear difference; probability of improvement .625.")  # (1 + .25) / 2


def test_newcombe_only_when_asked(tmp_path):
    # the baseline's evaluation kept no episodes.csv: its tasks are unknown, so the two cannot be paired
    folder = search_output(
        tmp_path / "eval", {OURS: [k < 30 for k in range(40)], "bayesian": [k < 10 for k in range(40)]}
    )
    (folder / "episodes.csv").unlink()
    with pytest.raises(AvosError, match=f"^{folder}: no episodes.csv naming the tasks of {OURS}.*--unpaired") as err:
        build_report([folder], tmp_path / "r", episodes=False)
    assert "\n" not in str(err.value)
    result = CliRunner().invoke(app, ["report", str(folder), "--out", str(tmp_path / "r"), "--no-episodes"])
    assert result.exit_code == 2 and "pass --unpaired" in result.output
    result = CliRunner().invoke(app, ["report", str(folder), "--out", str(tmp_path / "r"), "--no-episodes",
                                      "--unpaired"])  # fmt: skip
    assert result.exit_code == 0, result.output
    line = next(x for x in verdict_lines((tmp_path / "r" / "report.md").read_text()) if x.startswith("  - "))
    lo, hi = newcombe_interval(0.75, wilson_interval(30, 40), 0.25, wilson_interval(10, 40))
    assert f"95% interval +{fmt_rate(lo)} to +{fmt_rate(hi)}, unpaired, as asked with --unpaired: Newcombe's" in line
    assert "probability of improvement" not in line  # it needs the tasks paired


def test_paired_bootstrap_and_newcombe_intervals():
    # Newcombe (1998), Table II, example (a): 56/70 - 48/80, method 10: 0.0524 to 0.3339
    lo, hi = newcombe_interval(56 / 70, wilson_interval(56, 70), 48 / 80, wilson_interval(48, 80))
    assert (round(lo, 4), round(hi, 4)) == (0.0524, 0.3339)
    ours, base = np.array([1, 1, 0, 1, 0, 1, 1, 1.0]), np.array([1, 0, 0, 1, 0, 0, 1, 0.0])
    lo, hi = paired_bootstrap(ours, base)
    assert lo <= (ours - base).mean() <= hi and 0 <= lo and hi <= 1  # differences of 0/1 successes stay in [0, 1]
    assert paired_bootstrap(ours, base) == (lo, hi)  # seeded: the same report every time
    assert paired_bootstrap(ours, ours) == (0.0, 0.0) and paired_bootstrap(ours[:1], base[:1]) is None


def test_world_pictures_end_the_report(outputs, tmp_path):
    stats = tmp_path / "stats"
    stats.mkdir()
    for name in ("contact_sheet.png", "map_Home_001_1.png", "map_Home_002_1.png"):
        Image.new("RGB", (8, 8)).save(stats / name)
    page = build_report(outputs, tmp_path / "r", episodes=False, world_stats=stats)
    text = page.read_text()
    assert text.count("data:image/png;base64,") == 2 + 3  # Figs. 4 and 5, the sheet and two maps
    assert text.index("<h2>World</h2>") > text.index('id="table1"') and "Home_002_1: top-down map." in text
    markdown = (tmp_path / "r" / "report.md").read_text()
    assert "](world/contact_sheet.png)" in markdown and "](world/map_Home_002_1.png)" in markdown
    (stats / "contact_sheet.png").unlink()
    with pytest.raises(AvosError, match=f"{stats}: no contact_sheet.png"):
        build_report(outputs, tmp_path / "r2", episodes=False, world_stats=stats)
    assert not (tmp_path / "r2").exists()  # refused before anything is written


def test_bootstrap_intervals_by_hand():
    # d = (1, 1, 1, 0): a resample's mean is k/4 with k ~ Binomial(4, 3/4); P(k = 0) = 1/256 < 2.5% and
    # P(k <= 1) = 13/256 = 5.1% > 2.5%, so the 2.5th percentile is .25; P(k = 4) = 81/256 > 2.5%, so the 97.5th is 1
    assert paired_bootstrap(np.array([1, 1, 1, 0.0]), np.zeros(4)) == (0.25, 1.0)


def test_the_seeds_table_gives_every_seed_and_their_mean(tmp_path):
    seeds = {f"{OURS}/seed_{k}": [t < 10 + 5 * k for t in range(40)] for k in range(3)}
    wins = {OURS: seeds[f"{OURS}/seed_1"], **seeds, "random": [t < 3 for t in range(40)]}
    build_report([search_output(tmp_path / "eval", wins)], tmp_path / "r", episodes=False)
    text = (tmp_path / "r" / "report.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| Table I · New object arrangement"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:5] == [".375", ".250", ".375", ".500"]  # kept, seeds 0, 1, 2
    assert cells[5].startswith(".375 (")  # the mean, with its interval
    lo, hi = (float("0" + x) for x in re.findall(r"\.\d+", cells[5])[1:])
    assert lo < 0.375 < hi
    # the seeds stay out of Table I and the verdict: the kept agent is "Ours"
    table_one = text[text.index("**Table I.") : text.index("**Table II") if "**Table II" in text else None]
    assert "seed_" not in table_one and "seed_" not in "\n".join(verdict_lines(text))
    inputs = next(line for line in text.splitlines() if line.startswith("| search |"))
    assert "Ours (seed 0), Ours (seed 1), Ours (seed 2)" in inputs and inputs.rstrip(" |").endswith("runs/gt")
    # the verdict adds the mean over seeds against the baseline, paired on the same tasks: seed means .25 to .50
    # (t with 2 degrees of freedom) leave +.300 unclear, where the kept seed alone is clearly better
    success = np.array([wins[m] for m in seeds], dtype=float)
    lo, hi = paired_seeds_interval(success, np.array(wins["random"], dtype=float))
    line = next(x for x in verdict_lines(text) if "over 3 seeds" in x)
    assert line == (f"  - New object arrangement · Ground truth: Ours over 3 seeds .375 vs Random .075, +.300 (95% "
                    f"interval {fmt_signed(lo)} to {fmt_signed(hi)}, Student-t over 3 seeds × the same 40 tasks): "
                    "no clear difference; probability of improvement .650.")  # fmt: skip
    assert lo < 0 < 0.3 < hi
    summary = "\n".join(verdict_lines(text))
    assert "the agent is better than the best baseline in 1" in summary
    assert "Its mean over seeds is better than the best baseline in 0, worse in 0, not clearly different in 1" in (
        summary
    )


def test_the_seeds_table_gives_fig5s_share_successful_of_the_tasks_starting_low(tmp_path):
    # 20 tasks start below 0.5 confidence, 10 above (every seed succeeds there: Fig. 5 leaves them out);
    # seed k succeeds on the first 5 + 5k of the low ones
    outcomes = {f"{OURS}/seed_{k}": [(t < 5 + 5 * k, 0.2) for t in range(20)] + [(True, 0.8)] * 10 for k in range(3)}
    outcomes = {OURS: outcomes[f"{OURS}/seed_1"], **outcomes}
    rows = [{"task": t, "method": m, "success": won, **dict(zip(CONFIDENCE_COLUMNS, [c0] * 11, strict=True))}
            for m, tasks in outcomes.items() for t, (won, c0) in enumerate(tasks)]  # fmt: skip
    folder = write_output(tmp_path / "approach", "approaching", "gt", rows, summarize_approaching(rows, [*outcomes]))
    build_report([folder], tmp_path / "r", episodes=False)
    text = (tmp_path / "r" / "report.md").read_text()
    row = next(r for r in table_rows(text, "The agent over its seeds") if r[0].startswith("Fig. 5"))
    assert row[:5] == ["Fig. 5 · Ground truth · share successful", ".500", ".250", ".500", ".750"]
    assert row[5].startswith(".500 (")
    assert "## Verdict" not in text  # no baseline to compare with


def ablation_runs(root: Path) -> dict[str, list[bool]]:
    """Runs "base" and "aux" (two seeds each, kept seed 1) under ``root/runs``; method → success on 40 tasks."""
    wins = {}
    for name, validation, offset in (("base", [0.5, 0.7], 0), ("aux", [0.8, 0.6], 10)):
        run = root / "runs" / name
        (run / "seed_0").mkdir(parents=True)
        (run / "config.yaml").write_text(f"net: {{auxiliary: {str(name == 'aux').lower()}}}\n")
        seeds = [{"seed": k, "training_task_success": v} for k, v in enumerate(validation)]
        write_json_atomic(run / "summary.json", {"kept_seed": 1, "seeds": seeds})
        for k in range(2):  # seed k of run "aux" wins 10 + 5k + 10 of 40 tasks
            wins[f"ours:{run}/seed_{k}"] = [t < 10 + 5 * k + offset for t in range(40)]
        wins[f"ours:{run}"] = wins[f"ours:{run}/seed_1"]
    return wins


def test_the_ablation_table_sets_runs_side_by_side_with_validation_and_test(tmp_path):
    wins = ablation_runs(tmp_path)
    build_report([search_output(tmp_path / "eval", wins)], tmp_path / "r", episodes=False)
    rows = table_rows((tmp_path / "r" / "report.md").read_text(), "Ablation, Ground truth")
    assert [r[:3] for r in rows] == [
        [str(tmp_path / "runs" / "base"), "net.auxiliary=false", ".600 (.500 / .700)"],
        [str(tmp_path / "runs" / "aux"), "net.auxiliary=true", "**.700 (.800 / .600)**"],
    ]
    assert rows[0][3].startswith(".312 (") and rows[1][3].startswith("**.562 (")  # (10+15)/80, (20+25)/80
    # the seeds table names the run of each row
    seeds = table_rows((tmp_path / "r" / "report.md").read_text(), "The agent over its seeds")
    assert [r[:5] for r in seeds if r[0].startswith("Table I ")] == [
        ["Table I · New object arrangement · Ground truth", "Ours (base)", ".375", ".250", ".375"],
        ["Table I · New object arrangement · Ground truth", "Ours (aux)", ".625", ".500", ".625"],
    ]


def test_a_run_evaluated_by_its_seeds_alone_is_in_the_seeds_and_ablation_tables(tmp_path):
    # "base" with its kept agent and seeds in one evaluation, "aux" with only its seeds in another
    wins = ablation_runs(tmp_path)
    aux = f"ours:{tmp_path / 'runs' / 'aux'}"
    seeds_only = {m: won for m, won in wins.items() if m.startswith(f"{aux}/")}
    base = {m: won for m, won in wins.items() if not m.startswith(aux)}
    outputs = [search_output(tmp_path / "eval-base", base), search_output(tmp_path / "eval-aux", seeds_only)]
    build_report(outputs, tmp_path / "r", episodes=False)
    text = (tmp_path / "r" / "report.md").read_text()
    ablation = table_rows(text, "Ablation, Ground truth")
    assert [r[0] for r in ablation] == [str(tmp_path / "runs" / "base"), str(tmp_path / "runs" / "aux")]
    assert ablation[1][3].startswith("**.562 (")  # aux's seeds: (20 + 25) / 80
    seeds = table_rows(text, "The agent over its seeds")
    assert [r[1:5] for r in seeds if r[0].startswith("Table I ")] == [
        ["Ours (base)", ".375", ".250", ".375"],
        ["Ours (aux)", "–", ".500", ".625"],  # no kept agent evaluated: "–"
    ]
    # one evaluation of both runs' seeds names each seed's run in the inputs table
    build_report([search_output(tmp_path / "eval-both", wins)], tmp_path / "r2", episodes=False)
    inputs = next(line for line in (tmp_path / "r2" / "report.md").read_text().splitlines() if "| search |" in line)
    assert "Ours (base, seed 0), Ours (base, seed 1), Ours (aux, seed 0), Ours (aux, seed 1)" in inputs


def test_search_outcomes_tell_a_wrong_declaration_from_a_search_out_of_actions(tmp_path):
    ends = {OURS: ["found", "wrong", "out", "out"], "bayesian": ["found", "found", "found", "wrong"]}
    rows = [{"task": k, "repeat": 0, "method": m, "scenario": "test_apartment", "difficulty": "hard",
             "declared": end != "out", "success": end == "found", "steps": 9 if end != "out" else 125, "shortest": 5}
            for m, outcomes in ends.items() for k, end in enumerate(outcomes)]  # fmt: skip
    folder = write_output(tmp_path / "search", "search", "gt", rows, summarize_search(rows, list(ends)))
    build_report([folder], tmp_path / "report", episodes=False)
    body = table_rows((tmp_path / "report" / "report.md").read_text(), "How the search episodes end")
    assert body == [["New apartment", "Ours", ".250", ".250", ".500"], ["", "Bayesian", ".750", ".250", ".000"]]
