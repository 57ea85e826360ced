"""A config's problem as one line: the dotted key, the problem, the nearest known keys."""

from __future__ import annotations

import difflib
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from coopnav.errors import ConfigError

#: The key of an error of the whole config, not of one key.
TOP_LEVEL = "(top level)"
UNKNOWN_KEY = "unknown key"


def config_error(err: ValidationError, model: type[BaseModel]) -> ConfigError:
    """pydantic's first error as one line: the dotted key and the problem, with the nearest
    known keys for an unknown one."""
    first = err.errors()[0]
    loc = [str(p) for p in first["loc"]]
    inner = first.get("ctx", {}).get("error")
    if isinstance(inner, ConfigError):
        # A section's own __init__ (pydantic calls it for nested sections) failed: its key is
        # relative to the section.
        key = ".".join([*loc, *([] if inner.key == TOP_LEVEL else [inner.key])]) or TOP_LEVEL
        if inner.problem.startswith(UNKNOWN_KEY):
            return ConfigError(model.__name__, key, _unknown_key(key.split("."), model))
        return ConfigError(model.__name__, key, inner.problem)
    message = first["msg"].removeprefix("Value error, ")
    # A section's own check is located at the section; its message starts with the key.
    named = [*loc, *message.split(" ", 1)[0].split(".")]
    if first["type"] == "value_error" and _is_key(named, model):
        loc = named
    key = ".".join(loc) or TOP_LEVEL
    if first["type"] == "extra_forbidden":
        return ConfigError(model.__name__, key, _unknown_key(loc, model))
    got = f" (got {first['input']!r})" if "input" in first and first["type"] != "missing" \
        and not isinstance(first["input"], dict) else ""
    return ConfigError(model.__name__, key, f"{message}{got}")


def _unknown_key(parts: list[str], model: type[BaseModel]) -> str:
    """The problem of an unknown key: the nearest known keys, else all of its section's."""
    known = _section_fields(parts[:-1], model)
    hint = did_you_mean(parts[:-1], parts[-1], known) or f"known here: {', '.join(known)}"
    return f"{UNKNOWN_KEY}; {hint}"


def did_you_mean(section: list[str], name: str, known: list[str]) -> str:
    """``"did you mean a.b or a.c?"`` for the known keys nearest ``name``, else ``""``."""
    near = difflib.get_close_matches(name, known, n=2)
    if not near:
        return ""
    return f"did you mean {' or '.join('.'.join([*section, n]) for n in near)}?"


def _section_fields(parts: list[str], model: type[BaseModel]) -> list[str]:
    """The keys of the section at ``parts`` (list and dict entries stepped over)."""
    current: type[BaseModel] | None = model
    entry = False
    for part in parts:
        if entry:
            entry = False
            continue
        if current is None or part not in current.model_fields:
            return []
        current, entry = _inner_model(current.model_fields[part].annotation)
    return list(current.model_fields) if current is not None else []


def _inner_model(annotation: Any) -> tuple[type[BaseModel] | None, bool]:
    """The section type a field holds, and whether it holds it in a list or dict."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation, False
    origin = typing.get_origin(annotation)
    for arg in typing.get_args(annotation):
        inner, contained = _inner_model(arg)
        if inner is not None:
            return inner, contained or origin in (list, dict, tuple)
    return None, False


def _is_key(parts: list[str], root: type[BaseModel]) -> bool:
    """Whether ``parts`` is the dotted path of a field of ``root``."""
    model: type[BaseModel] | None = root
    for part in parts:
        if model is None or part not in model.model_fields:
            return False
        annotation = model.model_fields[part].annotation
        model = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) \
            else None
    return True
