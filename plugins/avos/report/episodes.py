"""One search episode per method, replayed and drawn: a Fig. 3-style snapshot and an animated GIF.

An episode is replayed exactly as ``avos eval`` ran it (the same store, task, budget, baselines settings and
random generator ``default_rng([seed, task index, 0])``), so its frames show the CSV's first repeat of that
row; every frame is ``SearchEnv.render()`` (camera image with boxes, top-down map, product image).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from avos import AvosError
from avos.env import EnvConfig, SearchEnv, Task
from avos.evaluation.runner import check_tasks, make_method
from avos.fileio import write_bytes_atomic
from avos.report.inputs import EvalOutput

GIF_WIDTH = 480  # frames are halved (960 px wide) to keep the inlined page small
FRAME_MS, LAST_FRAME_MS = 300, 2000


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
    """A replayed episode: its frames (RGB uint8) and outcome."""

    method: str
    frames: list[np.ndarray]
    steps: int
    declared: bool
    success: bool


def choose_episode(output: EvalOutput) -> EpisodeChoice:
    """The search task to draw from an ``avos eval`` output: the shortest success of the first method (the
    agent where it ran) that starts without the target in view; failing that, any success; else the first task.

    Raises
    ------
    AvosError
        When the output has no episodes.csv or its store is not on disk.
    """
    if output.csv is None:
        raise AvosError(f"{output.folder}: no episodes.csv to choose an episode from; rerun `avos eval`.")
    store = Path(output.summary.get("store", ""))
    if not (store / "store.json").is_file():
        raise AvosError(f"{output.folder / 'summary.json'}: its store {store} is not on disk; give episodes a store.")
    with open(output.csv, newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.DictReader(fh) if r["repeat"] == "0"]
    if not rows:
        raise AvosError(f"{output.csv}: no episodes; rerun `avos eval`.")
    methods = list(output.methods)
    lead = next((m for m in methods if m.startswith("ours:")), methods[0])

    def success(r: dict) -> bool:
        return r["success"] == "True"

    candidates = (
        [r for r in rows if r["method"] == lead and success(r) and int(r["first_in_view"]) != 0],
        [r for r in rows if r["method"] == lead and success(r)],
        [r for r in rows if success(r)],
        rows,
    )
    pick = min(next(c for c in candidates if c), key=lambda r: (int(r["steps"]), int(r["task"])))
    return EpisodeChoice(
        store=store,
        task=Task(pick["scan"], pick["object"], pick["start"]),
        index=int(pick["task"]),
        methods=tuple(methods),
        seed=int(output.summary.get("seed", 0)),
        budget=int(output.summary.get("budget", 125)),
        baselines=output.summary.get("baselines_config"),
    )


def _factory(choice: EpisodeChoice) -> Callable:
    if choice.factory is not None:
        return choice.factory
    if choice.baselines is None:
        return make_method
    from avos.baselines import BaselinesConfig
    from avos.evaluation.runner import MethodFactory

    return MethodFactory(BaselinesConfig.model_validate(choice.baselines))


def replay(
    choice: EpisodeChoice, on_progress: Callable[[int, int], None] | None = None
) -> tuple[list[Episode], dict[str, str]]:
    """Replay ``choice``'s task with each of its methods, rendering every pose.

    Returns
    -------
    episodes, skipped
        The episodes, and for each method that could not be built (a run folder no longer there, say) why.
    """
    tables = check_tasks(choice.store, [choice.task], "episode to draw")
    env = SearchEnv(
        tables, tasks=[choice.task], config=EnvConfig(budget=choice.budget, verify_checksums=False),
        render_mode="rgb_array",
    )  # fmt: skip
    factory = _factory(choice)
    episodes, skipped = [], {}
    for k, method in enumerate(choice.methods):
        try:
            policy = factory(method, tables)
        except AvosError as exc:
            skipped[method] = str(exc)
            continue
        obs, info = env.reset(options={"task": choice.task})
        policy.reset(info, np.random.default_rng([choice.seed, choice.index, 0]))
        frames = [env.render()]
        while True:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            frames.append(env.render())
            if terminated or truncated:
                break
        episodes.append(Episode(method, frames, info["step"], bool(terminated), bool(info["is_success"])))
        if on_progress is not None:
            on_progress(k + 1, len(choice.methods))
    return episodes, skipped


def png_bytes(frame: np.ndarray) -> bytes:
    """An RGB frame as PNG."""
    buffer = io.BytesIO()
    Image.fromarray(frame).save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def gif_bytes(frames: Sequence[np.ndarray], width: int = GIF_WIDTH) -> bytes:
    """The frames as a looping GIF, ``width`` pixels wide, the last frame held longer."""
    h, w = frames[0].shape[:2]
    size = (width, round(h * width / w))
    images = [Image.fromarray(cv2.resize(f, size, interpolation=cv2.INTER_AREA)) for f in frames]
    buffer = io.BytesIO()
    durations = [FRAME_MS] * (len(images) - 1) + [LAST_FRAME_MS]
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0,
                   optimize=True)  # fmt: skip
    return buffer.getvalue()


def write_episode_files(episodes: Sequence[Episode], out: Path) -> tuple[Path, list[Path]]:
    """Write the snapshot (``fig3_snapshot.png``: the last frame of the first method's episode) and one GIF per
    method (``episodes/<k>_<method>.gif``) under ``out``; returns their paths."""
    snapshot = out / "fig3_snapshot.png"
    write_bytes_atomic(snapshot, png_bytes(episodes[0].frames[-1]))
    gifs = []
    for k, e in enumerate(episodes):
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in e.method)
        path = out / "episodes" / f"{k}_{safe}.gif"
        write_bytes_atomic(path, gif_bytes(e.frames))
        gifs.append(path)
    return snapshot, gifs
