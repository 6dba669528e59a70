"""One validation path for every config dataclass (``EnvConfig``, ``TrainConfig``, the learners' configs).

Each class's ``__post_init__`` first calls :func:`check_fields`, which checks every field's value
against the field's declared type and stores it in that type (``typed_value``: 3.0 from YAML becomes
3 for an int, 1 becomes 1.0 for a float, a numpy scalar a plain one, 1/0 a switch), and then checks
its own ranges. Every failure is a :class:`~swarmtrack.errors.SwarmtrackError` naming the field.
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import fields
from typing import Any

import numpy as np

from .errors import SwarmtrackError

MAX_MAGNITUDE = 1e12  # the largest size any real-valued setting may have: products of such values stay finite


def typed_value(name: str, value: Any, kind: Any) -> Any:
    """``value`` as a field of type ``kind`` holds it (ints for ints, numbers for floats, 1/0 for a
    switch, None where the type allows it), or SwarmtrackError naming the field."""
    options = typing.get_args(kind) if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union \
        else (kind,)
    if isinstance(value, np.generic):
        value = value.item()
    if value is None:
        if type(None) in options:
            return None
        raise SwarmtrackError(f"{name} cannot be none")
    kinds = [k for k in options if k is not type(None)]
    if bool in kinds:
        if type(value) is int and value in (0, 1):  # --set flag=1 / flag=0
            return bool(value)
        if isinstance(value, bool):
            return value
        raise SwarmtrackError(f"{name} must be true or false, got {value!r}")
    if int in kinds:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SwarmtrackError(f"{name} must be an integer, got {value!r}")
        return value
    if float in kinds:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SwarmtrackError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
            raise SwarmtrackError(f"{name} must be a finite number of reasonable size (at most {MAX_MAGNITUDE:g}), "
                                  f"got {value!r}")
        return float(value)
    if str in kinds and not isinstance(value, str):
        raise SwarmtrackError(f"{name} must be a word, got {value!r}")
    return value


def check_fields(instance: Any, prefix: str = "") -> None:
    """Check and convert every field of a (possibly frozen) dataclass instance by its declared type;
    ``prefix`` goes before the field's name in messages (``train.``)."""
    hints = typing.get_type_hints(type(instance))
    for f in fields(instance):
        object.__setattr__(instance, f.name, typed_value(prefix + f.name, getattr(instance, f.name), hints[f.name]))
