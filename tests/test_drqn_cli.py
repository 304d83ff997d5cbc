"""`avos bench drqn-cartpole` end to end on a tiny budget, in this process and in workers."""

import pytest
from typer.testing import CliRunner

from avos_cli.main import app


@pytest.mark.parametrize("workers", ["1", "2"])
def test_bench_drqn_cartpole_prints_every_algorithm_for_each_seed(workers):
    args = ["bench", "drqn-cartpole", "--steps", "256", "--eval-every", "256", "--episodes", "2"]
    result = CliRunner().invoke(app, args + ["--seed", "0", "--seed", "1", "--workers", workers])
    assert result.exit_code == 0, result.output
    rows = [line.split("│") for line in result.output.splitlines() if line.startswith("│")]
    assert [(row[1].strip(), row[2].strip()) for row in rows if row[2].strip().isdigit()] == [
        (algorithm, seed) for seed in "01" for algorithm in ("drqn", "pqn", "recurrent_ppo")
    ]


def test_a_wall_clock_budget_stops_every_algorithm():
    args = ["bench", "drqn-cartpole", "--steps", "100000", "--eval-every", "50000", "--episodes", "1"]
    result = CliRunner().invoke(app, args + ["--seconds", "2", "--algorithm", "drqn", "--algorithm", "pqn"])
    assert result.exit_code == 0, result.output
    rows = [line.split("│") for line in result.output.splitlines() if line.startswith("│")]
    trained = {row[1].strip(): (int(row[3]), float(row[-2])) for row in rows if row[2].strip() == "0"}
    assert set(trained) == {"drqn", "pqn"}
    for steps, seconds in trained.values():
        assert steps < 100_000 and 2 <= seconds < 10  # stopped by the clock, not the step budget
