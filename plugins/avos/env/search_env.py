"""``SearchEnv``: one active object search episode at a time over a feature store (docs/guides/task.md, "The task")."""

from __future__ import annotations

import operator
from collections.abc import Sequence
from typing import Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avos.dataset.instances import INSTANCE_NAMES, NUM_INSTANCES, TRAINING_OBJECTS
from avos.env.lookup import LookupTables, observation_lookup
from avos.env.rules import ACTION_NAMES, DECLARE, NUM_ACTIONS, EnvConfig, reward_code, reward_table
from avos.env.tables import SearchTables, observation_space
from avos.env.tasks import UNIFORMS_PER_TASK, Task, TrainingPool, resolve_tasks


def check_action(action) -> int:
    """The action as an int, or a ValueError naming it when it is not an integer in 0..6."""
    try:
        a = operator.index(action)
    except TypeError:
        flat = np.asarray(action).reshape(-1)
        if flat.size != 1 or not np.issubdtype(flat.dtype, np.integer):
            raise ValueError(f"action {action!r} is not one integer in 0..{NUM_ACTIONS - 1}.") from None
        a = int(flat[0])
    if not 0 <= a < NUM_ACTIONS:
        names = ", ".join(f"{i} {name}" for i, name in enumerate(ACTION_NAMES))
        raise ValueError(f"action {a} is outside 0..{NUM_ACTIONS - 1} ({names}).")
    return a


class SearchEnv(gym.Env):
    """Search for a target object in one AVD scan by moving on its pose graph, then declare it.

    Observation (Dict)
        ``objects`` float32 [33, 5]: per class (row = instance id - 1) is-target, centre x, centre y, size and
        confidence of the class's top box (-1, -1, -1, 0 without a box); is-target is 1 in the target's row.
        ``view`` float32 [D]: the whole image's embedding. ``crop`` float32 [D]: the embedding of the target
        class's top-box crop, zeros without a box (both float16 with ``config.embedding_dtype="float16"``).
        ``allowed`` float32 [7]: 1 where the action's move exists.
    Actions (Discrete 7)
        0 declare, 1 forward, 2 backward, 3 left, 4 right, 5 rotate_ccw, 6 rotate_cw.
    Rewards (each later rule overrides the earlier; constants in :class:`~avos.env.rules.Rewards`)
        -2 per action; a move entering a declarable pose +10, leaving one -10, between two 0; a move that does
        not exist -5 (the robot stays); declare +50 in a declarable pose, else -50.
    Starting state
        Training (no ``tasks``): each reset draws a scan of ``split``, a target among ``objects`` present in it
        (in view somewhere in the scan) and a start image uniformly, from ``self.np_random``. Evaluation: the
        next task of ``tasks`` (scan, target, start image). Every episode starts with no move made.
    Episode end
        ``terminated`` on any declaration, ``truncated`` after ``config.budget`` (125) actions.
    Info
        ``scan``, ``target``, ``image``, ``step``, ``declarable``, ``target_in_view`` (a ground-truth box of
        the target's group is in the image), ``shortest_path`` (fewest actions to a correct declaration from
        the start, moves + 1; -1 when no declarable pose is reachable); on the last step ``is_success``; on a
        declaration ``declared_box`` (the target class's top box, xmin, ymin, xmax, ymax; -1 without one).

    Parameters
    ----------
    tables
        The feature store's tables, from :func:`~avos.env.load_tables` (share them between environments);
        they must hold the scans of ``split`` or of ``tasks``.
    split
        Without ``tasks``: the split whose scans training draws use (see :mod:`avos.env.tasks`).
    tasks
        Evaluation: the tasks to run, one per reset, in order (cycling); ``reset(seed=...)`` restarts at the
        first. ``reset(options={"task": Task(...)})`` runs one given task in either mode.
    objects
        The objects training draws choose targets from (default: the training objects).
    config
        Budget, reward constants and the store settings expected.
    render_mode
        ``None`` or ``"rgb_array"`` (see :mod:`avos.env.render`).
    observation
        ``"full"``, or ``"index"``: ``view`` and ``crop`` are int64 [1] rows of the embedding tables
        ``self.lookup`` (:mod:`avos.env.lookup`), as in :class:`~avos.env.SearchVecEnv`.

    Examples
    --------
    >>> import gymnasium as gym
    >>> from avos.env import load_tables
    >>> tables = load_tables("stores/small-ss", split="train")  # doctest: +SKIP
    >>> env = gym.make("avos/Search-v0", tables=tables)  # doctest: +SKIP
    >>> obs, info = env.reset(seed=0)  # doctest: +SKIP

    Version history
    ---------------
    v0: the first version (the observation, actions, rewards and episode ends above).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        tables: SearchTables,
        split: str = "train",
        tasks: Sequence[Task] | None = None,
        objects: Sequence[str] = TRAINING_OBJECTS,
        config: EnvConfig | None = None,
        render_mode: str | None = None,
        observation: Literal["full", "index"] = "full",
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported; use None or 'rgb_array'.")
        self.config = config or EnvConfig()
        self.render_mode = render_mode
        self.tasks = list(tasks) if tasks is not None else None
        self.tables = tables
        tables.check_settings(self.config)
        if self.tasks is not None:
            self._task_starts, self._task_rows = resolve_tasks(self.tables, self.tasks)
            self._pool = None
        else:
            self._pool = TrainingPool.build(tables, tables.split_scans(split), objects)
        self.lookup: LookupTables | None
        self.lookup, rows = observation_lookup(self.tables, observation)
        self.observation_space = observation_space(self.tables.embedding_dim, self.config.embedding_dtype, rows)
        self._embedding_dtype = np.dtype(self.config.embedding_dtype)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._rewards = reward_table(self.config.rewards).tolist()
        self._next_task = 0
        self._image = -1  # no episode until reset()
        self._done = True
        self._renderer = None

    # -- episode -----------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        task = (options or {}).get("task")
        if task is not None:
            starts, rows = resolve_tasks(self.tables, [task])
            start, row = int(starts[0]), int(rows[0])
        elif self.tasks is not None:
            if seed is not None:
                self._next_task = 0
            k = self._next_task % len(self.tasks)
            start, row = int(self._task_starts[k]), int(self._task_rows[k])
            self._next_task += 1
        else:
            starts, rows = self._pool.sample(self.tables, self.np_random.random((1, UNIFORMS_PER_TASK)))
            start, row = int(starts[0]), int(rows[0])
        self._image, self._row, self._steps, self._done, self._declared = start, row, 0, False, False
        # the visibility flag belongs to the pose, so a new episode starts from its own start pose
        self._declarable = bool(self.tables.declarable[start * NUM_INSTANCES + row])
        self._shortest = self.tables.shortest_path(start, row)
        self._visited = [start]
        return self._observation(), self._info()

    def step(self, action):
        a = check_action(action)
        if self._done:
            raise RuntimeError("SearchEnv.step() called after the episode ended (or before reset()); call reset().")
        t = self.tables
        k = self._image * NUM_ACTIONS + a
        legal = bool(t.legal[k])
        image = int(t.next_pose[k])
        was = self._declarable
        now = bool(t.declarable[image * NUM_INSTANCES + self._row])
        reward = self._rewards[reward_code(a == DECLARE, legal, was, now)]
        self._image, self._declarable = image, now
        self._steps += 1
        terminated = a == DECLARE
        truncated = not terminated and self._steps >= self.config.budget
        self._done, self._declared = terminated or truncated, terminated
        if self.render_mode is not None:
            self._visited.append(image)
        info = self._info()
        if terminated:
            info["declared_box"] = t.top_boxes[image, self._row].copy()
        if self._done:
            info["is_success"] = terminated and was
        return self._observation(), reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """Bool [7]: the actions whose move exists at the current pose (declare always)."""
        return self.tables.legal[self._image * NUM_ACTIONS : (self._image + 1) * NUM_ACTIONS].copy()

    def _observation(self) -> dict[str, np.ndarray]:
        t, i, row = self.tables, self._image, self._row
        objects = t.objects[i].copy()
        objects[row, 0] = 1.0
        flat = i * NUM_INSTANCES + row
        if self.lookup is not None:
            view, crop = self.lookup.view_rows[i : i + 1].copy(), self.lookup.crop_rows[flat : flat + 1].copy()
        else:
            view, crop = (
                t.view[i].astype(self._embedding_dtype),
                t.crops[t.crop_row[flat]].astype(self._embedding_dtype),
            )
        return {"objects": objects, "view": view, "crop": crop, "allowed": t.allowed[i].copy()}

    def _info(self) -> dict:
        t, i = self.tables, self._image
        return {
            "scan": t.scans[t.scan_of[i]],
            "target": INSTANCE_NAMES[self._row],
            "image": t.image_name(i),
            "step": self._steps,
            "declarable": self._declarable,
            "target_in_view": bool(t.in_view[i * NUM_INSTANCES + self._row]),
            "shortest_path": self._shortest,
        }

    # -- rendering ---------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("SearchEnv.render() without render_mode: create the env with render_mode='rgb_array'.")
            return None
        if self._image < 0:
            raise RuntimeError("SearchEnv.render() before reset(); call reset() first.")
        if self._renderer is None:
            from avos.env.render import Renderer  # cv2 and the world reader load only when rendering

            self._renderer = Renderer(self.tables)
        info = self._info()
        lines = [
            f"target: {info['target']}",
            f"{info['scan']}  {info['image']}",
            f"step {self._steps} of {self.config.budget}",
            f"declarable: {info['declarable']}   target in view: {info['target_in_view']}",
        ]
        return self._renderer.frame(self._image, self._row, self._visited, self._declared, lines)
