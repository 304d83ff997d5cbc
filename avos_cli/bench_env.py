"""`avos bench env`: steps per second of SearchEnv and SearchVecEnv (full and index observations) on a synthetic
in-memory store."""

from __future__ import annotations

import typer
from rich.table import Table

from avos_cli.console import console


def bench_env(
    episodes: str = typer.Option("1,64,1024", help="Comma-separated episode counts for the batched env."),
    dtypes: str = typer.Option("float32,float16", help="Comma-separated embedding observation dtypes."),
    index: bool = typer.Option(True, help="Also time the batched env with index observations (table rows)."),
    repeats: int = typer.Option(5, min=1, help="Timed repeats per case; the median is reported."),
    steps: int = typer.Option(20000, min=1, help="Episode-steps per repeat (at least 100 batched steps)."),
    scans: int = typer.Option(17, min=1, help="Scans in the synthetic store."),
    side: int = typer.Option(11, min=2, help="Grid side: side × side positions × 12 headings per scan."),
    dim: int = typer.Option(1280, min=1, help="Embedding width D (float16 in the store)."),
) -> None:
    """Median steps/s of SearchEnv and of the batched SearchVecEnv, uniform random actions, one thread."""
    import torch
    from avos.env.bench import bench_cases, machine
    from avos.env.synthetic import synthetic_tables

    torch.set_num_threads(1)
    try:
        sizes = [int(n) for n in episodes.split(",") if n.strip()]
    except ValueError:
        raise typer.BadParameter(
            f"{episodes!r}: give whole numbers such as 1,64,1024.", param_hint="--episodes"
        ) from None
    kinds = [d.strip() for d in dtypes.split(",") if d.strip()]
    if not set(kinds) <= {"float32", "float16"}:
        raise typer.BadParameter(f"{dtypes!r}: use float32, float16 or both.", param_hint="--dtypes")
    console.print(f"machine: {machine()}")
    with console.status("building the synthetic store"):
        tables = synthetic_tables(scans, side, dim)
    console.print(
        f"store: {len(tables.scans)} scans, {tables.num_images} images, D = {tables.embedding_dim} float16, "
        f"{len(tables.crops) - 1} crops; {repeats} repeats, uniform random actions over 7"
    )
    table = Table("environment", "observation", "episodes", "median steps/s", "per CPU-second", "all repeats")
    cases = bench_cases(tables, sizes, kinds, index, steps, repeats)
    for name, observation, n, rate in cases:
        row = [f"{rate.median:,.0f}", f"{rate.cpu_median:,.0f}", " ".join(f"{r:,.0f}" for r in rate.repeats)]
        table.add_row(name, observation, str(n), *row)
    console.print(table)
    console.print(
        "observation: the embeddings' dtype, or index (rows into the embedding tables, gathered by the network). "
        "memory-copy ceiling: steps/s if a step did nothing but copy that many full observations; no env "
        "returning such arrays can be faster on this machine."
    )


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    bench.command("env")(bench_env)
