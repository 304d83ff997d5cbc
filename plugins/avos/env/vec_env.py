"""``SearchVecEnv``: many search episodes stepped at once by array indexing, as a stable-baselines3 VecEnv.

Every episode follows the rules of :class:`~avos.env.SearchEnv` exactly; a step is a handful of gathers from
the :class:`~avos.env.tables.SearchTables` and a reward lookup in :func:`~avos.env.rules.reward_table`.

Seeding rule: ``SearchVecEnv(tables, n, seed=s)`` (or ``venv.seed(s)`` before ``reset()``) gives episode slot
``i`` the generator ``gymnasium.utils.seeding.np_random(s + i)``, and every later episode of that slot draws
its task from the same generator. That is what ``SearchEnv(tables).reset(seed=s + i)`` followed by plain
``reset()`` calls does, so the trajectories equal those of ``DummyVecEnv([SearchEnv] * n)`` seeded with ``s``.
With a task list, slot ``i`` runs tasks ``i, i + n, i + 2n, ...`` and then again from ``i``, like
``SearchEnv(tables, tasks=tasks[i::n])``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv

from avos.dataset.instances import INSTANCE_NAMES, NUM_INSTANCES, TRAINING_OBJECTS
from avos.env.lookup import LookupTables, observation_lookup
from avos.env.rules import DECLARE, NUM_ACTIONS, EnvConfig, reward_code, reward_table
from avos.env.tables import SearchTables, observation_space
from avos.env.tasks import UNIFORMS_PER_TASK, Task, TrainingPool, resolve_tasks

UNIFORM_BLOCK = 64  # tasks' worth of uniforms drawn per generator call (the same stream as one call per task)
OBS_KEYS = ("objects", "view", "crop", "allowed")


class SearchVecEnv(VecEnv):
    """``n_envs`` search episodes at once, auto-resetting (stable-baselines3 ``VecEnv`` interface).

    Observations, actions, rewards and episode ends are those of :class:`~avos.env.SearchEnv`. A finished
    episode's slot restarts at once: the step returns the new episode's first observation and puts the last
    one in ``infos[i]["terminal_observation"]``, with the final ``SearchEnv`` info (``is_success``,
    ``shortest_path``, ...) and ``"TimeLimit.truncated"``. Other slots' infos are empty unless
    ``step_info=True``, which fills every info as ``SearchEnv`` does (slower) and keeps ``reset_infos``
    current at auto-resets too (otherwise they are set by ``reset()`` only).

    With ``observation="index"``, ``view`` and ``crop`` are int64 [1] row numbers into the embedding tables of
    ``self.lookup`` (:class:`~avos.env.lookup.LookupTables`; their ``.npy`` files are ``self.lookup.paths``),
    which :func:`~avos.env.lookup.expand_observation` turns back into the full observation; a network can
    gather the rows itself (``sb3_drqn``'s ``lookup_tables`` policy option), so that no step copies embeddings.

    Observation arrays are preallocated buffers, alternating between two sets: the arrays a step returns stay
    valid through the next step and are overwritten by the one after. Copy what you keep longer, or pass
    ``copy_obs=True``.

    Parameters
    ----------
    tables, split, tasks, objects, config
        As for :class:`~avos.env.SearchEnv`.
    n_envs
        Number of episodes stepped together.
    seed
        Seeds slot ``i`` with ``seed + i`` at the first ``reset()`` (see the module docstring).
    step_info
        Fill every slot's info on every step, not only at episode ends.
    copy_obs
        Return fresh observation arrays on every step instead of the alternating buffers.
    observation
        ``"full"`` (embeddings) or ``"index"`` (embedding table rows, see above).
    """

    def __init__(
        self,
        tables: SearchTables,
        n_envs: int,
        split: str = "train",
        tasks: Sequence[Task] | None = None,
        objects: Sequence[str] = TRAINING_OBJECTS,
        config: EnvConfig | None = None,
        seed: int | None = None,
        step_info: bool = False,
        copy_obs: bool = False,
        observation: Literal["full", "index"] = "full",
    ):
        if n_envs < 1:
            raise ValueError(f"n_envs must be at least 1, not {n_envs}.")
        self.config = config or EnvConfig()
        self.render_mode = None
        self.tasks = list(tasks) if tasks is not None else None
        self.tables = t = tables
        tables.check_settings(self.config)
        if self.tasks is not None:
            if n_envs > len(self.tasks):
                raise ValueError(f"{len(self.tasks)} tasks cannot fill {n_envs} episode slots; use fewer.")
            self._task_starts, self._task_rows = resolve_tasks(t, self.tasks)
            self._task_round = np.zeros(n_envs, dtype=np.int64)
            self._tasks_per_slot = np.array([len(self.tasks[i::n_envs]) for i in range(n_envs)])
        else:
            self._pool = TrainingPool.build(t, t.split_scans(split), objects)
            self._generators: list[np.random.Generator | None] = [None] * n_envs
            self._uniforms = np.zeros((n_envs, UNIFORM_BLOCK, UNIFORMS_PER_TASK))
            self._cursor = np.full(n_envs, UNIFORM_BLOCK, dtype=np.int64)  # UNIFORM_BLOCK: block used up
        self.lookup: LookupTables | None
        self.lookup, rows = observation_lookup(t, observation)
        dtype = self.config.embedding_dtype
        space = observation_space(t.embedding_dim, dtype, rows)
        super().__init__(n_envs, space, spaces.Discrete(NUM_ACTIONS))
        self._cast = dtype != "float16"  # else the gathered float16 rows are the observation
        self.step_info, self.copy_obs = step_info, copy_obs
        self._rewards = reward_table(self.config.rewards)
        self._all = np.arange(n_envs)
        # episode state, updated in place (the torch views below alias ``_image``)
        self._image = np.zeros(n_envs, dtype=np.int64)
        self._start = np.zeros(n_envs, dtype=np.int64)
        self._row = np.zeros(n_envs, dtype=np.int64)
        self._steps = np.zeros(n_envs, dtype=np.int64)
        self._declarable = np.zeros(n_envs, dtype=bool)
        self._flat = np.zeros(n_envs, dtype=np.int64)  # image * 33 + target row
        self._crop_rows = np.zeros(n_envs, dtype=np.int64)
        self._actions = np.zeros(n_envs, dtype=np.int64)
        # torch casts float16 to float32 several times faster than NumPy; all views share NumPy memory
        self._view16 = torch.from_numpy(t.view)
        self._crops16 = torch.from_numpy(t.crops)
        self._image_t = torch.from_numpy(self._image)
        self._crop_rows_t = torch.from_numpy(self._crop_rows)
        dim = t.embedding_dim
        self._stage16 = torch.empty((n_envs, dim), dtype=torch.float16)
        self._buffers = [self._new_obs(n_envs) for _ in range(2)]
        self._which = 0
        if seed is not None:
            self.seed(seed)

    def _new_obs(self, n: int) -> dict[str, np.ndarray]:
        index = self.lookup is not None
        width, dtype = (1, np.int64) if index else (self.tables.embedding_dim, self.config.embedding_dtype)
        return {
            "objects": np.zeros((n, NUM_INSTANCES, 5), np.float32),
            "view": np.zeros((n, width), dtype),
            "crop": np.zeros((n, width), dtype),
            "allowed": np.zeros((n, NUM_ACTIONS), np.float32),
        }

    # -- VecEnv interface -------------------------------------------------------------------------------
    def reset(self):
        seeds = self._seeds
        if self.tasks is not None:
            if any(s is not None for s in seeds):
                self._task_round[:] = 0
        else:
            for i, s in enumerate(seeds):
                if s is not None or self._generators[i] is None:
                    self._generators[i] = seeding.np_random(s)[0]
                    self._cursor[i] = UNIFORM_BLOCK
        self._reset_seeds()
        self._reset_options()
        self._start_episodes(self._all)
        self.reset_infos = self._infos(self._all)
        return self._output(self._observe())

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions).reshape(-1)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions must be {self.num_envs} integers in 0..{NUM_ACTIONS - 1}, got {actions.dtype} "
                f"{actions.shape}."
            )
        if actions.min() < 0 or actions.max() >= NUM_ACTIONS:
            bad = int(np.flatnonzero((actions < 0) | (actions >= NUM_ACTIONS))[0])
            raise ValueError(f"action {actions[bad]} of episode slot {bad} is outside 0..{NUM_ACTIONS - 1}.")
        self._actions[:] = actions

    def step_wait(self):
        t, a = self.tables, self._actions
        k = self._image * NUM_ACTIONS + a
        image = t.next_pose[k]
        now = t.declarable[image * NUM_INSTANCES + self._row]
        declare = a == DECLARE
        legal = t.legal[k]
        rewards = self._rewards[reward_code(declare, legal, self._declarable, now)]
        success = declare & self._declarable
        self._image[:] = image
        self._declarable[:] = now
        self._steps += 1
        truncated = (self._steps >= self.config.budget) & ~declare
        dones = declare | truncated
        if self.step_info:
            infos = self._infos(self._all)
            for info, cut in zip(infos, truncated.tolist(), strict=True):
                info["TimeLimit.truncated"] = cut
        else:
            infos = [{} for _ in range(self.num_envs)]
        if dones.any():
            ended = np.flatnonzero(dones)
            # a slot that did not move (declared, or bumped into a wall) still shows last step's observation
            previous = self._buffers[self._which ^ 1]
            final = {key: previous[key][ended] for key in OBS_KEYS}
            moved = np.flatnonzero(~declare[ended] & legal[ended])
            if moved.size:
                for key, rows in self._gather(ended[moved]).items():
                    final[key][moved] = rows
            self._finish_episodes(ended, declare, success, truncated, infos, final)
        return self._output(self._observe()), rewards, dones, infos

    @property
    def poses(self) -> np.ndarray:
        """Int64 [n_envs]: each slot's current image, a global index into ``self.tables`` (read-only view)."""
        view = self._image.view()
        view.flags.writeable = False
        return view

    @property
    def target_rows(self) -> np.ndarray:
        """Int64 [n_envs]: each slot's target, as its row of the ``objects`` matrix (read-only view)."""
        view = self._row.view()
        view.flags.writeable = False
        return view

    def action_masks(self) -> np.ndarray:
        """Bool [n_envs, 7]: the actions whose move exists in each slot's current pose."""
        return self.tables.legal.reshape(-1, NUM_ACTIONS)[self._image]

    def close(self) -> None:
        """Nothing to release: the tables are plain arrays."""

    def get_attr(self, attr_name: str, indices=None) -> list:
        """The env-wide attribute ``attr_name`` once per slot (all slots share one env object)."""
        return [getattr(self, attr_name)] * len(self._slots(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        """Set an env-wide attribute; only for all slots at once, since they share one env object."""
        if len(self._slots(indices)) != self.num_envs:
            raise ValueError(f"SearchVecEnv.set_attr({attr_name!r}) applies to all slots at once, not to some.")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Per-slot results of ``action_masks`` (the one per-episode method, for maskable algorithms)."""
        if method_name != "action_masks":
            raise AttributeError(f"SearchVecEnv has no per-episode method {method_name!r}; it has action_masks.")
        masks = self.action_masks()
        return [masks[i] for i in self._slots(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._slots(indices))

    def _slots(self, indices) -> list[int]:
        return list(self._get_indices(indices))

    # -- episodes --------------------------------------------------------------------------------------
    def _start_episodes(self, slots: np.ndarray) -> None:
        """Begin a new episode in each of ``slots``: draw (or take the next) task."""
        t = self.tables
        if self.tasks is not None:
            k = slots + self.num_envs * (self._task_round[slots] % self._tasks_per_slot[slots])
            self._task_round[slots] += 1
            starts, rows = self._task_starts[k], self._task_rows[k]
        else:
            starts, rows = self._pool.sample(t, self._draw_uniforms(slots))
        self._image[slots] = starts
        self._start[slots] = starts
        self._row[slots] = rows
        self._steps[slots] = 0
        self._declarable[slots] = t.declarable[starts * NUM_INSTANCES + rows]

    def _draw_uniforms(self, slots: np.ndarray) -> np.ndarray:
        """The next task's uniforms [len(slots), 3] from each slot's generator, drawn in blocks."""
        for i in slots[self._cursor[slots] >= UNIFORM_BLOCK].tolist():
            self._uniforms[i] = self._generators[i].random((UNIFORM_BLOCK, UNIFORMS_PER_TASK))
            self._cursor[i] = 0
        uniforms = self._uniforms[slots, self._cursor[slots]]
        self._cursor[slots] += 1
        return uniforms

    def _observe(self) -> dict[str, np.ndarray]:
        """Every slot's observation, written into the next buffer set."""
        t = self.tables
        obs = self._buffers[self._which]
        self._which ^= 1
        np.take(t.objects, self._image, axis=0, out=obs["objects"], mode="clip")
        obs["objects"][self._all, self._row, 0] = 1.0
        np.take(t.allowed, self._image, axis=0, out=obs["allowed"], mode="clip")
        np.multiply(self._image, NUM_INSTANCES, out=self._flat)
        self._flat += self._row
        if self.lookup is not None:
            np.take(self.lookup.view_rows, self._image, out=obs["view"][:, 0], mode="clip")
            np.take(self.lookup.crop_rows, self._flat, out=obs["crop"][:, 0], mode="clip")
            return obs
        np.take(t.crop_row, self._flat, out=self._crop_rows, mode="clip")
        for table, index, key in (
            (self._view16, self._image_t, "view"),
            (self._crops16, self._crop_rows_t, "crop"),
        ):
            if self._cast:
                torch.index_select(table, 0, index, out=self._stage16)
                torch.from_numpy(obs[key]).copy_(self._stage16)
            else:
                torch.index_select(table, 0, index, out=torch.from_numpy(obs[key]))
        return obs

    def _output(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {key: value.copy() for key, value in obs.items()} if self.copy_obs else obs

    def _gather(self, slots: np.ndarray) -> dict[str, np.ndarray]:
        """Fresh observation arrays of ``slots``."""
        t = self.tables
        image, rows = self._image[slots], self._row[slots]
        objects = t.objects[image]
        objects[np.arange(len(slots)), rows, 0] = 1.0
        flat = image * NUM_INSTANCES + rows
        if self.lookup is not None:
            view, crop = self.lookup.view_rows[image, None], self.lookup.crop_rows[flat, None]
        else:
            view, crop = self._embeddings(self._view16, image), self._embeddings(self._crops16, t.crop_row[flat])
        return {"objects": objects, "view": view, "crop": crop, "allowed": t.allowed[image]}

    def _embeddings(self, table: torch.Tensor, rows: np.ndarray) -> np.ndarray:
        """Fresh rows of an embedding table in the observation dtype."""
        gathered = torch.index_select(table, 0, torch.from_numpy(rows))
        return (gathered.float() if self._cast else gathered).numpy()

    def _infos(self, slots: np.ndarray) -> list[dict]:
        """The slots' infos, as :class:`~avos.env.SearchEnv` gives them."""
        t = self.tables
        image, row = self._image[slots], self._row[slots]
        flat = image * NUM_INSTANCES + row
        names, scans = t.flat_image_names, t.scans
        return [
            {
                "scan": scans[s],
                "target": INSTANCE_NAMES[r],
                "image": names[i],
                "step": k,
                "declarable": d,
                "target_in_view": v,
                "shortest_path": p,
            }
            for i, s, r, k, d, v, p in zip(
                image.tolist(),
                t.scan_of[image].tolist(),
                row.tolist(),
                self._steps[slots].tolist(),
                self._declarable[slots].tolist(),
                t.in_view[flat].tolist(),
                t.shortest[self._start[slots] * NUM_INSTANCES + row].tolist(),
                strict=True,
            )
        ]

    def _finish_episodes(self, ended, declare, success, truncated, infos: list[dict], final: dict) -> None:
        """Complete the ended slots' infos (final info, terminal observation), then start new episodes."""
        slots = ended.tolist()
        boxes = self.tables.top_boxes[self._image[ended], self._row[ended]]
        finals = [infos[i] for i in slots] if self.step_info else self._infos(ended)
        flags = (declare[ended].tolist(), success[ended].tolist(), truncated[ended].tolist())
        rows = [list(final[key]) for key in OBS_KEYS]  # row views, made in one C loop per key
        for i, info, declared, ok, cut, objects, view, crop, allowed, box in zip(
            slots, finals, *flags, *rows, list(boxes), strict=True
        ):
            if declared:
                info["declared_box"] = box
            info["is_success"] = ok
            info["terminal_observation"] = {"objects": objects, "view": view, "crop": crop, "allowed": allowed}
            info["TimeLimit.truncated"] = cut
            infos[i] = info
        self._start_episodes(ended)
        if self.step_info:
            for i, info in zip(slots, self._infos(ended), strict=True):
                self.reset_infos[i] = info
