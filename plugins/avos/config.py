"""Typed configuration: pydantic models loaded from YAML, with ``--set key=value`` overrides.

Unknown keys and bad values are refused with one sentence that names where the key came from (the YAML file,
or ``--set``), the key, and for an unknown key the nearest valid one.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from avos import AvosError

M = TypeVar("M", bound=BaseModel)


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


def _set_dotted(tree: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = tree
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise AvosError(f"--set {dotted}: '{key}' is not a section; use a key inside a section.")
    node[keys[-1]] = value


def parse_overrides(overrides: list[str] | None) -> dict:
    """Turn ``["a.b=1", "c=x"]`` into a nested dict, each value parsed as YAML."""
    tree: dict = {}
    for item in overrides or []:
        if "=" not in item:
            raise AvosError(f"--set {item!r}: expected key=value, e.g. --set train.total_steps=1000.")
        key, raw = item.split("=", 1)
        _set_dotted(tree, key.strip(), yaml.safe_load(raw))
    return tree


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def format_override(key: str, value: Any) -> str:
    """``key=value`` as :func:`parse_overrides` reads it back (``1e-05`` alone would be read as a string)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1_000_000).strip()
    return f"{key}={text.removesuffix('...').strip()}"


def load_config(
    model: type[M],
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    overrides_source: str = "--set",
) -> M:
    """Load ``model`` from a YAML file (or its defaults) and apply ``key=value`` overrides.

    Parameters
    ----------
    model
        The pydantic model class (a :class:`Strict` subclass).
    path
        YAML file (``extends: OTHER.yaml`` in it merges the file under another); ``None`` uses the model's
        defaults.
    overrides
        ``dotted.key=value`` strings; values are parsed as YAML scalars or lists.
    overrides_source
        Where the overrides came from, as an error names it (``--set``, or a sweep's space file).

    Raises
    ------
    AvosError
        Naming the file and the first offending key.
    """
    # (source, keys it sets), applied in this order: the last base file first, the overrides last
    layers = [*(config_files(Path(path)) if path else []), (overrides_source, parse_overrides(overrides))]
    data = {}
    for _, tree in layers:
        data = _merge(data, tree)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(str(p) for p in err["loc"])
        key = ".".join(loc) or "(top level)"
        # the last layer that sets the key: the overrides, the file given, or the base file that does
        where = next((str(source) for source, tree in reversed(layers) if _holds(tree, loc)),
                     str(path) if path else "defaults")  # fmt: skip
        if err["type"] == "extra_forbidden":
            near = nearest_key(model, loc)
            hint = f"did you mean '{near}'?" if near else "remove it or check its spelling."
            raise AvosError(f"{where}: unknown config key '{key}'; {hint}") from exc
        raise AvosError(f"{where}: bad value for '{key}': {err['msg']}.") from exc


def config_files(path: Path, _seen: tuple[Path, ...] = ()) -> list[tuple[Path, dict]]:
    """A YAML config file and each file it extends (``extends: OTHER.yaml``, relative to the file), the last base
    first, each with the keys it sets itself (without ``extends``).

    ``extends`` lets a variant name only what it changes, each change beside its reason.
    """
    if not path.is_file():
        raise AvosError(f"{path}: config file not found; pass an existing YAML file (see configs/).")
    if path.resolve() in _seen:
        raise AvosError(f"{path}: 'extends' leads back to this file; remove the loop.")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise AvosError(f"{path}: not valid YAML ({exc.__class__.__name__}); fix the file.") from exc
    if not isinstance(data, dict):
        raise AvosError(f"{path}: the top level must be a mapping of keys to values.")
    base = data.pop("extends", None)
    if base is None:
        return [(path, data)]
    if not isinstance(base, str):
        raise AvosError(f"{path}: 'extends' must be the path of another config file, e.g. extends: pqn.yaml.")
    return [*config_files(path.parent / base, (*_seen, path.resolve())), (path, data)]


def _holds(tree: dict, loc: tuple[str, ...]) -> bool:
    """Whether the nested dict ``tree`` sets the dotted key ``loc`` (or a key inside it)."""
    node: Any = tree
    for key in loc:
        if not isinstance(node, dict) or key not in node:
            return False
        node = node[key]
    return bool(loc)


def nearest_key(model: type[BaseModel], loc: tuple[str, ...]) -> str | None:
    """The valid dotted key nearest in spelling to the unknown key ``loc`` of ``model``, or None.

    Parameters
    ----------
    model
        The config model.
    loc
        The unknown key's path (``("train", "totl_steps")``); its parents must be sections of ``model``.
    """
    section: Any = model
    for key in loc[:-1]:
        field = section.model_fields.get(key) if isinstance(section, type) else None
        section = field.annotation if field is not None else None
        if not (isinstance(section, type) and issubclass(section, BaseModel)):
            return None
    close = difflib.get_close_matches(loc[-1], list(section.model_fields), n=1)
    return ".".join((*loc[:-1], close[0])) if close else None


def dump_config(config: BaseModel) -> str:
    """The resolved config as YAML, to be written next to a run's outputs."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
