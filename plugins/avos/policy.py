"""What a method is, below the baselines and the evaluation that both use it: the :class:`Policy` interface every
method implements (the trained agent and each baseline) and the typed :class:`MethodSpec` a method id parses to.

Method ids: a baseline's name (``bayesian``, ``random-threshold``, ...); ``ours:RUN``, the agent trained in run
folder RUN (its kept seed); ``ours:RUN/seed_K``, one seed of it; ``ours:RUN/seed_*``, every seed (expanded by
:func:`expand_seeds` before anything runs).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from avos import AvosError

AGENT_PREFIX = "ours:"
EVERY_SEED = "seed_*"
SEED_FOLDER = r"seed_(\d+)"  # how `avos train` names a seed's folder


class Policy(Protocol):
    """A method: reset once per episode, then one action (or a declare decision) per step.

    A policy sees what the evaluation runner gets from :class:`~avos.env.SearchEnv`: the observation and the info.
    """

    name: str

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        """Start an episode; ``info`` is :meth:`SearchEnv.reset`'s info. All randomness comes from ``rng``."""

    def act(self, obs: dict, info: dict) -> int:
        """The action (0 declare, 1..6 moves) for the current step's observation and info."""

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        """The termination subtask: would the policy declare here?"""


class UnknownMethodError(AvosError):
    """A method id that no registry entry builds."""


@dataclass(frozen=True)
class MethodSpec:
    """A parsed method id.

    Attributes
    ----------
    id
        The id as given (the key of the method in CSVs, summaries and tables).
    kind
        ``"ours"`` for the trained agent, else the baseline's name.
    run
        The agent's run folder (None for a baseline).
    seed
        One seed of the run (``ours:RUN/seed_K``), None for the run's kept seed or a baseline.
    every_seed
        ``ours:RUN/seed_*``: stands for every seed of the run.
    """

    id: str
    kind: str
    run: Path | None = None
    seed: int | None = None
    every_seed: bool = False

    @property
    def is_agent(self) -> bool:
        """Whether this is the trained agent (any of its forms)."""
        return self.kind == "ours"

    @property
    def folder(self) -> Path:
        """The folder the agent loads: the seed's (``RUN/seed_K``) or the run's (its kept seed)."""
        if self.run is None:
            raise ValueError(f"method {self.id} is not the trained agent; it has no run folder.")
        return self.run if self.seed is None else self.run / f"seed_{self.seed}"

    def same_run(self, other: MethodSpec) -> bool:
        """Whether both are the agent of one run folder (``ours:runs/x`` and ``ours:./runs/x/seed_1``)."""
        return self.is_agent and other.is_agent and self.run == other.run


@functools.lru_cache(maxsize=4096)
def parse_method(name: str) -> MethodSpec:
    """The :class:`MethodSpec` of method id ``name`` (whether a baseline exists is the registry's to say)."""
    if not name.startswith(AGENT_PREFIX):
        return MethodSpec(name, name)
    path = Path(name.removeprefix(AGENT_PREFIX))
    if not str(path) or str(path) == ".":
        raise UnknownMethodError(f"method {name!r}: give the run folder, ours:RUN.")
    if path.name == EVERY_SEED:
        return MethodSpec(name, "ours", path.parent, every_seed=True)
    found = re.fullmatch(SEED_FOLDER, path.name)
    if found:
        return MethodSpec(name, "ours", path.parent, seed=int(found.group(1)))
    return MethodSpec(name, "ours", path)


def agent_id(run: str | Path, seed: int | None = None) -> str:
    """The method id of the agent trained in ``run`` (its kept seed, or seed ``seed``)."""
    return f"{AGENT_PREFIX}{Path(run) if seed is None else Path(run) / f'seed_{seed}'}"


def expand_seeds(methods: Sequence[str]) -> list[str]:
    """Method ids with each ``ours:RUN/seed_*`` replaced by one ``ours:RUN/seed_K`` per seed folder of RUN (in seed
    order); other ids are kept as they are."""
    out = []
    for name in methods:
        spec = parse_method(name)
        if not spec.every_seed:
            out.append(name)
            continue
        folders = (re.fullmatch(SEED_FOLDER, p.name) for p in spec.run.glob(EVERY_SEED) if p.is_dir())
        seeds = sorted(int(found.group(1)) for found in folders if found)
        if not seeds:
            raise AvosError(f"{spec.run}: no seed_K folders for {name}; give a run folder written by `avos train`.")
        out += [agent_id(spec.run, k) for k in seeds]
    return out
