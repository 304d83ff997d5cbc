"""The scripts in examples/ run as written, and the README shows the quickstart as it is in its file."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
QUICKSTART = ROOT / "examples" / "quickstart.py"


def readme_example() -> str:
    """The Python block of the README's "The library in one script" section."""
    section = (ROOT / "README.md").read_text().split("## The library in one script", 1)[1]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_readme_shows_the_quickstart_as_it_is_in_its_file():
    # the file's docstring (how to run it) is the README's sentence above the block
    body = QUICKSTART.read_text().split('"""', 2)[2].lstrip("\n")
    assert readme_example() == body


def test_the_quickstart_trains_pqn_and_evaluates_it_beside_a_baseline(tmp_path):
    out = tmp_path / "quickstart"
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(
        [sys.executable, str(QUICKSTART), str(out)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800
    )
    assert result.returncode == 0, result.stderr[-3000:]
    last = result.stdout.strip().splitlines()[-1]
    found = re.fullmatch(r"(\d+) test tasks: ours (\d\.\d{3}), random \+ threshold (\d\.\d{3})", last)
    assert found, last
    tasks = int(found.group(1))
    rows = list(csv.DictReader((out / "eval" / "episodes.csv").open()))
    assert len(rows) == 3 * tasks  # random + threshold runs each test task 3 times
    assert {r["scenario"] for r in rows} <= {"test_arrangement", "test_apartment"}
    summary = json.loads((out / "eval" / "summary.json").read_text())
    rate = summary["methods"]["random-threshold"]["all"]["success_rate"]
    assert f"{rate:.3f}" == found.group(3)


def test_a_long_scripts_stage_runs_once_and_logs_its_minutes(tmp_path):
    # examples/stages.sh: a finished stage leaves done/NAME and a rerun skips it; a failed one leaves nothing
    script = f"source {ROOT / 'examples' / 'stages.sh'}; mkdir -p done; "
    script += "stage a echo ran >> log; stage a echo ran >> log; stage b false || true"
    subprocess.run(["bash", "-c", script], cwd=tmp_path, check=True, timeout=60)
    assert (tmp_path / "log").read_text().count("ran") == 1
    assert re.fullmatch(r"== a: 0\.0 minutes\n", (tmp_path / "done" / "a").read_text())
    assert not (tmp_path / "done" / "b").exists()
