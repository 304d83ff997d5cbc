"""Hyperparameter search (`avos sweep`): an Optuna study of training configs, kept in SQLite, resumable.

As RL Baselines3 Zoo does it: a space file names config keys (the dotted keys of ``--set``) with ranges or choices;
Optuna's TPE sampler proposes settings, a median pruner stops a trial whose validation curve falls below the median
of the finished trials' at the same step, and every trial lives in the study's database. Each trial is an ordinary
`avos train` run (one seed) in ``SWEEP/trials/NNNN/`` with its resolved ``config.yaml``. Trial 0 is the config as
given, so the sweep always shows where it started. A trial's value is its kept checkpoint's success on the
validation tasks of the validation scans (as `avos choose` reads it); test scans are never read.

The sweep folder holds ``study.db`` (the study), ``trials/`` and ``best.yaml`` (the best trial's config, usable
with ``avos train --config``). The same command run again goes on: finished (complete or pruned) trials are kept,
one interrupted mid-training is marked failed and redone with the same settings, until ``trials`` have finished.
One sweep process at a time works in a folder (a lock refuses a second).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import FrozenTrial, TrialState

from avos import AvosError
from avos.config import format_override, load_config
from avos.fileio import write_text_atomic
from avos.parallel import run_units
from avos.selection import run_validation
from avos.store import open_store
from avos.training import TrainConfig, seed_resources, train

STUDY_FILE = "study.db"
BEST_FILE = "best.yaml"
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
RANGE_FIELDS = {"low", "high", "log", "type"}


@dataclass(frozen=True)
class SweepSettings:
    """How the sampler and the pruner work: TPE draws at random for the first ``startup_trials`` trials, and the
    pruner only acts once that many have completed and from ``warmup_validations`` validations on."""

    startup_trials: int = 5
    warmup_validations: int = 2


def trial_dir(out: Path, number: int) -> Path:
    """The run folder of trial ``number``."""
    return Path(out) / "trials" / f"{number:04d}"


def storage_url(out: Path) -> str:
    """The study's SQLite database in the sweep folder, as SQLAlchemy names it."""
    return f"sqlite:///{(Path(out) / STUDY_FILE).resolve()}"


def _storage(out: Path) -> optuna.storages.RDBStorage:
    # trials in worker processes report to the same file: wait for its lock instead of failing at once
    return optuna.storages.RDBStorage(storage_url(out), engine_kwargs={"connect_args": {"timeout": 60}})


# -- the space -------------------------------------------------------------------------------------------------
def _distribution(space: Path, key: str, spec: Any) -> BaseDistribution:
    """One key's distribution from its spec in the space file, or an AvosError naming the key."""
    where = f"{space}: '{key}'"
    if not isinstance(spec, dict) or not spec or not (set(spec) <= RANGE_FIELDS or set(spec) == {"choices"}):
        raise AvosError(f"{where}: give {{low, high}} (with log: true or type: int) or {{choices: [...]}}.")
    if "choices" in spec:
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices or len(set(map(repr, choices))) < len(choices):
            raise AvosError(f"{where}: choices must be a non-empty list of distinct values.")
        if not all(c is None or isinstance(c, (bool, int, float, str)) for c in choices):
            raise AvosError(f"{where}: each choice must be a number, a string, true/false or null.")
        return CategoricalDistribution(choices)
    low, high, log, kind = spec.get("low"), spec.get("high"), spec.get("log", False), spec.get("type", "float")
    if kind not in ("float", "int"):
        raise AvosError(f"{where}: type must be float or int, not {kind!r}.")
    numbers = (int,) if kind == "int" else (int, float)
    if not all(isinstance(x, numbers) and not isinstance(x, bool) for x in (low, high)):
        raise AvosError(f"{where}: low and high must both be {'integers' if kind == 'int' else 'numbers'}.")
    if not low < high:
        raise AvosError(f"{where}: low ({low}) must be below high ({high}).")
    if not isinstance(log, bool) or (log and low <= 0):
        raise AvosError(f"{where}: log: true needs low > 0 (and log must be true or false).")
    return IntDistribution(low, high, log=log) if kind == "int" else FloatDistribution(low, high, log=log)


def _probes(dist: BaseDistribution) -> list:
    """Values that must be valid for the key: the ends of a range (and a fractional one inside a float range, so
    an integer key with a float range is caught), or every choice."""
    if isinstance(dist, CategoricalDistribution):
        return list(dist.choices)
    inside = [dist.low + 0.37 * (dist.high - dist.low)] if isinstance(dist, FloatDistribution) else []
    return [dist.low, dist.high, *inside]


def _value(tree: dict, key: str) -> Any:
    """The value at a dotted key of a config dump (KeyError where the config has none, e.g. an unset dict key)."""
    for part in key.split("."):
        tree = tree[part]
    return tree


def load_space(space: str | Path, config: str | Path | None, overrides: list[str] | None = None) -> dict:
    """The search space in ``space`` (a YAML mapping of dotted config keys to ranges or choices), checked against
    the config.

    Parameters
    ----------
    space
        The space file: ``key: {low, high}`` (floats; ``log: true`` for log-uniform), ``key: {low, high, type:
        int}`` or ``key: {choices: [...]}``.
    config, overrides
        The config (and ``--set`` overrides) the trials start from.

    Returns
    -------
    dict
        Key → Optuna distribution, in the file's order.

    Raises
    ------
    AvosError
        For an unknown key (naming the nearest valid one), a bad range, a value the config refuses, or a config
        value outside its range (trial 0 is the config itself).
    """
    space = Path(space)
    if not space.is_file():
        raise AvosError(f"{space}: space file not found; pass a YAML file such as configs/sweep-pqn.yaml.")
    try:
        specs = yaml.safe_load(space.read_text())
    except yaml.YAMLError as exc:
        raise AvosError(f"{space}: not valid YAML ({exc.__class__.__name__}); fix the file.") from exc
    if not isinstance(specs, dict) or not specs:
        raise AvosError(f"{space}: expected a mapping of config keys to ranges, e.g. pqn.gamma: {{low: 0.9, high: 1}}.")
    base = load_config(TrainConfig, config, overrides).model_dump(mode="json")
    distributions = {}
    for key, spec in specs.items():
        dist = _distribution(space, str(key), spec)
        for value in _probes(dist):
            load_config(TrainConfig, config, [*(overrides or []), format_override(key, value)], str(space))
        try:
            own = _value(base, key)
        except KeyError:
            raise AvosError(f"{space}: '{key}': the config sets no value there for trial 0 to start from; set one "
                            "in the config.") from None  # fmt: skip
        inside = own in dist.choices if isinstance(dist, CategoricalDistribution) else dist.low <= own <= dist.high
        if not inside:
            raise AvosError(f"{space}: '{key}': the config's own value {own!r} is outside the space; widen it "
                            "(trial 0 trains the config as given).")  # fmt: skip
        distributions[key] = dist
    return distributions


# -- the study -------------------------------------------------------------------------------------------------
def study_name(cfg: TrainConfig, distributions: dict, store: str | Path) -> str:
    """A name that fixes what the trials compare: the resolved config, the space and the store."""
    what = {
        "config": cfg.model_dump(mode="json"),
        "space": {k: optuna.distributions.distribution_to_json(d) for k, d in distributions.items()},
        "store": str(Path(store).resolve()),
    }
    return "avos-" + hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:12]


@contextmanager
def _folder_lock(out: Path) -> Iterator[None]:
    """Hold the sweep folder for this process (the kernel lets go when it dies, even by SIGKILL)."""
    with open(out / ".lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise AvosError(f"{out}: another `avos sweep` is running in this folder; wait for it or stop it.") from None
        yield


def open_study(out: Path) -> optuna.Study:
    """The study in a sweep folder (for reading, e.g. by the report)."""
    out = Path(out)
    if not (out / STUDY_FILE).is_file():
        raise AvosError(f"{out}: no {STUDY_FILE}; give a folder written by `avos sweep --out`.")
    storage = _storage(out)
    names = optuna.get_all_study_names(storage)
    if not names:  # the sweep has created the database but not yet its study
        raise AvosError(f"{out / STUDY_FILE}: holds no study yet; wait for `avos sweep` to start its first trial.")
    return optuna.load_study(study_name=names[0], storage=storage)


def _pruner(settings: SweepSettings, validate_every: int) -> optuna.pruners.MedianPruner:
    return optuna.pruners.MedianPruner(
        n_startup_trials=settings.startup_trials, n_warmup_steps=settings.warmup_validations * validate_every
    )


def _redo_interrupted(study: optuna.Study, out: Path) -> None:
    """Mark trials left running by a killed sweep failed and queue their settings again; clear failed folders."""
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.enqueue_trial(t.params)
        study.tell(t.number, state=TrialState.FAIL)
    for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)):
        shutil.rmtree(trial_dir(out, t.number), ignore_errors=True)


def run_trial(url: str, name: str, trial_id: int, pruner: tuple, config, overrides: list[str], store, run) -> dict:
    """Train one trial (a work unit): report each validation to the study and stop when the pruner says so.

    Returns ``{"pruned": bool, "value": validation success or None}``.
    """
    study = optuna.load_study(study_name=name, storage=url, pruner=_pruner(*pruner))
    trial = optuna.trial.Trial(study, trial_id)

    def on_validation(steps: int, success: float) -> None:
        trial.report(success, steps)
        if trial.should_prune():
            raise optuna.TrialPruned()

    try:
        train(config, store, run, overrides, on_validation=on_validation)
    except optuna.TrialPruned:
        return {"pruned": True, "value": None}
    return {"pruned": False, "value": run_validation(run).mean}


def write_best(study: optuna.Study, out: Path) -> FrozenTrial | None:
    """Copy the best complete trial's resolved config to ``SWEEP/best.yaml``; returns that trial (None yet)."""
    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    best = study.best_trial
    head = f"# avos sweep {out}: trial {best.number}, validation success {best.value:.4f}\n"
    write_text_atomic(out / BEST_FILE, head + (trial_dir(out, best.number) / "config.yaml").read_text())
    return best


def sweep(
    config: str | Path | None,
    space: str | Path,
    store: str | Path,
    trials: int,
    out: str | Path,
    minutes: float | None = None,
    overrides: list[str] | None = None,
    workers: int = 1,
    on_trial: Callable[[FrozenTrial], None] | None = None,
    settings: SweepSettings = SweepSettings(),
    executor: str = "local",
    ray_address: str | None = None,
) -> optuna.Study:
    """Run (or continue) a sweep until ``trials`` trials have finished (complete or pruned).

    Parameters
    ----------
    config
        The training config the trials start from (configs/pqn.yaml, quick.yaml, ci.yaml).
    space
        The space file (see :func:`load_space`).
    store
        The feature store every trial trains and validates on.
    trials
        Finished trials wanted; a larger number given to the same sweep adds trials.
    out
        The sweep folder (``study.db``, ``trials/``, ``best.yaml``).
    minutes
        Each trial's time bound (``train.time_limit_minutes``); None keeps the config's.
    overrides
        ``key=value`` settings over the config, for every trial.
    workers
        Trials trained at once (a round), one process each (with ``train.threads: 1``, one per core).
    on_trial
        Called with each trial once it has finished.
    settings
        The sampler's and pruner's warm-up.
    executor, ray_address
        As for :func:`avos.parallel.run_units`: the trials of a round as local processes or Ray tasks, each
        holding a seed's resources (``train.threads`` CPUs, a GPU with ``train.device: cuda``). The trials
        write to ``study.db`` themselves, so on a cluster the sweep folder must be on storage every node shares.

    Raises
    ------
    AvosError
        For a bad config, space or store, and for a folder that holds the study of another config, space or store.
    """
    out = Path(out)
    overrides = [*(overrides or []), *([format_override("train.time_limit_minutes", minutes)] if minutes else [])]
    cfg = load_config(TrainConfig, config, overrides)
    distributions = load_space(space, config, overrides)
    open_store(store)  # refuses a folder that is no store, before any work
    cpus, gpus = seed_resources(cfg, executor, ray_address)
    name = study_name(cfg, distributions, store)
    if (out / STUDY_FILE).is_file():
        others = [n for n in optuna.get_all_study_names(_storage(out)) if n != name]
        if others:
            raise AvosError(f"{out}: holds the sweep of another config, space or store (study {others[0]}); run "
                            "the command that started it, or give another --out.")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    with _folder_lock(out):
        pruner = (settings, cfg.train.validate_every)
        study = optuna.create_study(
            storage=_storage(out), study_name=name, direction="maximize", pruner=_pruner(*pruner), load_if_exists=True
        )
        if not study.trials:  # trial 0: the config itself
            study.enqueue_trial({k: _value(cfg.model_dump(mode="json"), k) for k in distributions})
        _redo_interrupted(study, out)
        while (done := len(study.get_trials(deepcopy=False, states=FINISHED))) < trials:
            # re-seeded a round at a time, so a resumed sweep draws as an uninterrupted one would
            study.sampler = optuna.samplers.TPESampler(
                n_startup_trials=settings.startup_trials, seed=cfg.train.seed + len(study.trials)
            )
            batch = [study.ask(distributions) for _ in range(min(workers, trials - done))]
            units = [
                (storage_url(out), name, t._trial_id, pruner, config,  # Optuna has no public trial id
                 [*overrides, *(format_override(k, v) for k, v in t.params.items())], store, trial_dir(out, t.number))
                for t in batch
            ]  # fmt: skip
            for i, result in run_units(run_trial, units, workers, executor, ray_address, cpus, gpus):
                state = TrialState.PRUNED if result["pruned"] else TrialState.COMPLETE
                finished = study.tell(batch[i], result["value"], state=state)
                write_best(study, out)
                if on_trial:
                    on_trial(finished)
    return study
