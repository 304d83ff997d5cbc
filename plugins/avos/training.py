"""Training the DRQN agent on the search task (`avos train`): configs, validation, checkpoints, seeds.

A run folder holds ``config.yaml`` (resolved), ``model.zip`` (the kept agent), ``summary.json`` and one
``seed_K/`` folder per seed with its learning curve (``curve.csv``, plotted in ``curve.png``), ``best.zip`` (best
validation success), ``last.zip`` + ``replay.pkl`` (to resume) and TensorBoard logs. Validation uses tasks of the
training scans only: choosing checkpoints on test scans would leak.
"""

from __future__ import annotations

import csv
import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch as th
from pydantic import Field
from sb3_drqn import DRQN, PREVIOUS_ACTION_KEY, VecPreviousAction
from stable_baselines3.common.callbacks import BaseCallback

from avos import AvosError
from avos.config import Strict, dump_config, load_config
from avos.env import EnvConfig, SearchEnv, SearchVecEnv, Task
from avos.fileio import atomic_path, write_json_atomic, write_png_atomic, write_text_atomic
from avos.parallel import progress_channel, run_units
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
    input_noise: dict[str, float] = {"objects": 0.1, "view": 0.05, "crop": 0.05}
    input_dropout: dict[str, float] = {"objects": 0.1, "view": 0.1, "crop": 0.1}


class DRQNSettings(Strict):
    """Learning settings, as :class:`sb3_drqn.DRQN` arguments (defaults: the paper's, SPEC §4)."""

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


class TrainSettings(Strict):
    """How long and how to train and validate."""

    total_steps: int = Field(2_000_000, ge=1)
    time_limit_minutes: float | None = None  # stop a seed after this long (the quick config's bound)
    n_envs: int = Field(16, ge=1)  # episodes stepped together
    validation_tasks: int = Field(200, ge=1)  # tasks of the training scans, fixed by the seed
    validate_every: int = Field(50_000, ge=1)  # environment steps
    checkpoint_every: int = Field(50_000, ge=1)
    device: str = "auto"
    threads: int | None = Field(None, ge=1)  # torch CPU threads (None: torch's default); 1 lets two runs share 2 cores
    seed: int = 0


class TrainConfig(Strict):
    """Everything `avos train` needs; loaded from YAML (configs/*.yaml) with --set overrides."""

    env: EnvConfig = EnvConfig()
    net: NetSettings = NetSettings()
    drqn: DRQNSettings = DRQNSettings()
    train: TrainSettings = TrainSettings()


#: NetSettings fields that are policy arguments or env wrappers, not ``net_arch`` sizes.
NOT_NET_ARCH = {"advantage_extra_key", "action_mask", "previous_action", "input_noise", "input_dropout"}


def policy_kwargs(net: NetSettings) -> dict:
    """The DRQN policy arguments of a network config."""
    return {
        "net_arch": net.model_dump(exclude=NOT_NET_ARCH),
        "advantage_extra_key": net.advantage_extra_key,
        "action_mask_key": "allowed" if net.action_mask else None,
        "input_noise": net.input_noise,
        "input_dropout": net.input_dropout,
    }


def validation_tasks(tables, count: int, seed: int) -> list[Task]:
    """Fixed tasks on the training scans: a random scan, training object present in it and start image."""
    env = SearchEnv(tables, split="train")
    env.reset(seed=seed + 10_000)
    tasks = []
    for _ in range(count):
        _, info = env.reset()
        tasks.append(Task(info["scan"], info["target"], info["image"]))
    return tasks


def agent_view(env: SearchVecEnv, previous_action: bool) -> SearchVecEnv | VecPreviousAction:
    """The env as the agent sees it: with the previous action added to the observations when it takes it."""
    return VecPreviousAction(env) if previous_action else env


def success_rate(model: DRQN, tables, tasks: list[Task], config: EnvConfig) -> float:
    """Greedy success rate of ``model`` on ``tasks``, all episodes stepped together (one batched forward a step)."""
    env = SearchVecEnv(tables, len(tasks), tasks=tasks, config=config)
    env = agent_view(env, PREVIOUS_ACTION_KEY in model.observation_space.spaces)
    obs = env.reset()
    state, starts = None, np.ones(len(tasks), bool)
    ended, success = np.zeros(len(tasks), bool), np.zeros(len(tasks), bool)
    while not ended.all():  # a slot that has ended starts its task again; only its first episode counts
        action, state = model.predict(obs, state, starts, deterministic=True)
        obs, _, starts, infos = env.step(action)
        for i in np.flatnonzero(starts & ~ended):
            success[i] = infos[i]["is_success"]
        ended |= starts
    return float(success.mean())


class _Monitor(BaseCallback):
    """Progress, learning curve, validation (keeps the best), checkpoints and the time limit."""

    def __init__(self, run: Path, cfg: TrainConfig, tables, tasks, on_progress, started: float):
        super().__init__()
        self.run, self.cfg, self.tables, self.tasks = run, cfg, tables, tasks
        self.on_progress = on_progress
        self.started = started
        self.next_validation = 0
        self.next_checkpoint = cfg.train.checkpoint_every
        self.best = _read_json(run / "best.json").get("success", -1.0)
        self.loss = float("nan")

    def _last_loss(self) -> float:
        """The latest training loss (the logger forgets its values at every dump)."""
        self.loss = self.model.logger.name_to_value.get("train/loss", self.loss)
        return self.loss

    def _train_success(self) -> float:
        buf = self.model.ep_success_buffer
        return float(np.mean(buf)) if len(buf) else float("nan")

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        if steps >= self.next_validation:
            self.next_validation = steps + self.cfg.train.validate_every
            val = success_rate(self.model, self.tables, self.tasks, self.cfg.env)
            _append_curve(
                self.run / "curve.csv",
                steps,
                self._train_success(),
                val,
                self._last_loss(),
                self.model.exploration_rate,
            )
            self.logger.record("eval/validation_success", val)
            if val > self.best:
                self.best = val
                self.model.save(self.run / "best.zip")
                write_json_atomic(self.run / "best.json", {"success": val, "steps": steps})
        if steps >= self.next_checkpoint:
            self.next_checkpoint = steps + self.cfg.train.checkpoint_every
            save_checkpoint(self.model, self.run)
        if self.on_progress:
            self.on_progress({"steps": steps, "success": self._train_success(), "loss": self._last_loss(),
                              "eps": self.model.exploration_rate, "validation": self.best})  # fmt: skip
        limit = self.cfg.train.time_limit_minutes
        return limit is None or time.monotonic() - self.started < limit * 60


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def _append_curve(path: Path, steps, train_success, validation, loss, eps) -> None:
    new = not path.is_file()
    with open(path, "a", newline="") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(["steps", "train_success", "validation_success", "loss", "epsilon"])
        w.writerow([steps, f"{train_success:.4f}", f"{validation:.4f}", f"{loss:.5f}", f"{eps:.4f}"])
    plot_learning_curve(path, path.with_suffix(".png"))


def plot_learning_curve(curve_csv: Path, png: Path) -> None:
    """Plot a run's ``curve.csv``: validation and training success (ε-greedy, last 100 episodes) per env step.

    Parameters
    ----------
    curve_csv
        The learning curve `avos train` writes in each seed folder.
    png
        The picture to write (atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(curve_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    steps = [int(r["steps"]) for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for column, label in (("validation_success", "validation (greedy, training scans)"),
                          ("train_success", "training episodes (ε-greedy)")):  # fmt: skip
        ax.plot(steps, [float(r[column]) for r in rows], marker="o", markersize=3, label=label)
    ax.set(xlabel="environment steps", ylabel="success rate", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    write_png_atomic(png, fig)
    plt.close(fig)


def save_checkpoint(model: DRQN, run: Path) -> None:
    """``last.zip`` and ``replay.pkl`` together, each written atomically."""
    with atomic_path(run / "replay.pkl") as tmp:
        model.save_replay_buffer(tmp)
    with atomic_path(run / "last.zip") as tmp:
        model.save(tmp)


def _make_model(cfg: TrainConfig, env, run: Path, seed: int) -> DRQN:
    # DRQNSettings' fields are DRQN's own argument names.
    return DRQN(
        "MultiInputLstmPolicy",
        env,
        **cfg.drqn.model_dump(),
        policy_kwargs=policy_kwargs(cfg.net),
        tensorboard_log=str(run / "tb"),
        seed=seed,
        device=cfg.train.device,
    )


def train_seed(cfg: TrainConfig, store: str | Path, run: Path, seed: int, on_progress=None) -> dict:
    """Train (or resume) one seed in ``run``; return its final training-task success and best validation."""
    run.mkdir(parents=True, exist_ok=True)
    done = _read_json(run / "done.json")
    if done:
        return done
    if cfg.train.threads is not None:
        th.set_num_threads(cfg.train.threads)
    env = SearchVecEnv(store, cfg.train.n_envs, split="train", config=cfg.env, seed=seed)
    tables = env.tables
    env = agent_view(env, cfg.net.previous_action)
    tasks = validation_tasks(tables, cfg.train.validation_tasks, seed)
    if (run / "last.zip").is_file() and (run / "replay.pkl").is_file():
        model = DRQN.load(run / "last.zip", env=env, device=cfg.train.device)
        model.load_replay_buffer(run / "replay.pkl")
        reset = False
    else:
        model = _make_model(cfg, env, run, seed)
        reset = True
    started = time.monotonic()
    monitor = _Monitor(run, cfg, tables, tasks, on_progress, started)
    model.learn(cfg.train.total_steps, callback=monitor, reset_num_timesteps=reset, tb_log_name="drqn")
    save_checkpoint(model, run)
    if not (run / "best.zip").is_file():
        model.save(run / "best.zip")
    best = DRQN.load(run / "best.zip", device=cfg.train.device)
    result = {
        "seed": seed,
        "steps": int(model.num_timesteps),
        "minutes": (time.monotonic() - started) / 60,
        "best_validation_success": _read_json(run / "best.json").get("success", float("nan")),
        "training_task_success": success_rate(best, tables, tasks, cfg.env),
    }
    write_json_atomic(run / "done.json", result)
    return result


def train(
    config: str | Path | None,
    store: str | Path,
    out: str | Path,
    overrides: list[str] | None = None,
    seeds: int = 1,
    resume: bool = False,
    on_progress: Callable[[int, dict], None] | None = None,
    workers: int = 1,
) -> dict:
    """Train ``seeds`` agents and keep the one with the best training-task success (the paper's protocol).

    Parameters
    ----------
    config
        A YAML file (configs/quick.yaml, paper.yaml, ci.yaml); ignored on resume (the run's own is used).
    store
        The feature store (one proposal type).
    out
        The run folder.
    overrides
        ``key=value`` settings over the config.
    seeds
        Agents to train, seeds ``train.seed`` .. ``train.seed + seeds - 1``.
    resume
        Continue the run in ``out`` from its checkpoints.
    on_progress
        Called with (seed, {"steps", "success", "loss", "eps", "validation"}) as training goes.
    workers
        Seeds trained at once, one process each (1: one after another in this process). Each seed is the same
        agent either way; with ``train.threads: 1`` (the quick config) two workers fit two cores.
    """
    out = Path(out)
    if resume:
        if not (out / "config.yaml").is_file():
            raise AvosError(f"{out}: no config.yaml, so there is no run to resume; start one with --out {out}.")
        cfg = load_config(TrainConfig, out / "config.yaml", overrides)
        seeds = _read_json(out / "run.json").get("seeds", seeds)
    else:
        if (out / "config.yaml").is_file():
            raise AvosError(f"{out}: a run is already there; use --resume {out} or another --out.")
        cfg = load_config(TrainConfig, config, overrides)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "config.yaml", dump_config(cfg))
        proposals = open_store(store).proposals  # also refuses a folder that is no store, before any work
        write_json_atomic(
            out / "run.json", {"seeds": seeds, "store": str(Path(store).resolve()), "proposals": proposals}
        )
    workers = min(workers, seeds)  # one seed trains in this process, like workers=1
    seed_list = [cfg.train.seed + k for k in range(seeds)]
    with progress_channel(on_progress, workers) as reporter:
        units = [(cfg, store, out / f"seed_{seed}", seed, reporter(seed)) for seed in seed_list]
        by_index = dict(run_units(train_seed, units, workers))
    results = [by_index[k] for k in range(seeds)]
    best = max(results, key=lambda r: r["training_task_success"])
    shutil.copyfile(out / f"seed_{best['seed']}" / "best.zip", out / "model.zip")
    summary = {"kept_seed": best["seed"], "seeds": results}
    write_json_atomic(out / "summary.json", summary)
    return summary
