"""One compiled function calling a sequence of step laws: the loop's compiled tick.

A :class:`CompiledLaw` is a step law (``law(tick, time_s, *args)``, a ``numba.njit``
function, see the step laws of :mod:`mhi_mujoco.kernels.laws`) with the arguments its
component bound for a run. :func:`fuse` writes the source of a module whose function
calls a sequence of them in order, their arguments gathered in one ``StructRef`` (a
call unboxes one object, not one per array), imports it from the kernels' cache folder
(numba caches it there, keyed over the generated source and the laws' own source
files, so that a changed law is never served stale) and returns the function with its
state: one call from Python runs every law of the tick.

An argument may also be one of the per-call values the fused function takes after
``tick`` and ``time_s``, named by :data:`PER_CALL` (``PerCall("target")`` reads the
``target`` given at each call): what changes from tick to tick without being an array
the law could keep.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numba
import numpy as np

# The values a fused tick takes at each call, after (tick, time_s): the operator's hand
# target at this tick (n, 3) and the script's phase index (n,).
PER_CALL = ("target", "phase")


@dataclasses.dataclass(frozen=True)
class PerCall:
    """An argument read at each call of the fused tick (one of :data:`PER_CALL`)."""

    name: str

    def __post_init__(self) -> None:
        if self.name not in PER_CALL:
            raise ValueError(f"per-call argument {self.name!r}: must be one of {PER_CALL}")


@dataclasses.dataclass(frozen=True, eq=False)
class CompiledLaw:
    """A step law and the arguments a component bound for it for one run.

    Attributes:
      law: a ``numba.njit`` function of ``(tick, time_s, *args)`` (its return is ignored).
      args: what follows ``tick`` and ``time_s``: arrays the law reads and writes in
        place, numbers, or :class:`PerCall` values.
      name: what the law is, for messages.
      output: the array the law leaves its result in, where its kind has one (an
        estimator's pose, (n, 3)).
      guard: the law returns whether the tick may go on; when it returns False the
        fused tick stops there and returns the law's index (the laws after it are not
        called).
    """

    law: Any
    args: tuple[Any, ...] = ()
    name: str = ""
    output: Any = None
    guard: bool = False

    def __post_init__(self) -> None:
        if not hasattr(self.law, "py_func"):
            raise TypeError(
                f"compiled law {self.name or self.law!r}: must be a numba.njit function"
            )


def fuse(segments: Sequence[Sequence[CompiledLaw]], cache: Path) -> tuple[Callable[..., int], Any]:
    """The compiled function that calls the laws of ``segments`` in order, each with its
    own arguments, and the state object it is called with: ``function(tick, time_s,
    target, phase, first, last, state)`` runs the segments ``first`` to ``last`` (a
    tick's cuts: the whole tick, or its parts around a call back into Python) and
    returns −1 when every law ran, or the index (over all the segments' laws, in order)
    of the guard law that returned False (the laws after it did not run).

    The laws' bound arguments travel in one ``numba`` structure (a ``StructRef`` of
    one field per bound number, and per array, each array once however many laws bind
    it), so that a call unboxes one object, not one per array: a fused tick's call costs
    about a microsecond, however many arrays its laws bind.

    Args:
      segments: the step laws, in the order they run, cut where a caller may start or
        stop.
      cache: the folder where the generated source and numba's cache go.
    """
    laws = [law for segment in segments for law in segment]
    values, slots = _fields(laws)
    signature = (
        cache,
        tuple(map(len, segments)),
        tuple((law.law, law.guard) for law in laws),
        tuple(map(tuple, slots)),
        tuple(map(_kind, values)),
    )
    module = _FUSED.get(signature)
    if module is None:
        module = _FUSED[signature] = _module(segments, values, slots, cache)
    return module.fused_tick, module.make(*values)


def _fields(laws: Sequence[CompiledLaw]) -> tuple[list[Any], list[list[int | str]]]:
    """The state's fields (every bound argument once: an array bound by several laws is
    one field) and, per law, where each of its arguments comes from: a field's index,
    or a per-call value's name."""
    values: list[Any] = []
    index: dict[int, int] = {}
    slots: list[list[int | str]] = []
    for law in laws:
        slot: list[int | str] = []
        for arg in law.args:
            if isinstance(arg, PerCall):
                slot.append(arg.name)
                continue
            key = id(arg) if isinstance(arg, np.ndarray) else None
            if key is None or key not in index:
                values.append(arg)
                if key is not None:
                    index[key] = len(values) - 1
            slot.append(len(values) - 1 if key is None else index[key])
        slots.append(slot)
    return values, slots


def _kind(value: Any) -> Any:
    """What a field's numba type depends on (an array's dtype, dimensions and flags)."""
    if isinstance(value, np.ndarray):
        flags = value.flags
        return (
            value.dtype.str,
            value.ndim,
            flags.c_contiguous,
            flags.f_contiguous,
            flags.writeable,
            flags.aligned,
        )
    return type(value)


def _module(segments, values: list[Any], slots: list[list[int | str]], cache: Path) -> Any:
    """The generated module of these laws (written, or found, under ``cache``)."""
    laws = [law for segment in segments for law in segment]
    owner = {f: k for k, slot in reversed(list(enumerate(slots))) for f in slot}
    types_ = [_type_source(v, law_name(laws, owner[f])) for f, v in enumerate(values)]
    source, names = _source(segments, slots, types_)
    digest = hashlib.sha256(source.encode())
    for law in laws:  # a changed law is a new fused tick: numba's cache checks one file
        digest.update(Path(inspect.getsourcefile(law.law.py_func) or "").read_bytes())
    key = digest.hexdigest()[:20]
    return _compile(source, names, laws, cache / f"tick_{key}.py")


def law_name(laws: Sequence[CompiledLaw], k: int) -> str:
    """Law ``k``'s name, for messages."""
    law = laws[k]
    return law.name or law.law.py_func.__qualname__


def _type_source(value: Any, law: str) -> str:
    """The numba type of a bound argument, as source."""
    if isinstance(value, np.ndarray):
        dtype = f"numba.from_dtype(np.dtype({value.dtype.str!r}))"
        t = numba.typeof(value)
        return (
            f"types.Array({dtype}, {t.ndim}, {t.layout!r}, readonly={not t.mutable}, "
            f"aligned={t.aligned})"
        )
    if isinstance(value, bool | np.bool_):
        return "types.boolean"
    if isinstance(value, int | np.integer):
        return "types.int64"
    if isinstance(value, float | np.floating):
        return "types.float64"
    raise TypeError(
        f"compiled law {law!r}: an argument of type {type(value).__name__}; "
        "allowed: numpy arrays, bool, int, float"
    )


def _source(
    segments: Sequence[Sequence[CompiledLaw]], slots: list[list[int | str]], types_: list[str]
) -> tuple[str, list[tuple[str, str]]]:
    """The fused tick's module source, and the (module, name) of each law it imports."""
    fields = [f"f{f}" for f in range(len(types_))]
    lines, names, k = [], [], 0
    for number, segment in enumerate(segments):
        lines.append(f"    if first <= {number} <= last:")
        for law in segment:
            py = law.law.py_func
            names.append((py.__module__, py.__qualname__))
            args = ["tick", "time_s"]
            args += [a if isinstance(a, str) else f"state.f{a}" for a in slots[k]]
            call = f"law{k}({', '.join(args)})"
            if law.guard:
                lines.append(f"        if not {call}:\n            return {k}")
            else:
                lines.append(f"        {call}")
            k += 1
        if not segment:
            lines.append("        pass")
    lines.append("    return -1")
    imports = [f"from {m} import {n} as law{k}" for k, (m, n) in enumerate(names)]
    spec = ",\n".join(f"    ({f!r}, {t})" for f, t in zip(fields, types_, strict=True))
    make = [f"    state.{f} = {f}" for f in fields]
    source = "\n".join(
        [
            '"""A fused haptic tick, written by mhi_mujoco.kernels.fuse."""',
            "import numba",
            "import numpy as np",
            "from numba.core import types",
            "from numba.experimental import structref",
            *imports,
            "",
            "",
            "@structref.register",
            "class StateType(types.StructRef):",
            "    def preprocess_fields(self, fields):",
            "        return tuple((n, types.unliteral(t)) for n, t in fields)",
            "",
            "",
            "class State(structref.StructRefProxy):",
            "    pass",
            "",
            "",
            "structref.define_boxing(StateType, State)",
            f"STATE = StateType([\n{spec}\n])" if fields else "STATE = StateType([])",
            "",
            "",
            "@numba.njit(cache=True)",
            f"def make({', '.join(fields)}):",
            "    state = structref.new(STATE)",
            *make,
            "    return state",
            "",
            "",
            "@numba.njit(cache=True)",
            f"def fused_tick(tick, time_s, {', '.join(PER_CALL)}, first, last, state):",
            *lines,
            "",
        ]
    )
    return source, names


def _compile(source: str, names, laws, path: Path) -> Any:
    """Write ``source`` to ``path`` (once) and import it from there, so that numba
    caches its functions beside it."""
    for law, (module, name) in zip(laws, names, strict=True):
        if getattr(sys.modules.get(module), name.split(".")[0], None) is None:
            raise TypeError(
                f"compiled law {law.name or name!r}: must be importable as {module}.{name}"
            )
    if not path.exists() or path.read_text(encoding="utf-8") != source:
        temporary = path.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_text(source, encoding="utf-8")
        temporary.replace(path)
    spec = importlib.util.spec_from_file_location(f"mhi_mujoco_fused_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # numba's cache finds the module by its name
    spec.loader.exec_module(module)
    return module


# The fused ticks compiled in this process, by key.
_FUSED: dict[tuple[Any, ...], Any] = {}
