"""`avos bench env` runs end to end on a small synthetic store and prints every case."""

from typer.testing import CliRunner

from avos_cli.main import app


def test_bench_env_prints_every_case():
    result = CliRunner().invoke(
        app,
        [
            "bench",
            "env",
            "--scans",
            "2",
            "--side",
            "3",
            "--dim",
            "8",
            "--steps",
            "400",
            "--repeats",
            "2",
            "--episodes",
            "1,8",
        ],
    )
    assert result.exit_code == 0, result.output
    lines = [line for line in result.output.splitlines() if "SearchEnv" in line or "SearchVecEnv" in line]
    assert len(lines) == 3 and "machine:" in result.output
