"""`avos bench drqn-cartpole` end to end on a tiny budget, in this process and in workers."""

import pytest
from typer.testing import CliRunner

from avos_cli.main import app


@pytest.mark.parametrize("workers", ["1", "2"])
def test_bench_drqn_cartpole_prints_both_algorithms_for_each_seed(workers):
    args = ["bench", "drqn-cartpole", "--steps", "256", "--eval-every", "256", "--episodes", "2"]
    result = CliRunner().invoke(app, args + ["--seed", "0", "--seed", "1", "--workers", workers])
    assert result.exit_code == 0, result.output
    rows = [line.split("│") for line in result.output.splitlines() if "│ 256" in line]
    assert [(row[1].strip(), row[2].strip()) for row in rows] == [
        ("drqn", "0"),
        ("recurrent_ppo", "0"),
        ("drqn", "1"),
        ("recurrent_ppo", "1"),
    ]
