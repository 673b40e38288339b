"""Refuse a value of an enumerated (``Literal``) dataclass field that is not one of its options, or of a
numeric field outside its sign."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Literal, get_args, get_origin, get_type_hints

from uav_jsbsim.errors import UserError


@functools.cache
def _choices(cls: type) -> dict[str, tuple[Any, ...]]:
    hints = get_type_hints(cls)
    return {
        f.name: get_args(hints[f.name])
        for f in dataclasses.fields(cls)
        if get_origin(hints[f.name]) is Literal
    }


def check_choices(obj: Any, section: str) -> None:
    """Raise :class:`UserError` naming ``section.field`` and the valid options for a value not among them."""
    for name, options in _choices(type(obj)).items():
        value = getattr(obj, name)
        if not any(value == o and type(value) is type(o) for o in options):
            raise UserError(
                f"{section}.{name} = {value!r} is not allowed; use one of {', '.join(map(repr, options))}"
            )


def check_signs(
    obj: Any, section: str, positive: tuple[str, ...], non_negative: tuple[str, ...] = ()
) -> None:
    """Raise :class:`UserError` naming ``section.field`` for a value of ``positive`` not a finite number > 0,
    or of ``non_negative`` not one >= 0; None passes (the mission's "derive from the aircraft")."""
    for name in (*positive, *non_negative):
        value = getattr(obj, name)
        if value is None:
            continue
        if name in positive and not (math.isfinite(value) and value > 0):
            raise UserError(f"{section}.{name} must be a positive number, got {value!r}")
        if not (math.isfinite(value) and value >= 0):
            raise UserError(f"{section}.{name} must be a number >= 0, got {value!r}")
