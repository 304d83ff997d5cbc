"""The ``avos`` application itself: ``--version`` and what a command does on Ctrl-C."""

import os
import re
import signal
import subprocess
import sys
import time
from importlib.metadata import version

import pytest
import typer
from typer.testing import CliRunner

import avos_cli.world
from avos_cli.main import app


def test_a_command_stopped_by_ctrl_c_says_what_is_kept_and_exits_130(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(avos_cli.world, "make_world", interrupted)
    result = CliRunner().invoke(app, ["make-world", "--preset", "tiny", "--out", str(tmp_path / "w")])
    assert result.exit_code == 130
    assert "Stopped (Ctrl-C)" in result.output and "the scans already written are kept" in result.output


def test_version_comes_from_the_installed_package():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output == f"avos {version('avos')}\n"
    assert CliRunner().invoke(app, []).exit_code in (0, 2)  # no arguments still shows the help
    assert "Usage" in CliRunner().invoke(app, []).output


@pytest.mark.slow
def test_ctrl_c_in_make_world_stops_at_once_and_the_rerun_finishes(tmp_path):
    out = tmp_path / "w"
    command = [sys.executable, "-m", "avos_cli.main", "make-world", "--preset", "tiny", "--out", str(out)]
    command += ["--width", "96", "--height", "54", "--workers", "2"]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, start_new_session=True)
    while not list(out.glob(".Home_*.tmp")):  # scans being written
        assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    stopped = time.monotonic()
    assert process.wait(timeout=60) == 130 and time.monotonic() - stopped < 20
    assert "Stopped (Ctrl-C)" in process.stderr.read().decode()
    assert subprocess.run(command, capture_output=True).returncode == 0
    assert len(list(out.glob("Home_*"))) == 4 and not list(out.glob(".*.tmp"))


def _commands(command, path=()):
    for name, sub in getattr(command, "commands", {}).items():
        yield from _commands(sub, (*path, name))
    if not hasattr(command, "commands"):
        yield path, command


def test_no_help_text_is_swallowed_as_rich_markup():
    """Rich reads "[word ...]" in a help string as a markup tag and drops it from --help."""
    swallowed = [
        f"avos {' '.join(path)} {param.opts[0]}"
        for path, command in _commands(typer.main.get_command(app))
        for param in command.params
        if re.search(r"(?<!\\)\[[a-z/]", getattr(param, "help", None) or "")
    ]
    assert not swallowed, swallowed
