"""`avos bench env` runs end to end on a small synthetic store and prints every case."""

from typer.testing import CliRunner

from avos_cli.main import app


def test_bench_env_prints_every_case():
    args = ["bench", "env", "--scans", "2", "--side", "3", "--dim", "8", "--steps", "400", "--repeats", "2"]
    result = CliRunner().invoke(app, [*args, "--episodes", "1,8", "--dtypes", "float32,float16"])
    assert result.exit_code == 0, result.output
    for dtype in ("float32", "float16"):
        rows = [line for line in result.output.splitlines() if line.startswith("│ Search") and dtype in line]
        assert len(rows) == 3  # SearchEnv, then the batched env at 1 and 8 episodes
    index = [line.split("│")[3].strip() for line in result.output.splitlines() if "│ index" in line]
    assert index == ["1", "8"]  # the batched env with index observations
    assert "machine:" in result.output
