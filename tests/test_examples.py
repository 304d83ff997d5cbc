"""The scripts in examples/ run as written, and the README shows the quickstart as it is in its file."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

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


STUB_AVOS = r"""#!/usr/bin/env bash
# records each call; makes the files the scripts read back (a tuning's baselines.yaml, tasks.csv and tuning.json,
# whose choice is $STUB_CHOSEN; task lists)
echo "avos $*" >> "$STUB_LOG"
out=""; prev=""
for arg in "$@"; do [ "$prev" = --out ] && out=$arg; prev=$arg; done
case $1 in
  choose) echo "Chosen: $2 (stub)" >&2 ;;
  make-world) mkdir -p "$out" && echo '{"train": [], "test": []}' > "$out/splits.json" ;;
  make-tasks) mkdir -p "$(dirname "$out")" && touch "$out" ;;
  tune-threshold) mkdir -p "$out" && touch "$out/baselines.yaml" "$out/tasks.csv" &&
    echo "{\"chosen\": ${STUB_CHOSEN:-0}}" > "$out/tuning.json" ;;
  *) [ -z "$out" ] || mkdir -p "$out" ;;
esac
"""


def run_with_stub_avos(script: str, tmp_path: Path, chosen: float = 0.0, folders: tuple[str, ...] = ()) -> list[str]:
    """The avos commands SCRIPT runs, in order, with a stub avos that only records them (every tuning choosing
    ``chosen``), in a folder that holds ``folders``."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "avos").write_text(STUB_AVOS)
    (bin_dir / "avos").chmod(0o755)
    (bin_dir / "python").symlink_to(sys.executable)
    log = tmp_path / "calls.log"
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "STUB_LOG": str(log), "CONFIGS": "configs"}
    env["STUB_CHOSEN"] = str(chosen)
    work = tmp_path / "work"
    work.mkdir()
    for folder in folders:
        (work / folder).mkdir(parents=True)
    result = subprocess.run(
        ["bash", str(ROOT / "examples" / script)], cwd=work, env=env, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return log.read_text().splitlines()


@pytest.mark.parametrize(
    "script",
    ["ablation-wrong-declarations.sh", "scaling-selective-search.sh", "scaling-gt-budget.sh", "demo-gt-budget.sh"],
)
def test_a_curve_script_records_its_choice_and_tunes_a_store_before_any_test_task(script, tmp_path):
    calls = run_with_stub_avos(script, tmp_path)
    on_test = on_test_tasks(calls)
    choices = [i for i, call in enumerate(calls) if call.startswith("avos choose")]
    assert on_test and choices
    assert max(choices) < min(on_test)
    assert_tuned_on_their_store(calls, on_test)


def assert_tuned_on_their_store(calls: list[str], on_test: list[int]) -> None:
    """Every test evaluation (a call index in ``on_test``) reads settings tuned earlier, on the validation tasks of
    the store it runs on."""
    for i in on_test:
        store = re.search(r"--store (\S+)", calls[i]).group(1)
        settings = re.search(r"--baselines-config (\S+)/baselines\.yaml", calls[i]).group(1)
        tuned = [c for c in calls[:i] if c.startswith("avos tune-threshold") and f"--out {settings} " in c + " "]
        assert tuned and f"--store {store} " in tuned[-1]


def on_test_tasks(calls: list[str]) -> list[int]:
    return [i for i, call in enumerate(calls) if re.search(r"--tasks tasks/(search|approach)\.csv", call)]


DEMO_FOLDERS = ("runs/gt", "runs/ss", "thresholds/ours-termination-gt", "thresholds/ours-termination-ss")


@pytest.mark.parametrize("chosen, tested", [(-2.5, False), (-40.0, True)])
def test_the_demos_margin_round_runs_test_tasks_only_for_a_new_candidate_validation_chose(chosen, tested, tmp_path):
    calls = run_with_stub_avos("demo-margins.sh", tmp_path, chosen, DEMO_FOLDERS)
    tunings = [c for c in calls if c.startswith("avos tune-threshold")]
    assert len(tunings) == 2 and all("--thresholds=-80,-60,-40,-30,-20," in c for c in tunings)
    on_test = on_test_tasks(calls)
    assert len(on_test) == (2 if tested else 0)
    assert_tuned_on_their_store(calls, on_test)


def test_the_demos_seed_round_tests_every_seed_with_settings_tuned_after_training(tmp_path):
    calls = run_with_stub_avos("demo-seeds.sh", tmp_path, folders=DEMO_FOLDERS)
    trained = [i for i, call in enumerate(calls) if call.startswith("avos train --resume")]
    on_test = on_test_tasks(calls)
    assert len(trained) == 2 and len(on_test) == 4
    assert max(trained) < min(on_test)
    assert all("ours:runs-seeds/" in calls[i] and "/seed_*" in calls[i] for i in on_test)
    assert_tuned_on_their_store(calls, on_test)
