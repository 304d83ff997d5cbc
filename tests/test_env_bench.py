"""`avos bench env`: its matrix of cases, and the command end to end on a small synthetic store."""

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


def test_bench_cases_time_every_env_observation_and_size_in_order():
    from avos.env.bench import bench_cases
    from avos.env.synthetic import synthetic_tables

    tables = synthetic_tables(2, 3, 8)
    cases = bench_cases(tables, [1, 4], ["float16"], index=True, steps=200, repeats=1)
    assert [(name, observation, n) for name, observation, n, _ in cases] == [
        ("SearchEnv", "float16", 1),
        ("SearchVecEnv", "float16", 1),
        ("SearchVecEnv", "float16", 4),
        ("memory-copy ceiling", "float16", 4),
        ("SearchVecEnv", "index", 1),
        ("SearchVecEnv", "index", 4),
    ]
    assert all(rate.median > 0 and len(rate.repeats) == 1 for *_, rate in cases)
    assert [c[:3] for c in bench_cases(tables, [], ["float32"], index=False, steps=50, repeats=1)] == [
        ("SearchEnv", "float32", 1)
    ]
