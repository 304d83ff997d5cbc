"""Training the agent on the search task (`avos train`): configs, validation, checkpoints, seeds.

The config's ``algorithm`` picks the learner: ``drqn`` (:class:`sb3_drqn.DRQN`, episode replay, the paper's) or
``pqn`` (:class:`sb3_drqn.PQN`, batched Q(λ) over hundreds of envs, no replay); both train the same recurrent
dueling Q-network. A run folder holds ``config.yaml`` (resolved), ``run.json`` (seeds, store, splits),
``model.zip`` (the kept agent), ``summary.json`` and one ``seed_K/`` folder per seed with its learning curve
(``curve.csv``, plotted in ``curve.png``), ``best.zip`` (best validation success), ``last.zip`` (+ ``replay.pkl``
for DRQN) to resume, and TensorBoard logs. Validation uses tasks of the store's held-out validation scans (its
training scans when it has none: ``run.json``'s ``validation`` records which); choosing checkpoints on test scans
would leak.
"""

from __future__ import annotations

import csv
import json
import shutil
import time
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Literal

import numpy as np
import torch as th
from pydantic import Field
from sb3_drqn import DRQN, PQN, PREVIOUS_ACTION_KEY, VecPreviousAction
from sb3_drqn.reference import ReferencePolicy, ReferencePQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv

from avos import AvosError
from avos.config import Strict, dump_config, load_config
from avos.dataset.splits import validation_of
from avos.drawing.plots import plot_learning_curve
from avos.env import EnvConfig, SearchVecEnv, Task, load_tables, load_validation_tables
from avos.env.inputs import AUXILIARY_KEY, TARGET_KEY, VISITED_KEY, VecAgentInputs
from avos.env.play import play_tasks
from avos.env.rules import DECLARE, NUM_ACTIONS
from avos.evaluation.tasks import validation_tasks
from avos.fileio import atomic_path, write_json_atomic, write_text_atomic
from avos.parallel import check_resources, progress_channel, run_units
from avos.store import open_store


class NetSettings(Strict):
    """The recurrent dueling Q-network (see :mod:`sb3_drqn.policies`)."""

    branches: dict[str, list[int]] = {"objects": [512, 512], "view": [512], "crop": [512]}
    row_mlp: dict[str, list[int]] = {}  # e.g. {objects: [64, 64]}: one MLP for all 33 rows, pooled (not the paper's)
    pre_lstm: list[int] = [1536]
    lstm_hidden: int = 1536
    lstm_layers: int = 3
    post_lstm: list[int] = []
    value: list[int] = [1024]
    advantage: list[int] = [1024]
    advantage_extra_key: str | None = "allowed"  # the reference code feeds the allowed actions here
    action_mask: bool = False  # mask impossible moves (the paper lets the agent learn them: -5)
    previous_action: bool = False  # feed the last action (one-hot) in as an input (not the paper's; R2D2 does)
    target_row: bool = False  # the target's row of the object matrix straight into the advantage stream too
    visited: bool = False  # which moves lead to poses visited this episode, visits here ("ours + visited")
    auxiliary: bool = False  # PQN: a head on the LSTM learns "declarable here?" and "how far?" (training labels)
    input_noise: dict[str, float] = {"objects": 0.1, "view": 0.05, "crop": 0.05}
    input_dropout: dict[str, float] = {"objects": 0.1, "view": 0.1, "crop": 0.1}
    layer_norm: bool = False  # a LayerNorm after every hidden layer (PQN's; not the paper's)


class DRQNSettings(Strict):
    """Learning settings, as :class:`sb3_drqn.DRQN` arguments (defaults: the paper's, docs/guides/task.md,
    "The network")."""

    learning_rate: float = 1e-5
    buffer_size: int = 7500
    min_episodes: int = 48
    batch_size: int = 16
    sampler: str = "tail"
    max_len: int = 30
    burn_in: int = 0
    stored_state: bool = False  # replay from the LSTM state stored while acting (R2D2), not from zeros
    success_fraction: float | None = 0.5
    gamma: float = 1.0
    train_freq: int = 25
    gradient_steps: int = 1
    target_update_interval: int = 200
    tau: float = 1.0
    n_steps: int = 1
    double_q: bool = False
    loss: str = "huber"
    max_grad_norm: float | None = 10.0
    exploration_initial_eps: float = 0.1
    exploration_final_eps: float = 0.001
    exploration_steps: int = 100_000


class PQNSettings(Strict):
    """Learning settings, as :class:`sb3_drqn.PQN` arguments (``learning_rate_decay`` makes the schedule)."""

    learning_rate: float = 3e-4
    learning_rate_decay: bool = True  # linearly to 0 over train.total_steps, as PQN does
    n_steps: int = Field(32, ge=1)
    n_epochs: int = Field(4, ge=1)
    n_minibatches: int = Field(4, ge=1)
    gamma: float = 0.99
    q_lambda: float = Field(0.65, ge=0.0, le=1.0)
    reward_scale: float = 1.0
    loss: str = "mse"
    max_grad_norm: float | None = 10.0
    exploration_initial_eps: float = 1.0
    exploration_final_eps: float = 0.01
    exploration_steps: int = 100_000
    auxiliary_coef: float = Field(1.0, ge=0.0)  # weight of the auxiliary head's error (with net.auxiliary)


class TrainSettings(Strict):
    """How long and how to train and validate."""

    total_steps: int = Field(2_000_000, ge=1)
    time_limit_minutes: float | None = None  # stop a seed after this long (the quick config's bound)
    n_envs: int = Field(16, ge=1)  # episodes stepped together
    observation: Literal["full", "index"] = "full"  # index: the env emits table rows, the network gathers them
    validation_tasks: int = Field(200, ge=1)  # tasks of the validation scans, fixed by train.seed (all seeds alike)
    validate_every: int = Field(50_000, ge=1)  # environment steps
    checkpoint_every: int = Field(50_000, ge=1)
    device: str = "auto"
    threads: int | None = Field(None, ge=1)  # torch CPU threads (None: torch's default); 1 lets two runs share 2 cores
    seed: int = 0


class TrainConfig(Strict):
    """Everything `avos train` needs; loaded from YAML (configs/*.yaml) with --set overrides."""

    algorithm: Literal["drqn", "pqn"] = "drqn"
    env: EnvConfig = EnvConfig()
    net: NetSettings = NetSettings()
    drqn: DRQNSettings = DRQNSettings()  # read when algorithm is drqn
    pqn: PQNSettings = PQNSettings()  # read when algorithm is pqn
    train: TrainSettings = TrainSettings()


#: The learners ``algorithm`` names.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"drqn": DRQN, "pqn": PQN}


#: NetSettings fields that are policy arguments or env wrappers, not ``net_arch`` sizes.
NOT_NET_ARCH = {"advantage_extra_key", "action_mask", "previous_action", "target_row", "visited", "auxiliary",
                "input_noise", "input_dropout", "layer_norm"}  # fmt: skip


def policy_kwargs(net: NetSettings) -> dict:
    """The recurrent dueling Q policy arguments of a network config."""
    return {
        "net_arch": net.model_dump(exclude=NOT_NET_ARCH),
        "advantage_extra_key": advantage_keys(net),
        "action_mask_key": "allowed" if net.action_mask else None,
        "input_noise": net.input_noise,
        "input_dropout": net.input_dropout,
        "layer_norm": net.layer_norm,
        "auxiliary_key": AUXILIARY_KEY if net.auxiliary else None,
    }


def advantage_keys(net: NetSettings) -> str | list[str] | None:
    """The observation keys fed straight into the advantage stream: ``advantage_extra_key``, and the target's row."""
    if not net.target_row:
        return net.advantage_extra_key
    return [k for k in (net.advantage_extra_key, TARGET_KEY) if k is not None]


def input_keys(net: NetSettings) -> set[str]:
    """The observation keys the network's wrappers add (:func:`agent_view`)."""
    flags = {PREVIOUS_ACTION_KEY: net.previous_action, TARGET_KEY: net.target_row, VISITED_KEY: net.visited,
             AUXILIARY_KEY: net.auxiliary}  # fmt: skip
    return {key for key, wanted in flags.items() if wanted}


def run_algorithm(run: Path) -> type[BaseAlgorithm]:
    """The learner class of a run folder, from its ``config.yaml`` (runs from before PQN, and folders without a
    config, are DRQN's)."""
    config = Path(run) / "config.yaml"
    return ALGORITHMS[load_config(TrainConfig, config).algorithm] if config.is_file() else DRQN


def observation_mode(model: BaseAlgorithm) -> str:
    """``"index"`` for a model that gathers embedding rows itself (lookup tables), else ``"full"``."""
    return "index" if model.policy.lookup_tables else "full"


def agent_view(env: SearchVecEnv, keys: Collection[str]) -> VecEnv:
    """The env as an agent that reads observation ``keys`` sees it: with the wrappers that add the previous action,
    the target's row, the visited poses and the auxiliary labels when ``keys`` holds theirs (the other keys are the
    env's own)."""
    added = {key: key in keys for key in (TARGET_KEY, VISITED_KEY, AUXILIARY_KEY)}
    if any(added.values()):
        env = VecAgentInputs(env, target=added[TARGET_KEY], visited=added[VISITED_KEY], auxiliary=added[AUXILIARY_KEY])
    return VecPreviousAction(env) if PREVIOUS_ACTION_KEY in keys else env


def declare_bias(model: BaseAlgorithm, margin: float) -> np.ndarray | None:
    """The Q-value offsets that make ``declare`` ``model``'s greedy action only when its Q-value beats every other
    action's by ``margin`` (in the env's reward units: a PQN model's Q-values are scaled by its ``reward_scale``;
    negative: declares more readily); None for 0, the plain argmax."""
    if margin == 0:
        return None
    bias = np.zeros(NUM_ACTIONS, np.float32)
    bias[DECLARE] = -margin * getattr(model, "reward_scale", 1.0)
    return bias


def greedy_policy(model: BaseAlgorithm, declare_margin: float = 0.0) -> Callable[[dict, np.ndarray], np.ndarray]:
    """``model``'s greedy actions on batches of observations, its recurrent state carried between calls;
    ``declare_margin`` as in :func:`declare_bias`."""
    state, bias = None, declare_bias(model, declare_margin)

    def act(obs: dict, starts: np.ndarray) -> np.ndarray:
        nonlocal state
        action, state = model.predict(obs, state, starts, deterministic=True, q_bias=bias)
        return action

    return act


def greedy_env(model: BaseAlgorithm, tables, tasks: list[Task], config: EnvConfig) -> VecEnv:
    """One slot per task, as ``model`` sees them (its observation mode and input wrappers)."""
    env = SearchVecEnv(tables, len(tasks), tasks=tasks, config=config, observation=observation_mode(model))
    return agent_view(env, model.observation_space.spaces)


def greedy_episodes(model: BaseAlgorithm, tables, tasks: list[Task], config: EnvConfig, confidence_steps: int = 0):
    """One greedy episode of ``model`` per task, all stepped together (one batched forward a step); the records
    of :func:`avos.env.play.play_tasks`."""
    return play_tasks(greedy_env(model, tables, tasks, config), greedy_policy(model), confidence_steps)


def success_rate(model: BaseAlgorithm, tables, tasks: list[Task], config: EnvConfig) -> float:
    """Greedy success rate of ``model`` on ``tasks`` (see :func:`greedy_episodes`)."""
    return float(np.mean([r["success"] for r in greedy_episodes(model, tables, tasks, config)]))


def waiting_for(model: BaseAlgorithm) -> str | None:
    """Why ``model`` has made no gradient step yet ("no update yet: waiting for ..."), or None once it has."""
    if getattr(model, "_n_updates", 0) > 0:
        return None
    if isinstance(model, DRQN):
        buffer = model.replay_buffer
        names = ["successful ", "unsuccessful "] if model.success_fraction is not None else [""]
        short = [
            f"{need - size} {name}episodes"
            for name, size, need in zip(names, buffer.sizes(), [buffer.min_episodes] * 2, strict=False)
            if size < need
        ]
        if short:
            return "no update yet: waiting for " + " and ".join(short)
    return "no update yet: waiting for the first rollout" if isinstance(model, PQN) else "no update yet"


def _next_on_grid(steps: int, every: int) -> int:
    """The first multiple of ``every`` after ``steps``: validations and checkpoints fall on a fixed grid."""
    return (steps // every + 1) * every


class _Monitor(BaseCallback):
    """Progress, learning curve (on a grid of ``validate_every`` steps and at the end), validation (keeps the
    best, then calls ``on_validation(steps, success)``), checkpoints and the time limit."""

    def __init__(self, run: Path, cfg: TrainConfig, tables, tasks, on_progress, started: float, on_validation=None):
        super().__init__()
        self.run, self.cfg, self.tables, self.tasks = run, cfg, tables, tasks
        self.on_progress, self.on_validation = on_progress, on_validation
        self.started = started
        self.minutes_before = _last_curve_minutes(run / "curve.csv")  # a resumed run's clock goes on
        self.next_validation = 0
        self.validated_at = -1
        self.next_checkpoint = cfg.train.checkpoint_every
        self.best = _read_json(run / "best.json").get("success", -1.0)
        self.loss = float("nan")

    def _on_training_start(self) -> None:
        steps, every = self.model.num_timesteps, self.cfg.train.validate_every
        if (self.run / "curve.csv").is_file():  # resumed: the next point on the grid
            self.next_validation = _next_on_grid(steps, every)
        self.next_checkpoint = _next_on_grid(steps, self.cfg.train.checkpoint_every)

    def _last_loss(self) -> float:
        """The latest training loss (the logger forgets its values at every dump)."""
        self.loss = self.model.logger.name_to_value.get("train/loss", self.loss)
        return self.loss

    def _train_success(self) -> float:
        buf = self.model.ep_success_buffer
        return float(np.mean(buf)) if len(buf) else float("nan")

    def minutes(self) -> float:
        """Wall-clock minutes this seed has trained, validation included, across resumes."""
        return self.minutes_before + (time.monotonic() - self.started) / 60

    def _validate(self, steps: int) -> None:
        val = success_rate(self.model, self.tables, self.tasks, self.cfg.env)
        self.validated_at = steps
        waiting = waiting_for(self.model)
        loss = None if waiting else self._last_loss()
        row = (steps, self._train_success(), val, loss, self.model.exploration_rate, self.minutes(), waiting)
        _append_curve(self.run / "curve.csv", *row)
        self.logger.record("eval/validation_success", val)
        if val > self.best:
            self.best = val
            self.model.save(self.run / "best.zip")
            write_json_atomic(self.run / "best.json", {"success": val, "steps": steps})
        if self.on_validation:
            self.on_validation(steps, val)

    def _on_step(self) -> bool:
        steps, every = self.model.num_timesteps, self.cfg.train.validate_every
        if steps >= self.next_validation:
            self.next_validation = _next_on_grid(steps, every)
            self._validate(steps)
        if steps >= self.next_checkpoint:
            self.next_checkpoint = _next_on_grid(steps, self.cfg.train.checkpoint_every)
            save_checkpoint(self.model, self.run)
        if self.on_progress:
            state = {"steps": steps, "success": self._train_success(), "loss": self._last_loss()}
            state.update(waiting=waiting_for(self.model), eps=self.model.exploration_rate, validation=self.best)
            self.on_progress(state)
        limit = self.cfg.train.time_limit_minutes
        return limit is None or time.monotonic() - self.started < limit * 60

    def _on_training_end(self) -> None:
        if self.validated_at != self.model.num_timesteps:  # the curve ends where training did
            self._validate(self.model.num_timesteps)


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


CURVE_COLUMNS = ["steps", "train_success", "validation_success", "loss", "epsilon", "minutes", "note"]


def _append_curve(path: Path, steps, train_success, validation, loss, eps, minutes, note) -> None:
    """One row of ``curve.csv`` (loss empty and ``note`` saying why while no update has been made)."""
    new = not path.is_file()
    with open(path, "a", newline="") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(CURVE_COLUMNS)
        loss = "" if loss is None else f"{loss:.5f}"
        w.writerow(
            [steps, f"{train_success:.4f}", f"{validation:.4f}", loss, f"{eps:.4f}", f"{minutes:.2f}", note or ""]
        )
    plot_learning_curve(read_curve(path), path.with_suffix(".png"))


def _last_curve_minutes(path: Path) -> float:
    """The ``minutes`` of a curve's last row (0 without a curve)."""
    rows = read_curve(path) if path.is_file() else []
    return float(rows[-1].get("minutes") or 0.0) if rows else 0.0


def read_curve(curve_csv: Path) -> list[dict[str, str]]:
    """The rows of a seed's ``curve.csv``."""
    with open(curve_csv, newline="") as fh:
        return list(csv.DictReader(fh))


def run_curves(runs: list[Path]) -> list[tuple[str, dict[str, list[dict[str, str]]]]]:
    """Each run's name and its seeds' curves (``seed K`` → rows of ``seed_K/curve.csv``), for
    :func:`avos.drawing.plots.plot_validation_curves`.

    Parameters
    ----------
    runs
        Run folders of `avos train`.
    """
    seeds = [sorted(Path(run).glob("seed_*/curve.csv")) for run in runs]
    return [
        (Path(run).name, {c.parent.name.replace("_", " "): read_curve(c) for c in curves})
        for run, curves in zip(runs, seeds, strict=True)
    ]


def save_checkpoint(model: BaseAlgorithm, run: Path) -> None:
    """``last.zip`` (and DRQN's ``replay.pkl``, written first), each atomically."""
    if isinstance(model, DRQN):
        with atomic_path(run / "replay.pkl") as tmp:
            model.save_replay_buffer(tmp)
    with atomic_path(run / "last.zip") as tmp:
        model.save(tmp)


def _has_checkpoint(model_class: type[BaseAlgorithm], run: Path) -> bool:
    return (run / "last.zip").is_file() and (model_class is not DRQN or (run / "replay.pkl").is_file())


def make_model(
    cfg: TrainConfig,
    env: SearchVecEnv | VecPreviousAction,
    lookup: dict | None,
    run: Path,
    seed: int,
    reference: bool = False,
) -> BaseAlgorithm:
    """A new learner of ``cfg.algorithm`` (the settings' fields are its own argument names).

    Parameters
    ----------
    cfg
        The resolved training config.
    env
        The training env as the agent sees it (:func:`agent_view`).
    lookup
        The env's lookup table files in index mode (:func:`lookup_paths`), else None.
    run
        The seed's folder (TensorBoard logs go to ``run/tb``).
    seed
        Seeds the learner.
    reference
        Build the reference learner (:mod:`sb3_drqn.reference`, for ``avos bench learn --reference`` only).
    """
    if cfg.train.device.startswith("cuda") and not th.cuda.is_available():
        raise AvosError(f"train.device: {cfg.train.device}, but torch finds no CUDA GPU here; set train.device: cpu.")
    if cfg.net.auxiliary and cfg.algorithm != "pqn":
        raise AvosError(
            "net.auxiliary: only PQN trains the auxiliary head; set algorithm: pqn or net.auxiliary: false."
        )
    kwargs = {**policy_kwargs(cfg.net), "lookup_tables": lookup}
    common = dict(policy_kwargs=kwargs, tensorboard_log=str(run / "tb"), seed=seed, device=cfg.train.device)
    policy, pqn = (ReferencePolicy, ReferencePQN) if reference else ("MultiInputLstmPolicy", PQN)
    if cfg.algorithm == "drqn":
        return DRQN(policy, env, **cfg.drqn.model_dump(), **common)
    settings = cfg.pqn.model_dump(exclude={"learning_rate", "learning_rate_decay"})
    rate = cfg.pqn.learning_rate
    schedule = LinearSchedule(rate, 0.0, 1.0) if cfg.pqn.learning_rate_decay else rate
    return pqn(policy, env, learning_rate=schedule, **settings, **common)


def lookup_paths(env: SearchVecEnv, store) -> dict[str, str] | None:
    """The lookup table files of an index-mode env (None in full mode), for the policy's ``lookup_tables``.

    Raises
    ------
    AvosError
        For an index-mode env over in-memory tables (no files to point the network at).
    """
    if env.lookup is None:
        return None
    if env.lookup.paths is None:
        raise AvosError(f"{store}: train.observation=index needs a feature store folder (its lookup tables).")
    return {key: str(Path(path).resolve()) for key, path in env.lookup.paths.items()}


def training_env(cfg: TrainConfig, store: str | Path, seed: int) -> tuple[SearchVecEnv, dict[str, str] | None]:
    """The config's batched env over the training scans of the store folder ``store``, and its lookup table files
    (index mode, see :func:`lookup_paths`)."""
    tables = load_tables(store, split="train", config=cfg.env)
    observation = cfg.train.observation
    env = SearchVecEnv(tables, cfg.train.n_envs, split="train", config=cfg.env, seed=seed, observation=observation)
    return env, lookup_paths(env, store)


def train_seed(cfg: TrainConfig, store: str | Path, run: Path, seed: int, on_progress=None, on_validation=None) -> dict:
    """Train (or resume) one seed in ``run``; return its final training-task success and best validation.

    ``on_validation(steps, success)`` is called after each validation; an exception it raises (a sweep's pruner)
    stops the seed there, its curve and best checkpoint kept."""
    run.mkdir(parents=True, exist_ok=True)
    done = _read_json(run / "done.json")
    if done:
        return done
    if cfg.train.threads is not None:
        th.set_num_threads(cfg.train.threads)
    model_class = ALGORITHMS[cfg.algorithm]
    env, lookup = training_env(cfg, store, seed)
    env = agent_view(env, input_keys(cfg.net))
    # one validation set for every seed of the run (and for any run with the same train.seed): comparable curves
    tables = load_validation_tables(store, cfg.env)
    tasks = validation_tasks(tables, cfg.train.validation_tasks, cfg.train.seed)
    resumed = _has_checkpoint(model_class, run)
    if resumed:
        model = model_class.load(run / "last.zip", env=env, device=cfg.train.device)
        if isinstance(model, DRQN):
            model.load_replay_buffer(run / "replay.pkl")
    else:
        model = make_model(cfg, env, lookup, run, seed)
    started = time.monotonic()
    monitor = _Monitor(run, cfg, tables, tasks, on_progress, started, on_validation)
    # train.total_steps counts from the run's start, resumed or not
    remaining = max(cfg.train.total_steps - model.num_timesteps, 0) if resumed else cfg.train.total_steps
    model.learn(remaining, callback=monitor, reset_num_timesteps=not resumed, tb_log_name=cfg.algorithm)
    save_checkpoint(model, run)
    if not (run / "best.zip").is_file():
        model.save(run / "best.zip")
    best = model_class.load(run / "best.zip", device=cfg.train.device)
    result = {
        "seed": seed,
        "steps": int(model.num_timesteps),
        "minutes": monitor.minutes(),
        "best_validation_success": _read_json(run / "best.json").get("success", float("nan")),
        "training_task_success": success_rate(best, tables, tasks, cfg.env),
    }
    write_json_atomic(run / "done.json", result)
    return result


def seed_resources(cfg: TrainConfig, executor: str, ray_address: str | None) -> tuple[int, int]:
    """What one seed holds on Ray: ``train.threads`` CPUs (1 if unset) and a GPU when ``train.device`` is CUDA;
    refused before any work when no node of the executor could hold it (:func:`avos.parallel.check_resources`)."""
    cpus, gpus = cfg.train.threads or 1, int(cfg.train.device.startswith("cuda"))
    asked = f"train.device: {cfg.train.device}" + (f", train.threads: {cpus}" if cfg.train.threads else "")
    check_resources(executor, ray_address, cpus, gpus, asked)
    return cpus, gpus


def train(
    config: str | Path | None,
    store: str | Path | None,
    out: str | Path,
    overrides: list[str] | None = None,
    seeds: int | None = None,
    resume: bool = False,
    on_progress: Callable[[int, dict], None] | None = None,
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
    on_validation: Callable[[int, float], None] | None = None,
) -> dict:
    """Train ``seeds`` agents and keep the one with the best success on the validation tasks (the paper's protocol,
    on held-out validation scans when the store has them).

    ``run.json`` records the store's splits (train, validation, test scans) and where validation is
    (:func:`avos.dataset.splits.validation_of`); ``summary.json`` repeats the latter. Each seed's
    ``training_task_success`` (a name kept from when validation sat on the training scans) is its kept checkpoint
    replayed on the validation tasks.

    Parameters
    ----------
    config
        A YAML file (configs/quick.yaml, paper.yaml, ci.yaml); ignored on resume (the run's own is used).
    store
        The feature store (one proposal type); on resume, None takes the store the run recorded.
    out
        The run folder.
    overrides
        ``key=value`` settings over the config.
    seeds
        Agents to train, seeds ``train.seed`` .. ``train.seed + seeds - 1`` (None: 1). On resume, None keeps the
        run's seeds and a larger number adds seeds to it (the kept seed is then chosen among all of them).
    resume
        Continue the run in ``out`` from its checkpoints.
    on_progress
        Called with (seed, {"steps", "success", "loss", "waiting", "eps", "validation"}) as training goes;
        ``waiting`` says why there is no loss yet ("no update yet: waiting for ..."), else None.
    workers
        Seeds trained at once, one process each (1: one after another in this process). Each seed is the same
        agent either way; with ``train.threads: 1`` (the quick config) two workers fit two cores.
    executor, ray_address
        As for :func:`avos.parallel.run_units`. On Ray a seed holds ``train.threads`` CPUs (1 if unset) and,
        with ``train.device: cuda``, a GPU; a cluster with no node for that is refused before anything starts.
        Set ``train.threads`` for the same bytes on both executors (torch's default thread count differs).
    on_validation
        Called with (env steps, validation success) after each validation of each seed (picklable when
        ``workers`` > 1); what it raises stops training (see :func:`train_seed`).
    """
    out = Path(out)
    if resume:
        if not (out / "config.yaml").is_file():
            raise AvosError(f"{out}: no config.yaml, so there is no run to resume; start one with --out {out}.")
        cfg = load_config(TrainConfig, out / "config.yaml", overrides)
        recorded = _read_json(out / "run.json")
        had = recorded.get("seeds", 1)
        if seeds is not None and seeds < had:
            raise AvosError(f"{out / 'run.json'}: the run has {had} seeds; --seeds {seeds} cannot take seeds away "
                            "(give a larger number to add seeds, or none to resume as it is).")  # fmt: skip
        seeds = max(seeds or 0, had)
        store = store or recorded.get("store")
        if store is None:
            raise AvosError(f"{out / 'run.json'}: the run records no store; give it with --store.")
    else:
        if store is None:
            raise AvosError("no feature store: give --store STORE (from `avos cache-features`).")
        if (out / "config.yaml").is_file():
            raise AvosError(f"{out}: a run is already there; use --resume {out} or another --out.")
        cfg = load_config(TrainConfig, config, overrides)
        seeds = seeds or 1
    cpus, gpus = seed_resources(cfg, executor, ray_address)
    opened = open_store(store)  # refuses a folder that is no store, or splits that share a scan, before any work
    splits = {split: list(scans) for split, scans in opened.splits.items()}
    held = validation_of(opened.splits)
    validation = held.to_json() | {"features_sha256": opened.features_sha256(held.scans)}  # what choose compares
    if resume and recorded.get("splits", splits) != splits:
        raise AvosError(f"{out / 'run.json'}: the run started on other splits than {opened.path / 'store.json'} holds "
                        "now; resume it on the store it started on, or start a new run.")  # fmt: skip
    if not resume:
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "config.yaml", dump_config(cfg))
        run_info = {"seeds": seeds, "store": str(Path(store).resolve()), "proposals": opened.proposals,
                    "algorithm": cfg.algorithm, "splits": splits, "validation": validation}  # fmt: skip
        write_json_atomic(out / "run.json", run_info)
    elif seeds > had:
        write_json_atomic(out / "run.json", recorded | {"seeds": seeds})  # the added seeds, recorded before they train
    workers = min(workers, seeds)  # one seed trains in this process, like workers=1
    seed_list = [cfg.train.seed + k for k in range(seeds)]
    with progress_channel(on_progress, workers, executor, ray_address) as reporter:
        units = [(cfg, store, out / f"seed_{seed}", seed, reporter(seed), on_validation) for seed in seed_list]
        by_index = dict(run_units(train_seed, units, workers, executor, ray_address, cpus, gpus))
    results = [by_index[k] for k in range(seeds)]
    best = max(results, key=lambda r: r["training_task_success"])
    shutil.copyfile(out / f"seed_{best['seed']}" / "best.zip", out / "model.zip")
    summary = {"kept_seed": best["seed"], "seeds": results, "validation": validation}
    write_json_atomic(out / "summary.json", summary)
    return summary
