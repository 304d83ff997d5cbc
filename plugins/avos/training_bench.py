"""How fast a config learns on a real store (`avos bench learn`): env steps consumed and gradient samples per second.

A learner is timed from its first gradient step on (DRQN first fills its replay memories, PQN its first rollout),
without validation or checkpoints, in this process with the config's torch threads. With ``profile=True`` the
timed stretch also records where the time of its iterations goes (:class:`sb3_drqn.profiling.SectionTimes`).
:func:`learning_flops` counts the floating-point work of an env step in a separate stretch (counting slows it).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import torch as th
from sb3_drqn import PQN
from sb3_drqn.profiling import SectionTimes, flop_counter
from stable_baselines3.common.callbacks import BaseCallback

from avos.config import load_config
from avos.training import TrainConfig, agent_view, input_keys, make_model, training_env


@dataclass
class LearningSpeed:
    """One timed stretch of learning."""

    algorithm: str
    seconds: float  #: wall time of the timed stretch
    cpu_seconds: float  #: CPU time of this process in it (all threads)
    env_steps: int  #: environment steps collected in it (all envs)
    gradient_samples: int  #: (step, sequence) pairs that entered a loss in it
    updates: int  #: gradient steps in it
    sections: SectionTimes | None = None  #: where its time went, with ``profile=True``

    @property
    def env_steps_per_second(self) -> float:
        return self.env_steps / self.seconds

    @property
    def gradient_samples_per_second(self) -> float:
        return self.gradient_samples / self.seconds


class _Stopwatch(BaseCallback):
    """Starts at the first gradient step, stops training ``seconds`` (or ``env_steps``) later; with ``profile``,
    times the sections of the learner's iterations in between, and with ``counter`` counts their FLOPs."""

    def __init__(self, seconds: float, profile: bool = False, env_steps: float = math.inf, counter=None):
        super().__init__()
        self.seconds = seconds
        self.profile = profile
        self.env_steps = env_steps
        self.counter = counter
        self.start: tuple[float, float, int, int, int] | None = None
        self.end: tuple[float, float, int, int, int] | None = None

    def _reading(self) -> tuple[float, float, int, int, int]:
        m = self.model
        return time.perf_counter(), time.process_time(), m.num_timesteps, m.gradient_samples, m._n_updates

    def _on_step(self) -> bool:
        if self.start is None:
            if self.model._n_updates > 0:
                self.start = self._reading()
                if self.profile:
                    self.model.timings = SectionTimes()
                if self.counter is not None:
                    self.counter.__enter__()
            return True
        elapsed, stepped = time.perf_counter() - self.start[0], self.model.num_timesteps - self.start[2]
        if elapsed >= self.seconds or stepped >= self.env_steps:  # the full reading only once, when stopping
            if self.counter is not None:
                self.counter.__exit__(None, None, None)
            self.end = self._reading()
            return False
        return True


@contextmanager
def _learner(config, store, overrides, seed: int, reference: bool) -> Iterator[tuple[object, str]]:
    """A config's model on ``store``'s training envs with the config's torch threads, in a scratch run folder;
    yields the model and the algorithm's name for the tables."""
    cfg = load_config(TrainConfig, config, overrides)
    if cfg.train.threads is not None:
        th.set_num_threads(cfg.train.threads)
    env, lookup = training_env(cfg, store, seed)
    with tempfile.TemporaryDirectory() as run:
        yield (
            make_model(cfg, agent_view(env, input_keys(cfg.net)), lookup, Path(run), seed, reference),
            (f"{cfg.algorithm} (reference)" if reference else cfg.algorithm),
        )


def learning_speed(
    config: str | Path,
    store: str | Path,
    seconds: float = 60.0,
    overrides: list[str] | None = None,
    seed: int = 0,
    profile: bool = False,
    reference: bool = False,
) -> LearningSpeed:
    """Time ``seconds`` of learning of a training config on ``store``, after its warm-up.

    Parameters
    ----------
    config
        A training config (configs/pqn.yaml, quick.yaml, ...).
    store
        The feature store it trains on (its training split).
    seconds
        Length of the timed stretch.
    overrides
        ``key=value`` settings over the config.
    seed
        Seeds the envs and the learner.
    profile
        Also record the time of each section of the learner's iterations (PQN names them all; DRQN its backward
        pass and optimiser).
    reference
        Time the reference PQN learner (:mod:`sb3_drqn.reference`, the implementation before it was made fast)
        instead of PQN, for a comparison in the same run.
    """
    with _learner(config, store, overrides, seed, reference) as (model, algorithm):
        watch = _Stopwatch(seconds, profile)
        model.learn(10**12, callback=watch)
    (t0, c0, steps0, samples0, updates0), (t1, c1, steps1, samples1, updates1) = watch.start, watch.end
    return LearningSpeed(
        algorithm, t1 - t0, c1 - c0, steps1 - steps0, samples1 - samples0, updates1 - updates0, model.timings
    )


def learning_flops(
    config: str | Path,
    store: str | Path,
    env_steps: int = 20_000,
    overrides: list[str] | None = None,
    seed: int = 0,
    reference: bool = False,
) -> float:
    """Floating-point operations per env step of a config's learner (acting and updates), counted over
    ``env_steps`` env steps from its first gradient step on by :func:`sb3_drqn.profiling.flop_counter`: the
    products of every layer, forward and backward, without the element-wise work. Arguments as for
    :func:`learning_speed`. PQN counts whole iterations (rollout and update), at least one.
    """
    with _learner(config, store, overrides, seed, reference) as (model, _):
        if isinstance(model, PQN):  # from one rollout's first step to another's: as many updates as rollouts
            rollout = model.n_steps * model.n_envs
            env_steps = max(1, round(env_steps / rollout)) * rollout
        watch = _Stopwatch(math.inf, env_steps=env_steps, counter=flop_counter())
        model.learn(10**12, callback=watch)
    return watch.counter.get_total_flops() / (watch.end[2] - watch.start[2])
