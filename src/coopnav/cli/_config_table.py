"""The resolved config as rows of key, value, default, unit and description, for
``coopnav config show``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel

#: Unit of a config key by the suffix of its name (the project's naming rule: units in
#: names); longer suffixes first, so ``_per_m`` wins over ``_m`` and ``_ntps`` over ``_s``.
UNIT_SUFFIXES = (
    ("_per_m", "1/m"),
    ("_radps", "rad/s"),
    ("_ntps", "nT/s"),
    ("_mps", "m/s"),
    ("_dps", "deg/s"),
    ("_rps", "rad/s"),
    ("_deg", "deg"),
    ("_hz", "Hz"),
    ("_nt", "nT"),
    ("_m2", "m^2"),
    ("_km", "km"),
    ("_m", "m"),
    ("_s", "s"),
)


def unit_of(name: str) -> str:
    """The unit that the suffix of the field name ``name`` gives, or ``""``."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return ""


def config_rows(config: BaseModel) -> list[dict[str, Any]]:
    """One row per leaf key of ``config``, in the models' field order: ``key`` (dotted),
    ``value``, ``default`` (the model's own default, not a preset's), ``unit`` and
    ``description``. A nested section is walked into; a list or mapping (of sections too) is
    one leaf."""
    return list(_rows(config, ""))


def _rows(model: BaseModel, prefix: str) -> Any:
    for name, field in type(model).model_fields.items():
        value = getattr(model, name)
        key = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            yield from _rows(value, f"{key}.")
            continue
        default = field.get_default(call_default_factory=True)
        yield {"key": key, "value": _plain(value), "default": _plain(default),
               "unit": unit_of(name), "description": field.description or ""}


def _plain(value: Any) -> Any:
    """``value`` as JSON data: sections as dicts, paths as strings, tuples as lists."""
    if isinstance(value, BaseModel):
        return _plain(value.model_dump())
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def shown(value: Any) -> str:
    """A cell of the table: TOML-like (``none``, ``true``, lists in brackets)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)
