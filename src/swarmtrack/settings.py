"""One validation path for every config dataclass (``EnvConfig``, ``TrainConfig``, the learners' configs).

Each class's ``__post_init__`` first calls :func:`check_fields`, which checks every field's value
against the field's declared type and stores it in that type (``typed_value``: 3.0 from YAML becomes
3 for an int, 1 becomes 1.0 for a float, a numpy scalar a plain one, 1/0 a switch), and then against
the field's :class:`Bound`, if the class (or a base class) names one in its ``BOUNDS``. Only rules
that tie two fields together (``batch_size <= buffer_size``) are left to the class's own code. Every
failure is a :class:`~swarmtrack.errors.SwarmtrackError` naming the field.
"""

from __future__ import annotations

import functools
import math
import types
import typing
from dataclasses import dataclass, fields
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


@dataclass(frozen=True)
class Bound:
    """The values a field may hold beyond its type: an interval (either end open, closed or absent), or
    a set of words. ``None`` always passes (the type decides whether a field may be none)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    def check(self, name: str, value: Any) -> None:
        if value is None:
            return
        if self.choices:
            bad = value not in self.choices
        else:
            too_low = self.low is not None and (value <= self.low if self.low_open else value < self.low)
            too_high = self.high is not None and (value >= self.high if self.high_open else value > self.high)
            bad = too_low or too_high
        if bad:
            raise SwarmtrackError(f"{name} must be {self}, got {value!r}")

    def __str__(self) -> str:
        """The allowed values as the error line and ``swarmtrack config`` write them: "> 0", "in (0, 1]"."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"


def above(low: float) -> Bound:
    """> low."""
    return Bound(low, low_open=True)


def at_least(low: float) -> Bound:
    """>= low."""
    return Bound(low)


def between(low: float, high: float, *, low_open: bool = False, high_open: bool = False) -> Bound:
    """In [low, high] by default; either end open on request."""
    return Bound(low, high, low_open, high_open)


def one_of(choices: tuple[str, ...]) -> Bound:
    return Bound(choices=tuple(choices))


@functools.cache
def bounds_of(cls: type) -> dict[str, Bound]:
    """The ``BOUNDS`` of a config class and of its bases, a subclass's entry winning (worked out once per
    class; read it, do not change it)."""
    out: dict[str, Bound] = {}
    for klass in reversed(cls.__mro__):
        out.update(vars(klass).get("BOUNDS", {}))
    unknown = set(out) - {f.name for f in fields(cls)}
    if unknown:  # a typo in BOUNDS would silently check nothing
        raise TypeError(f"{cls.__name__}.BOUNDS names no field: {', '.join(sorted(unknown))}")
    return out


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def check_fields(instance: Any, prefix: str = "") -> None:
    """Check and convert every field of a (possibly frozen) dataclass instance by its declared type, then
    check it against its ``Bound``; ``prefix`` goes before the field's name in messages (``train.``)."""
    cls = type(instance)
    hints, bounds = _field_types(cls), bounds_of(cls)
    for f in fields(instance):
        value = typed_value(prefix + f.name, getattr(instance, f.name), hints[f.name])
        if f.name in bounds:
            bounds[f.name].check(prefix + f.name, value)
        object.__setattr__(instance, f.name, value)
