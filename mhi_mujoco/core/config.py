"""Plain data (parsed TOML) into the frozen configuration dataclasses.

Every table of a scenario or experiment file is one of these dataclasses and every key
one of its fields. Building checks the keys (an unknown one is an error that lists the
valid ones) and the types; each dataclass then validates its own ranges in
``__post_init__``. A section whose keys are not all fixed fields (``[estimator]``, with
a table per estimator) parses itself through a ``from_table(data, prefix)`` classmethod.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from typing import Any, Literal, get_args, get_origin

from mhi_mujoco.core.errors import ScenarioError


def build_config(cls: type, data: Any, prefix: str = "") -> Any:
    """Validate plain data into the configuration dataclass ``cls`` (keys, types, ranges).

    Args:
      cls: a frozen configuration dataclass.
      data: parsed TOML.
      prefix: dotted path of ``data`` in its file, for messages (``"protocol."``).

    Raises:
      ScenarioError: an unknown key, a wrong type or a value out of range, in one line.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{prefix.rstrip('.') or 'scenario'} = {data!r}: must be a table")
    custom = getattr(cls, "from_table", None)
    if custom is not None:
        return custom(data, prefix)
    hints = _type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    kwargs = {}
    for key, value in data.items():
        if key not in names or key == "source_dir":
            raise ScenarioError(unknown_key(prefix, key, cls))
        kwargs[key] = convert(hints[key], value, f"{prefix}{key}")
    return cls(**kwargs)


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints`` of a configuration class, evaluated once per class (a sweep
    builds thousands of scenarios)."""
    return typing.get_type_hints(cls)


def unknown_key(prefix: str, key: str, cls: type, extra: str = "") -> str:
    """The message for a key that ``cls`` has no field for."""
    valid = ", ".join(f.name for f in dataclasses.fields(cls) if f.init and f.name != "source_dir")
    where = f"[{prefix.rstrip('.')}]" if prefix else "the top level"
    return f"unknown key '{prefix}{key}' in {where}; valid keys: {valid or '(none)'}{extra}"


def type_name(hint: Any) -> str:
    origin = get_origin(hint)
    if origin is Literal:
        return "one of " + ", ".join(map(str, get_args(hint)))
    if origin is tuple:
        return "a list"
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        hint, str(hint)
    )


def convert(hint: Any, value: Any, field: str) -> Any:
    """Check and convert one value to the type ``hint`` names; ``field`` is its dotted key."""
    origin = get_origin(hint)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return build_config(hint, value, field + ".")
    if origin in (typing.Union, types.UnionType):
        options = [a for a in get_args(hint) if a is not type(None)]
        return convert(options[0], value, field)
    if origin is Literal:
        if value not in get_args(hint):
            raise ScenarioError(f"{field} = {value!r}: must be {type_name(hint)}")
        return value
    if origin is tuple:
        args = get_args(hint)
        if not isinstance(value, list):
            raise ScenarioError(f"{field} = {value!r}: must be a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert(args[0], v, f"{field}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{field} = {value!r}: must be a list of {len(args)} values")
        pairs = enumerate(zip(args, value, strict=True))
        return tuple(convert(a, v, f"{field}[{i}]") for i, (a, v) in pairs)
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{field} = {value!r}: must be true or false")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{field} = {value!r}: must be a number")
        try:
            value = float(value)
        except OverflowError:
            raise ScenarioError(f"{field} = {value!r}: too large") from None
        if not math.isfinite(value):
            raise ScenarioError(f"{field} = {value!r}: must be a finite number")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{field} = {value!r}: must be an integer")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{field} = {value!r}: must be a string")
        return value
    raise ScenarioError(f"{field}: unsupported type {hint}")  # pragma: no cover
