"""The CLI's console: whole tables when the output goes to a file or a pipe."""

import io

from avos_cli.console import RULE_WIDTH, UNCUT_WIDTH, make_console, number_table


def test_tables_are_not_cut_in_a_file(monkeypatch):
    monkeypatch.delenv("COLUMNS", raising=False)
    out = io.StringIO()
    console = make_console(out)
    assert console.width == UNCUT_WIDTH and not console.is_terminal
    table = number_table("results", ("method", "success", "interval"))
    method = "ours:/a/rather/long/path/to/runs/small-world-selective-search/seed_0"
    table.add_row(method, "0.302", "0.000–0.110 (Student-t clipped to the range)")
    console.print(table)
    text = out.getvalue()
    assert method in text and "0.000–0.110 (Student-t clipped to the range)" in text
    assert "…" not in text and "\x1b[" not in text  # plain text, nothing cut
    assert max(len(line) for line in text.splitlines()) > 80


def test_columns_still_sets_the_width(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    assert make_console(io.StringIO()).width == 100


def test_section_lines_stay_short_in_a_file(monkeypatch):
    monkeypatch.delenv("COLUMNS", raising=False)
    out = io.StringIO()
    make_console(out).rule("stage 1/9: world")
    line = out.getvalue().rstrip("\n")
    assert "stage 1/9: world" in line and len(line) == RULE_WIDTH
