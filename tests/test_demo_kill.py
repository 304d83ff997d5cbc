"""`avos demo` killed (SIGKILL) in three stages and run again ends with the report of an uninterrupted run.

Slow: four runs of `avos demo --fast` as separate processes (the CI end-to-end test checks rerun and resume in
process, without a kill).
"""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow

# Kill shortly after each of these stages has finished, i.e. while the next one runs.
KILL_AFTER = ["features-gt", "train-ss", "aic"]


def start_demo(out, world):
    command = [sys.executable, "-m", "avos_cli.main", "demo", "--fast", "--world", str(world), "--out", str(out)]
    command += ["--workers", "1"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def kill_after(proc, marker):
    while not marker.exists():
        assert proc.poll() is None, f"the demo ended before {marker.name}: {proc.stderr.read().decode()[-2000:]}"
        time.sleep(0.2)
    time.sleep(2.0)  # into the next stage
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def outputs(root):
    files = [root / "report" / "report.md", *sorted((root / "eval").glob("*/episodes.csv"))]
    return {str(f.relative_to(root)): f.read_bytes() for f in files}


def test_a_killed_demo_runs_again_to_the_same_report(tiny_world_path, tmp_path):
    out = tmp_path / "demo"  # both runs write to the same folder: the report names its inputs by path
    assert start_demo(out, tiny_world_path).wait(timeout=1200) == 0
    uninterrupted = outputs(out)
    shutil.rmtree(out)
    for stage in KILL_AFTER:
        kill_after(start_demo(out, tiny_world_path), out / "stages" / f"{stage}.done")
        assert not (out / "stages" / "report.done").exists()
    assert start_demo(out, tiny_world_path).wait(timeout=1200) == 0
    assert outputs(out) == uninterrupted
