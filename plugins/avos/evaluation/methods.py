"""The registry of methods: one place that builds the policy of any method id, the trained agent included.

A method id parses to a :class:`~avos.policy.MethodSpec`; its ``kind`` (``ours`` or a baseline's name) picks the
builder. Baselines get a :class:`~avos.baselines.PolicyContext` (the store, its world, the baselines' config); the
agent loads its run folder (:class:`~avos.evaluation.agent.DrqnPolicy`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from avos.env import SearchTables
from avos.policy import MethodSpec, Policy, UnknownMethodError, parse_method
from avos.store import open_store

# (method id, the tables it runs on) -> its policy; MethodFactory is the registry's, tests may pass their own
PolicyFactory = Callable[[str, SearchTables], Policy]


def _agent(spec: MethodSpec, tables: SearchTables, baselines) -> Policy:
    from avos.evaluation.agent import DrqnPolicy  # torch and SB3 load only when the agent runs

    margin = baselines.declare_margin if baselines is not None else 0.0
    return DrqnPolicy(spec.folder, tables, declare_margin=margin)


def _baseline(spec: MethodSpec, tables: SearchTables, baselines) -> Policy:
    from avos.baselines import make_policy

    return make_policy(spec.kind, policy_context(tables, baselines))


def method_builders() -> dict[str, Callable[[MethodSpec, SearchTables, object], Policy]]:
    """Every method kind (``ours`` and each baseline's name) and the function that builds its policy."""
    from avos.baselines import POLICIES

    return {"ours": _agent, **dict.fromkeys(POLICIES, _baseline)}


@dataclass(frozen=True)
class MethodFactory:
    """Builds the policy of a method id; an unknown id is an :class:`~avos.policy.UnknownMethodError` listing them.

    ``baselines`` is the baselines' config (threshold, voxel size, AIC weights, ...); None: the defaults.
    """

    baselines: object | None = None

    def __call__(self, name: str, tables: SearchTables) -> Policy:
        spec = parse_method(name)
        builders = method_builders()
        if spec.kind not in builders:
            baselines = ", ".join(k for k in builders if k != "ours")
            raise UnknownMethodError(
                f"unknown method {name!r}; use one of {baselines}, or ours:RUN for the agent trained in RUN."
            )
        if spec.every_seed:
            raise UnknownMethodError(f"method {name}: expand it to its seeds first (avos.policy.expand_seeds).")
        return builders[spec.kind](spec, tables, self.baselines)


make_method = MethodFactory()


def factory_settings(factory) -> dict | None:
    """The baselines' resolved config of a :class:`MethodFactory`, for the summary (None for other factories)."""
    if not isinstance(factory, MethodFactory):
        return None
    from avos.baselines import BaselinesConfig

    return (factory.baselines or BaselinesConfig()).model_dump(mode="json")


def policy_context(tables: SearchTables, config=None):
    """What baselines may need: the store, its world (from ``store.json``'s ``world``, when it exists)."""
    from avos.baselines import BaselinesConfig, PolicyContext
    from avos.dataset import open_world

    world_path = tables.info.get("world")
    world = open_world(world_path) if world_path and Path(world_path).is_dir() else None
    return PolicyContext(store=open_store(tables.path), world=world, config=config or BaselinesConfig())
