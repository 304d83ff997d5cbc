"""How methods are shown: one display name per method id (``ours:RUN`` → "Ours", ``random-unvisited`` →
"Random nav.") and the paper's row order. Tables, figure legends and episode captions all use these.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from avos import AvosError

# one order serves every table of the paper: Ours, Bayesian, (certainty threshold,) random, ...
METHOD_LABELS = {
    "bayesian": "Bayesian",
    "certainty-threshold": "Certainty threshold",
    "random": "Random",
    "random-threshold": "Random + threshold",
    "random-unvisited": "Random nav.",
    "rotating": "Rotating",
    "forward": "Forward",
    "aic": "AIC",
}


def is_agent(name: str) -> bool:
    """Whether method id ``name`` is the trained agent (``ours:RUN``, or one seed of it: ``ours:RUN/seed_K``)."""
    return name.startswith("ours:")


def seed_of(name: str) -> tuple[str, int] | None:
    """``("ours:RUN", K)`` for the agent of one seed, ``ours:RUN/seed_K``; None for any other method id."""
    if not is_agent(name):
        return None
    path = Path(name.removeprefix("ours:"))
    found = re.fullmatch(r"seed_(\d+)", path.name)
    return (f"ours:{path.parent}", int(found.group(1))) if found else None


def expand_seeds(methods: Sequence[str]) -> list[str]:
    """Method ids with each ``ours:RUN/seed_*`` replaced by one ``ours:RUN/seed_K`` per seed folder of RUN (in seed
    order); an id without ``*`` is kept as it is."""
    out = []
    for name in methods:
        if not (is_agent(name) and name.endswith("/seed_*")):
            out.append(name)
            continue
        run = Path(name.removeprefix("ours:")).parent
        found = [f"ours:{p}" for p in run.glob("seed_*") if p.is_dir()]
        if not found:
            raise AvosError(f"{run}: no seed_K folders for {name}; give a run folder written by `avos train`.")
        out += sorted(found, key=lambda m: seed_of(m)[1])
    return out


def same_agent(a: str, b: str) -> bool:
    """Whether two ``ours:RUN`` ids name the same run folder (``ours:runs/x`` and ``ours:./runs/x/``)."""
    return Path(a.removeprefix("ours:")) == Path(b.removeprefix("ours:"))


def method_order(methods: Sequence[str]) -> list[str]:
    """``methods`` in the paper's row order: ours first, then the baselines as in Tables I–IV. One seed's agent
    (``ours:RUN/seed_K``) is left out: the tables and figures show the run's kept seed, and the seeds have their
    own table (:mod:`avos.report.seeds`)."""
    known = list(METHOD_LABELS)

    def rank(name: str) -> tuple[int, int]:
        if is_agent(name):
            return 0, 0
        return (1, known.index(name)) if name in known else (2, 0)

    return sorted((m for m in dict.fromkeys(methods) if seed_of(m) is None), key=rank)


def method_label(name: str, names: Sequence[str] = ()) -> str:
    """The display name of method id ``name``.

    Parameters
    ----------
    name
        A method id: ``ours:RUN`` or a baseline's name.
    names
        All method ids shown together: when they hold several agent runs, each is "Ours (<run folder name>)";
        otherwise the agent is "Ours".

    Returns
    -------
    str
        "Ours", "Ours (run)", a baseline's name as in the paper ("Random nav.") or ``name`` itself when unknown.
    """
    if is_agent(name):
        runs = {n for n in names if is_agent(n)} | {name}
        return "Ours" if len(runs) <= 1 else f"Ours ({Path(name.removeprefix('ours:')).name})"
    return METHOD_LABELS.get(name, name)
