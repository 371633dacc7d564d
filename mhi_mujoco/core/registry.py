"""Registries: which components of one kind exist, found by name.

One :class:`Registry` per kind of component (estimators, sweep add-ons, executors, …).
A component joins it three ways, all taking the same path:

- a built-in, named in the registry's ``builtins`` table as ``"module:attribute"`` (the
  form of an entry point), imported the first time it is used, so that a layer never
  imports the components registered into it;
- a script, through :meth:`Registry.register`;
- an installed package, through the registry's entry-point group
  (``my_name = "my_package.module:MyClass"`` in its ``pyproject.toml``), so that
  ``pip install`` makes the name work with no edit to mhi-mujoco.

Entry points are listed by name without importing them; one that cannot be imported is
reported, in one line naming it, when it is first used.
"""

from __future__ import annotations

import importlib.metadata
import re
import traceback
from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar, cast

from mhi_mujoco.core.errors import MhiError, ScenarioError

T = TypeVar("T")

# Lower-case words joined by '_': a valid TOML bare key, file name and entity path.
NAME = re.compile(r"[a-z][a-z0-9_]{0,47}")

# Every registry made, for :func:`plugin_raising`.
_REGISTRIES: list[Registry] = []


class Registry(Generic[T]):
    """The components of one kind, by name.

    Args:
      kind: what a component is, for messages (``estimator``).
      group: the entry-point group installed packages join through.
      check: ``check(name, obj, where)`` raises ``error`` unless ``obj`` follows the
        kind's contract (``where`` names the entry point, for the message).
      builtins: name -> ``"module:attribute"`` of the built-ins, in documented order.
      reserved: names a component may not take (keys of its TOML table).
      error: the exception for a bad registration or a broken plug-in.
      legacy_groups: older entry-point groups still read, after ``group`` (a kind that
        was renamed keeps its installed plug-ins).
    """

    def __init__(
        self,
        kind: str,
        group: str,
        check: Callable[[str, Any, str], None] | None = None,
        builtins: Mapping[str, str] | None = None,
        reserved: tuple[str, ...] = (),
        error: type[MhiError] = MhiError,
        legacy_groups: tuple[str, ...] = (),
    ) -> None:
        self.kind, self.group, self.error = kind, group, error
        self.legacy_groups = legacy_groups
        self.reserved = reserved
        self._check = check
        self._builtins: dict[str, str] = dict(builtins or {})
        self._registered: dict[str, T] = {}  # built-ins once loaded, then scripts
        self._entry_points: dict[str, importlib.metadata.EntryPoint] | None = None
        self._ignored: dict[str, str] = {}
        self._loaded: dict[str, T] = {}
        _REGISTRIES.append(self)

    # --- joining ---

    def register(self, name: str, obj: T, *, replace: bool = False) -> None:
        """Make ``obj`` selectable by ``name``.

        Raises:
          error: a bad name, a name already taken (unless ``replace``), or an object
            that does not follow the contract.
        """
        if not isinstance(name, str) or not NAME.fullmatch(name) or name in self.reserved:
            reserved = f", and none of {', '.join(self.reserved)}" if self.reserved else ""
            raise self.error(
                f"{self.kind} name {name!r}: use lower-case letters, digits and '_', starting "
                f"with a letter, at most 48 characters{reserved}"
            )
        taken = self._registered.get(name)
        if name in self._builtins and taken is None and not replace:
            taken = self._load_builtin(name)
        if taken is not None and not replace and taken is not obj:
            raise self.error(
                f"{self.kind} {name!r} is already registered ({describe(taken)}); "
                "pass replace=True to replace it"
            )
        self.check(name, obj)
        self._registered[name] = obj

    def unregister(self, name: str) -> None:
        """Remove a script's registration (a built-in stays)."""
        self._registered.pop(name, None)

    # --- finding ---

    def builtin(self) -> tuple[str, ...]:
        """The built-ins' names, in their documented order."""
        return tuple(self._builtins)

    def names(self) -> tuple[str, ...]:
        """Every selectable name: built-ins first, then the others by name."""
        others = sorted((set(self._registered) | set(self._plugins())) - set(self._builtins))
        return (*self._builtins, *others)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.names()

    def get(self, name: str) -> T:
        """The component registered as ``name`` (importing its module on first use).

        Raises:
          ScenarioError: no component has that name (the message lists every one).
          error: its plug-in cannot be imported or does not follow the contract.
        """
        if name in self._registered:
            return self._registered[name]
        if name in self._builtins:
            return self._load_builtin(name)
        if name in self._loaded:
            return self._loaded[name]
        entry = self._plugins().get(name)
        if entry is None:
            raise ScenarioError(self.unknown(f"{self.kind}.name", name))
        obj = self._load(name, entry, f" (entry point {entry.value!r})")
        self._loaded[name] = obj
        return obj

    def make(self, name: str, *args: Any) -> Any:
        """Component ``name`` called with ``args`` (a class or factory made from its
        context; a detector's function on its inputs).

        Raises:
          error: the component raised while being made: one line naming it (the
            project's own errors, such as a bad parameter's, pass as they are).
        """
        factory = cast(Callable[..., Any], self.get(name))  # a kind's components are called
        try:
            return factory(*args)
        except MhiError:
            raise
        except Exception as error:  # a plug-in's own bug: one line, naming it
            raise self.error(
                f"{self.kind} {name!r} ({describe(factory)}) raised "
                f"{type(error).__name__}: {one_line(error)}"
            ) from None

    def require(self, field: str, name: object) -> str:
        """``name`` if a component has it, else a ScenarioError listing them all."""
        if not isinstance(name, str) or name not in self.names():
            raise ScenarioError(self.unknown(field, name))
        return name

    def unknown(self, field: str, name: object) -> str:
        """The message for a name that no component of this kind has."""
        return (
            f"{field} = {name!r}: not a registered {self.kind}; registered: "
            f"{', '.join(self.names())} (plug-ins join through the entry-point group "
            f"{self.group})"
        )

    def check(self, name: str, obj: object, where: str = "") -> None:
        """Raise the registry's error unless ``obj`` follows the kind's contract."""
        if self._check is not None:
            self._check(name, obj, where)

    # --- installed plug-ins ---

    def refresh(self) -> None:
        """Scan the installed entry points again (after installing a plug-in in-process)."""
        self._entry_points = None
        self._loaded.clear()

    def ignored(self) -> dict[str, str]:
        """Installed entry points of the group that cannot be used, with the reason."""
        self._plugins()
        return dict(self._ignored)

    def added(self) -> dict[str, T]:
        """The components in use that are not built-ins: loaded plug-ins and scripts'."""
        scripts = {k: v for k, v in self._registered.items() if k not in self._builtins}
        return {**self._loaded, **scripts}

    def _plugins(self) -> dict[str, importlib.metadata.EntryPoint]:
        if self._entry_points is None:
            found: dict[str, importlib.metadata.EntryPoint] = {}
            self._ignored.clear()
            entries = [
                entry
                for group in (self.group, *self.legacy_groups)
                for entry in importlib.metadata.entry_points(group=group)
            ]
            for entry in entries:
                # A built-in or a script's registration comes first, then the first entry.
                name = entry.name
                if name in self._registered or name in self._builtins or name in found:
                    self._ignored[name] = f"{entry.value}: the name is already taken"
                elif not NAME.fullmatch(name) or name in self.reserved:
                    self._ignored[name] = f"{entry.value}: not a valid {self.kind} name"
                else:
                    found[name] = entry
            self._entry_points = found
        return self._entry_points

    def _load_builtin(self, name: str) -> T:
        target = self._builtins[name]
        entry = importlib.metadata.EntryPoint(name, target, self.group)
        obj = self._load(name, entry, "")
        self._registered[name] = obj
        return obj

    def _load(self, name: str, entry: importlib.metadata.EntryPoint, where: str) -> T:
        try:
            obj = entry.load()
        except Exception as error:  # a broken plug-in: say which, and why, in one line
            raise self.error(
                f"{self.kind} {name!r}: its entry point {entry.value!r} (group {self.group}) "
                f"cannot be loaded: {type(error).__name__}: {one_line(error)}"
            ) from None
        self.check(name, obj, where)
        return obj


def plugin_raising(error: BaseException) -> str | None:
    """Which plug-in ``error`` was raised in (``"renderer 'passive_wall'"``), from the
    innermost frame of its traceback in the code of a component that is not a built-in:
    the component whose class is the frame's ``self``, else the one its module holds, else
    its package's. None when no plug-in's code is on the traceback."""
    ours = __name__.partition(".")[0]
    owners: list[tuple[str, Any, str]] = []  # (label, class, module)
    for registry in _REGISTRIES:
        for name, obj in registry.added().items():
            owner = getattr(obj, "__self__", obj)  # a bound classmethod's class
            module = str(getattr(owner, "__module__", "") or "")
            if module and module.partition(".")[0] != ours:
                owners.append((f"{registry.kind} {name!r}", owner, module))
    if not owners:
        return None
    for frame, _ in reversed(list(traceback.walk_tb(error.__traceback__))):
        module = str(frame.f_globals.get("__name__", ""))
        cls = type(frame.f_locals["self"]) if "self" in frame.f_locals else None
        package = module.partition(".")[0]
        for labels in (
            {label for label, owner, _ in owners if owner is cls},
            {label for label, _, m in owners if m == module},
            {label for label, _, m in owners if m.partition(".")[0] == package},
        ):
            if labels:  # several components sharing the code are all named
                return " or ".join(sorted(labels))
    return None


def one_line(error: BaseException, limit: int = 300) -> str:
    """An exception's message on one line, at most ``limit`` characters."""
    return " ".join(str(error).split())[:limit]


def describe(obj: object) -> str:
    """``module.Qualified.name`` of a class or function (else its type's)."""
    target = obj if hasattr(obj, "__qualname__") else type(obj)
    return f"{target.__module__}.{target.__qualname__}"
