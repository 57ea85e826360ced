"""The base of every config section: strict, frozen, one-line errors, short reprs."""

from __future__ import annotations

import reprlib
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

from coopnav.config._errors import config_error
from coopnav.errors import ConfigError


class Section(BaseModel):
    """A config section: unknown keys, wrong types and NaN are refused; values are frozen.

    Building one with a bad value raises :class:`coopnav.errors.ConfigError`, one line naming
    the dotted key and the problem, not pydantic's ``ValidationError``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as err:
            raise config_error(err, type(self)) from None

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any) -> Self:
        """Validate a mapping; a bad value raises :class:`coopnav.errors.ConfigError`."""
        try:
            return super().model_validate(obj, **kwargs)
        except ValidationError as err:
            raise config_error(err, cls) from None

    def __repr__(self) -> str:
        try:
            default = type(self)()
        except ConfigError:  # a section with required fields: every value is news
            return super().__repr__()
        changed = changed_leaves(default, self)
        shown = ", ".join(f"{key}={reprlib.repr(value)}" for key, value in changed[:4])
        more = f", ... {len(changed) - 4} more" if len(changed) > 4 else ""
        return f"{type(self).__name__}({shown or 'defaults'}{more})"

    def __str__(self) -> str:
        return repr(self)

    @field_validator("*", mode="before")
    @classmethod
    def _no_boolean_as_number(cls, value: object, info: ValidationInfo) -> object:
        # pydantic's lax mode reads true as 1: `--set scenario.n_uavs=true` would fly one UAV.
        if isinstance(value, bool) and info.field_name is not None \
                and cls.model_fields[info.field_name].annotation is not bool:
            raise ValueError("expected a number or a name, not true/false")
        return value



def changed_leaves(default: BaseModel, model: BaseModel) -> list[tuple[str, Any]]:
    """``(dotted key, value)`` of every leaf of ``model`` that differs from ``default``."""
    before = leaves(default.model_dump(mode="json"))
    return [(key, value) for key, value in leaves(model.model_dump(mode="json")).items()
            if before.get(key, object()) != value]


def leaves(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(leaves(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out
