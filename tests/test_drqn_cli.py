"""`avos bench drqn-cartpole` end to end on a tiny budget."""

from typer.testing import CliRunner

from avos_cli.main import app


def test_bench_drqn_cartpole_prints_both_algorithms():
    result = CliRunner().invoke(
        app, ["bench", "drqn-cartpole", "--steps", "256", "--eval-every", "256", "--episodes", "2"]
    )
    assert result.exit_code == 0, result.output
    rows = [line for line in result.output.splitlines() if "│ 0    │ 256" in line]
    assert [row.split("│")[1].strip() for row in rows] == ["drqn", "recurrent_ppo"]
