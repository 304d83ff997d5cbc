"""How methods are shown: one display name per method id (``ours:RUN`` → "Ours", ``random-unvisited`` →
"Random nav.") and the paper's row order. Tables, figure legends and episode captions all use these.
"""

from __future__ import annotations

from collections.abc import Sequence

from avos.policy import parse_method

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

# the baselines that declare above a confidence threshold → the protocol whose validation tasks choose it
THRESHOLD_METHODS = {"random-threshold": "search", "certainty-threshold": "termination"}


def method_order(methods: Sequence[str]) -> list[str]:
    """``methods`` in the paper's row order: ours first, then the baselines as in Tables I–IV. One seed's agent
    (``ours:RUN/seed_K``) is left out: the tables and figures show the run's kept seed, and the seeds have their
    own table (:mod:`avos.report.seeds`)."""
    known = list(METHOD_LABELS)

    def rank(name: str) -> tuple[int, int]:
        if parse_method(name).is_agent:
            return 0, 0
        return (1, known.index(name)) if name in known else (2, 0)

    return sorted((m for m in dict.fromkeys(methods) if parse_method(m).seed is None), key=rank)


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
    spec = parse_method(name)
    if spec.is_agent:
        runs = {n for n in names if parse_method(n).is_agent} | {name}
        return "Ours" if len(runs) <= 1 else f"Ours ({spec.folder.name})"
    return METHOD_LABELS.get(name, name)
