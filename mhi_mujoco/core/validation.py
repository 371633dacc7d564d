"""Checks shared by the configuration dataclasses' ``__post_init__``.

Each check raises :class:`ScenarioError` naming the field, the value seen and what
is allowed, so that a typo in a scenario file is a one-line message.
"""

from __future__ import annotations

import math
import re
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
