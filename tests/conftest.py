"""Shared fixtures. Tests never reach the network (HF_HUB_OFFLINE=1 is set for every test)."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def tiny_world_path(tmp_path_factory):
    """A world written by ``avos make-world --preset tiny`` at 96×54 (made once per test session)."""
    from typer.testing import CliRunner

    from avos_cli.main import app

    out = tmp_path_factory.mktemp("world") / "tiny"
    args = ["make-world", "--preset", "tiny", "--out", str(out), "--seed", "0", "--width", "96", "--height", "54"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="session")
def tiny_world(tiny_world_path):
    """The tiny world, opened."""
    from avos.dataset import open_world

    return open_world(tiny_world_path)


@pytest.fixture
def legends(monkeypatch):
    """The legend texts of every figure :mod:`avos.drawing.plots` writes in the test (PNG name → texts); the
    figures are still written."""
    from pathlib import Path

    import avos.drawing.plots as plots

    found, save = {}, plots.save_figure

    def capture(fig, path):
        found[Path(path).name] = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
        save(fig, path)

    monkeypatch.setattr(plots, "save_figure", capture)
    return found
