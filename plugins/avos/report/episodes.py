"""One search episode per method, replayed and drawn: a poster (its last frame: the declaration, when it
declared; a Fig. 3-style snapshot) and an animated GIF from its start.

An episode is replayed exactly as ``avos eval`` ran it (the same store, task, budget, baselines settings and
random generator ``default_rng([seed, task index, 0])``), so its frames show the CSV's first repeat of that
row; every frame is ``SearchEnv.render()`` (camera image with boxes, top-down map, product image).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.drawing.frames import gif_bytes, png_bytes, shrink, thin
from avos.env import EnvConfig, SearchEnv, Task
from avos.evaluation.methods import MethodFactory, make_method
from avos.evaluation.names import method_order
from avos.evaluation.runner import check_tasks
from avos.fileio import write_bytes_atomic
from avos.policy import parse_method
from avos.report.inputs import EvalOutput


@dataclass(frozen=True)
class EpisodeChoice:
    """Which episode to draw: task ``index`` (its row in the eval's task list) of ``store``, for ``methods``.

    ``factory`` builds a method's policy (by default the evaluation's, with ``baselines`` settings).
    """

    store: Path
    task: Task
    index: int
    methods: tuple[str, ...]
    seed: int = 0
    budget: int = 125
    baselines: dict | None = None
    factory: Callable | None = None


@dataclass
class Episode:
    """A replayed episode: its GIF's frames (at GIF size, at most :data:`~avos.drawing.frames.GIF_FRAMES`:
    :func:`~avos.drawing.frames.thin`), its last frame at full size (the poster; RGB uint8) and its outcome."""

    method: str
    frames: list[np.ndarray]
    last: np.ndarray
    steps: int
    declared: bool
    success: bool


def _first_repeats(output: EvalOutput) -> list[dict]:
    if output.rows is None:
        raise AvosError(f"{output.folder}: no episodes.csv to choose an episode from; rerun `avos eval`.")
    return [r for r in output.rows if r["repeat"] == 0]


def _task_key(row: dict) -> tuple:
    return row["task"], row["scan"], row["object"], row["start"]


def choose_episode(outputs: Sequence[EvalOutput]) -> EpisodeChoice:
    """The search task to draw, from ``avos eval`` outputs.

    The lead output is the first holding the agent (else the first); its task is the success of median length
    of its first method (the agent where it ran) among those starting without the target in view; failing
    that, among its successes; then among any method's successes; else among all its episodes. Other outputs
    on the same store and proposals whose CSV holds the same task at the same index add their methods, so
    every method's GIF shows the same task.

    Raises
    ------
    AvosError
        When there is no search output, the lead has no episodes.csv or its store is not on disk.
    """
    search = [o for o in outputs if o.protocol == "search"]
    if not search:
        raise AvosError("none of the inputs is an `avos eval` (search) output")
    lead = next((o for o in search if any(parse_method(m).is_agent for m in o.methods)), search[0])
    store = Path(lead.summary.store or "(none)")
    if not (store / "store.json").is_file():
        raise AvosError(f"{lead.folder / 'summary.json'}: its store {store} is not on disk")
    rows = _first_repeats(lead)
    if not rows:
        raise AvosError(f"{lead.csv}: no episodes; rerun `avos eval`.")
    first = next((m for m in method_order(lead.methods) if parse_method(m).is_agent), next(iter(lead.methods)))

    candidates = (
        [r for r in rows if r["method"] == first and r["success"] and r["first_in_view"] != 0],
        [r for r in rows if r["method"] == first and r["success"]],
        [r for r in rows if r["success"]],
        rows,
    )
    chosen = sorted(next(c for c in candidates if c), key=lambda r: (r["steps"], r["task"]))
    pick = chosen[(len(chosen) - 1) // 2]  # a typical episode: the median length
    methods = list(lead.methods)
    for o in search:
        if o is lead or o.proposals != lead.proposals or o.summary.store != lead.summary.store:
            continue
        if o.rows is not None and any(_task_key(r) == _task_key(pick) for r in _first_repeats(o)):
            methods += [m for m in o.methods if m not in methods]
    return EpisodeChoice(
        store=store,
        task=Task(pick["scan"], pick["object"], pick["start"]),
        index=pick["task"],
        methods=tuple(method_order(methods)),
        seed=lead.summary.seed,
        budget=lead.summary.budget,
        baselines=lead.summary.baselines_config,
    )


def _factory(choice: EpisodeChoice) -> tuple[Callable, list[str]]:
    """The policy factory of ``choice`` and notes: a summary's baselines settings that this version no longer
    reads fall back to the defaults (and the episode may then differ from the CSV's)."""
    if choice.factory is not None:
        return choice.factory, []
    if choice.baselines is None:
        return make_method, []
    from pydantic import ValidationError

    from avos.baselines import BaselinesConfig

    try:
        return MethodFactory(BaselinesConfig.model_validate(choice.baselines)), []
    except ValidationError as exc:
        key = ".".join(str(p) for p in exc.errors()[0]["loc"])
        note = (f"The evaluation's baselines settings do not fit this version (key '{key}'), so the baselines "
                "are drawn with the default settings and may differ from the CSV's episodes.")  # fmt: skip
        return make_method, [note]


def replay(
    choice: EpisodeChoice, on_progress: Callable[[int, int], None] | None = None
) -> tuple[list[Episode], list[str]]:
    """Replay ``choice``'s task with each of its methods, rendering every pose.

    Returns
    -------
    episodes, notes
        The episodes, and notes on what differs: methods that could not be built (a run folder no longer
        there, say), baselines settings replaced by the defaults.
    """
    tables = check_tasks(choice.store, [choice.task], "episode to draw")
    env = SearchEnv(
        tables, tasks=[choice.task], config=EnvConfig(budget=choice.budget, verify_checksums=False),
        render_mode="rgb_array",
    )  # fmt: skip
    factory, notes = _factory(choice)
    episodes = []
    for k, method in enumerate(choice.methods):
        try:
            policy = factory(method, tables)
        except AvosError as exc:
            notes.append(f"{method}: not drawn ({str(exc).rstrip('.')}).")
            continue
        obs, info = env.reset(options={"task": choice.task})
        policy.reset(info, np.random.default_rng([choice.seed, choice.index, 0]))
        frame = env.render()
        frames = [shrink(frame)]  # small at once, and thinned after each episode: full frames take ~1 GB
        while True:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            frame = env.render()
            frames.append(shrink(frame))
            if terminated or truncated:
                break
        outcome = (info["step"], bool(terminated), bool(info["is_success"]))
        episodes.append(Episode(method, thin(frames), frame, *outcome))
        if on_progress is not None:
            on_progress(k + 1, len(choice.methods))
    return episodes, notes


def write_episode_files(episodes: Sequence[Episode], out: Path) -> list[tuple[Path, Path]]:
    """Write each episode's poster (its last frame at full size) and GIF under ``out``.

    Returns
    -------
    list of (Path, Path)
        Per episode, ``episodes/<k>_<method>.png`` and ``episodes/<k>_<method>.gif``.
    """
    files = []
    for k, e in enumerate(episodes):
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in e.method)
        poster, gif = out / "episodes" / f"{k}_{safe}.png", out / "episodes" / f"{k}_{safe}.gif"
        write_bytes_atomic(poster, png_bytes(e.last))
        write_bytes_atomic(gif, gif_bytes(e.frames))
        files.append((poster, gif))
    return files
