"""The baselines of docs/guides/task.md ("Baselines and evaluations") behind one interface (:class:`Policy`), found by
name with :func:`make_policy`."""

from __future__ import annotations

from collections.abc import Callable

from pydantic import ValidationError

from avos import AvosError
from avos.baselines.aic import AicPolicy, train_aic
from avos.baselines.base import BaselinesConfig, BayesianConfig, PolicyContext
from avos.baselines.bayesian import BayesianPolicy
from avos.baselines.simple import (
    ForwardPolicy,
    RandomPolicy,
    RandomUnvisitedPolicy,
    RotatingPolicy,
    ThresholdPolicy,
)
from avos.policy import Policy, UnknownMethodError

POLICIES: dict[str, Callable[..., Policy]] = {
    "random": RandomPolicy,
    "random-threshold": ThresholdPolicy,
    "bayesian": BayesianPolicy,
    "rotating": RotatingPolicy,
    "random-unvisited": RandomUnvisitedPolicy,
    "forward": ForwardPolicy,
    "aic": AicPolicy,
    "certainty-threshold": lambda context: ThresholdPolicy(context, name="certainty-threshold"),
}


def make_policy(name: str, context: PolicyContext, **options) -> Policy:
    """The baseline ``name`` built for ``context``.

    Parameters
    ----------
    name
        One of :data:`POLICIES`: random, random-threshold, bayesian, rotating, random-unvisited, forward, aic,
        certainty-threshold.
    context
        The store, the world (for bayesian) and the config.
    options
        Overrides of ``context.config`` fields for this policy only (e.g. ``threshold=0.5``).

    Raises
    ------
    AvosError
        For an unknown name (listing the names), a bad option, or what the policy lacks (world, weights).
    """
    if name not in POLICIES:
        raise UnknownMethodError(f"unknown method {name!r}; use one of {', '.join(POLICIES)}.")
    if options:
        fields = BaselinesConfig.model_fields
        unknown = sorted(set(options) - set(fields))
        if unknown:
            raise AvosError(f"method {name}: unknown option {unknown[0]!r}; use one of {', '.join(fields)}.")
        try:
            config = BaselinesConfig.model_validate({**context.config.model_dump(), **options})
        except ValidationError as exc:
            err = exc.errors()[0]
            key = ".".join(str(p) for p in err["loc"])
            raise AvosError(f"method {name}: bad value for option '{key}': {err['msg']}.") from None
        context = PolicyContext(context.store, context.world, config)
    return POLICIES[name](context)


__all__ = [
    "POLICIES",
    "AicPolicy",
    "BaselinesConfig",
    "BayesianConfig",
    "BayesianPolicy",
    "PolicyContext",
    "make_policy",
    "train_aic",
]
