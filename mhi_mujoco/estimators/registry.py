"""Which estimators exist: the built-ins, those a script registers, and installed plug-ins.

An estimator is found by name. Built-ins register themselves when the package is
imported, through :func:`register_estimator`, the same function a script calls;
installed packages join through the entry-point group ``mhi_mujoco.estimators``, whose
entry points name the class (``my_estimator = "my_package.module:MyEstimator"``), so
that ``pip install`` makes ``--estimator my_estimator`` work with no edit to mhi-mujoco.
Entry points are listed by name without importing them; a plug-in is imported the first
time it is used.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import re

from mhi_mujoco.errors import EstimatorError, ScenarioError

ENTRY_POINT_GROUP = "mhi_mujoco.estimators"

# Lower-case words joined by '_': a valid TOML bare key, file name and entity path.
_NAME = re.compile(r"[a-z][a-z0-9_]{0,47}")
# Keys of [estimator] that are not estimator tables.
_RESERVED = ("name", "gain", "all")

_registered: dict[str, type] = {}  # built-ins, then scripts, in registration order
_builtin: list[str] = []
_entry_points: dict[str, importlib.metadata.EntryPoint] | None = None  # scanned once
_ignored: dict[str, str] = {}  # entry points that cannot be used, and why
_loaded: dict[str, type] = {}


def register_estimator(name: str, cls: type, *, replace: bool = False) -> None:
    """Make ``cls`` selectable as ``estimator.name = name`` (and ``--estimator name``).

    Args:
      name: lower-case letters, digits and '_', starting with a letter.
      cls: a class following the :class:`~mhi_mujoco.Estimator` contract.
      replace: allow replacing an estimator registered under the same name.

    Raises:
      EstimatorError: a bad name, a name already taken, or a class that does not follow
        the contract.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or name in _RESERVED:
        raise EstimatorError(
            f"estimator name {name!r}: use lower-case letters, digits and '_', starting with "
            f"a letter, at most 48 characters, and none of {', '.join(_RESERVED)}"
        )
    if name in _registered and not replace and _registered[name] is not cls:
        raise EstimatorError(
            f"estimator {name!r} is already registered ({_describe(_registered[name])}); "
            "pass replace=True to replace it"
        )
    check_contract(name, cls)
    _registered[name] = cls


def _register_builtin(name: str, cls: type) -> None:
    register_estimator(name, cls)
    _builtin.append(name)


def builtin_estimators() -> tuple[str, ...]:
    """The built-in estimators' names, in their documented order."""
    return tuple(_builtin)


def registered_estimators() -> tuple[str, ...]:
    """Every selectable estimator's name: built-ins first, then the others by name."""
    others = sorted((set(_registered) | set(_plugin_entry_points())) - set(_builtin))
    return (*_builtin, *others)


def get_estimator(name: str) -> type:
    """The class registered as ``name`` (importing its plug-in on first use).

    Raises:
      ScenarioError: no estimator has that name (the message lists every one).
      EstimatorError: its plug-in cannot be imported or does not follow the contract.
    """
    if name in _registered:
        return _registered[name]
    if name in _loaded:
        return _loaded[name]
    entry = _plugin_entry_points().get(name)
    if entry is None:
        raise ScenarioError(unknown_estimator("estimator.name", name))
    try:
        cls = entry.load()
    except Exception as error:  # a broken plug-in: say which, and why, in one line
        message = " ".join(str(error).split())
        raise EstimatorError(
            f"estimator {name!r}: its entry point {entry.value!r} (group {ENTRY_POINT_GROUP}) "
            f"cannot be loaded: {type(error).__name__}: {message}"
        ) from None
    check_contract(name, cls, f" (entry point {entry.value!r})")
    _loaded[name] = cls
    return cls


def unknown_estimator(field: str, name: object) -> str:
    """The message for a name that no estimator has."""
    return (
        f"{field} = {name!r}: not a registered estimator; registered: "
        f"{', '.join(registered_estimators())} (plug-ins join through the entry-point "
        f"group {ENTRY_POINT_GROUP})"
    )


def require_registered(field: str, name: object) -> str:
    """``name`` if an estimator has it, else a ScenarioError listing them all."""
    if not isinstance(name, str) or name not in registered_estimators():
        raise ScenarioError(unknown_estimator(field, name))
    return name


def check_contract(name: str, cls: object, where: str = "") -> None:
    """Raise EstimatorError unless ``cls`` is a class with ``reset`` and ``update``."""
    if not isinstance(cls, type):
        raise EstimatorError(
            f"estimator {name!r}{where}: is {type(cls).__name__}, not a class constructed "
            "as cls(context)"
        )
    missing = [m for m in ("reset", "update") if not callable(getattr(cls, m, None))]
    if missing:
        raise EstimatorError(
            f"estimator {name!r}{where}: {cls.__module__}.{cls.__qualname__} has no "
            f"{' and no '.join(f'{m}(inputs)' for m in missing)} method; an estimator has "
            "reset(inputs) and update(inputs) -> (n, 3) (see mhi_mujoco.Estimator)"
        )
    params = getattr(cls, "Params", None)
    if params is not None and not dataclasses.is_dataclass(params):
        raise EstimatorError(
            f"estimator {name!r}{where}: its Params must be a dataclass, not {params!r}"
        )


def refresh_plugins() -> None:
    """Scan the installed entry points again (after installing a plug-in in-process)."""
    global _entry_points
    _entry_points = None
    _loaded.clear()


def _plugin_entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    global _entry_points
    if _entry_points is None:
        found: dict[str, importlib.metadata.EntryPoint] = {}
        _ignored.clear()
        for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            # A built-in or a script's registration comes first, then the first entry point.
            if entry.name in _registered or entry.name in found:
                _ignored[entry.name] = f"{entry.value}: the name is already taken"
            elif not _NAME.fullmatch(entry.name) or entry.name in _RESERVED:
                _ignored[entry.name] = f"{entry.value}: not a valid estimator name"
            else:
                found[entry.name] = entry
        _entry_points = found
    return _entry_points


def ignored_entry_points() -> dict[str, str]:
    """Installed entry points of the group that cannot be used, with the reason."""
    _plugin_entry_points()
    return dict(_ignored)


def _describe(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"
