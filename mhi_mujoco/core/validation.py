"""Checks shared by the configuration dataclasses' ``__post_init__``.

Each check raises :class:`ScenarioError` naming the field, the value seen and what
is allowed, so that a typo in a scenario file is a one-line message.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import typing
from typing import Any, Literal

import numpy as np

from mhi_mujoco.core.errors import ScenarioError


def finite_or_none(value: float | None) -> float | None:
    """``value`` as a float, or None when it is NaN or infinite (JSON has neither)."""
    return None if value is None or not math.isfinite(value) else float(value)


def require_finite(field: str, value: float) -> None:
    if not math.isfinite(value):
        raise ScenarioError(f"{field} = {value!r}: must be a finite number")


def require_positive(field: str, value: float) -> None:
    require_finite(field, value)
    if value <= 0:
        raise ScenarioError(f"{field} = {value!r}: must be > 0")


def require_non_negative(field: str, value: float) -> None:
    require_finite(field, value)
    if value < 0:
        raise ScenarioError(f"{field} = {value!r}: must be >= 0")


def require_range(field: str, value: float, low: float, high: float) -> None:
    """Require ``low <= value <= high``."""
    require_finite(field, value)
    if not low <= value <= high:
        raise ScenarioError(f"{field} = {value!r}: must be in [{low:g}, {high:g}]")


def require_choice(field: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ScenarioError(f"{field} = {value!r}: must be one of {', '.join(choices)}")


# A name that also names an output folder.
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def require_name(field: str, value: str) -> None:
    """Require 1 to 64 letters, digits, '_', '-' or '.', starting with a letter or digit."""
    if not _NAME.fullmatch(value):
        raise ScenarioError(
            f"{field} = {value!r}: use 1 to 64 letters, digits, '_', '-' or '.', "
            "starting with a letter or digit (it names the output folder)"
        )


def require_one_line(field: str, value: str) -> None:
    """Require one line of at most 500 characters."""
    if len(value) > 500 or "\n" in value:
        raise ScenarioError(f"{field}: one line of at most 500 characters")


def require_all(name: str, values: np.ndarray, ok: np.ndarray, allowed: str) -> None:
    """Raise naming the argument and its first value outside ``allowed`` (``ok`` False)."""
    if not np.all(ok):
        bad = values[~ok] if values.ndim else values
        raise ScenarioError(f"{name} = {float(np.ravel(bad)[0])!r}: must be {allowed}")


def as_array(name: str, value: Any, allowed: Literal["> 0", ">= 0", "finite"]) -> np.ndarray:
    """``value`` as a float array, every element finite (and > 0 or >= 0), or a one-line
    error naming ``name`` and the first value that is not."""
    a = np.asarray(value, dtype=float)
    finite = np.isfinite(a)
    ok = {"> 0": finite & (a > 0), ">= 0": finite & (a >= 0), "finite": finite}[allowed]
    require_all(
        name, a, np.asarray(ok), "a finite number" + ("" if allowed == "finite" else f" {allowed}")
    )
    return a


# --- checks declared beside a configuration's fields ---
#
#     max_speed_m_per_s: Annotated[float, Range(1e-6, 5.0)] = 0.4
#
# and run by ``check_fields(self, "platform.")`` in its ``__post_init__``, and by
# ``core.components.params_from_table`` for every component's ``Params`` (a plug-in need
# not call it): the range is written once, beside the field, and the message names the
# full dotted key.


class FieldCheck:
    """A check declared beside a field: called with the field's dotted key and its value,
    it raises :class:`ScenarioError` for a value it refuses. Subclass it for a check of
    your own (a plug-in may); every ``FieldCheck`` in a field's ``Annotated`` is run."""

    def __call__(self, field: str, value: Any) -> None:
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Range(FieldCheck):
    """``low <= value <= high`` (and finite)."""

    low: float
    high: float

    def __call__(self, field: str, value: Any) -> None:
        require_range(field, value, self.low, self.high)


@dataclasses.dataclass(frozen=True)
class Positive(FieldCheck):
    """``value > 0`` (and finite)."""

    def __call__(self, field: str, value: Any) -> None:
        require_positive(field, value)


@dataclasses.dataclass(frozen=True)
class NonNegative(FieldCheck):
    """``value >= 0`` (and finite)."""

    def __call__(self, field: str, value: Any) -> None:
        require_non_negative(field, value)


@dataclasses.dataclass(frozen=True)
class Finite(FieldCheck):
    """A finite number."""

    def __call__(self, field: str, value: Any) -> None:
        require_finite(field, value)


@dataclasses.dataclass(frozen=True)
class Choice(FieldCheck):
    """One of ``choices``."""

    choices: tuple[str, ...]

    def __call__(self, field: str, value: Any) -> None:
        require_choice(field, value, self.choices)


@dataclasses.dataclass(frozen=True)
class Name(FieldCheck):
    """A name that also names an output folder (see :func:`require_name`)."""

    def __call__(self, field: str, value: Any) -> None:
        require_name(field, value)


@dataclasses.dataclass(frozen=True)
class OneLine(FieldCheck):
    """One line of at most 500 characters."""

    def __call__(self, field: str, value: Any) -> None:
        require_one_line(field, value)


CHECKS = (Range, Positive, NonNegative, Finite, Choice, Name, OneLine)  # the built-in ones


@functools.cache
def field_checks(cls: type) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """Each field of ``cls`` with the checks its annotation declares (``Annotated``)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    out = []
    for field in dataclasses.fields(cls):
        hint: Any = hints.get(field.name)
        if typing.get_origin(hint) is typing.Annotated:
            checks = tuple(m for m in hint.__metadata__ if isinstance(m, FieldCheck))
            if checks:
                out.append((field.name, checks))
    return tuple(out)


def check_fields(cfg: Any, prefix: str) -> None:
    """Run the checks declared beside ``cfg``'s fields, naming ``<prefix><field>``.

    Raises:
      ScenarioError: the first field whose value a check refuses, in field order.
    """
    cls: type = type(cfg)
    for name, checks in field_checks(cls):
        value = getattr(cfg, name)
        for check in checks:
            check(f"{prefix}{name}", value)
