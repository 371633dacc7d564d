"""A component's table in a scenario: which registered one, and each one's parameters.

Every kind of component is configured the same way as the estimator is::

    [renderer]
    name = "passive_wall"          # a registered renderer (built-in or plug-in)

    [renderer.passive_wall]        # that renderer's own Params, checked at load
    max_damping_n_s_per_m = 50.0

A table's own keys (``name`` and any field of its configuration class) are read by the
field's type; every other key must be a table named after a registered component of the
kind, and holds that component's ``Params`` (a dataclass on the component; one without
``Params`` takes none). Errors name the full dotted key.

Each kind is declared once, as a :class:`ComponentKind` beside its contract
(``RENDERER`` in :mod:`mhi_mujoco.rendering.base`): its registry, the prefix of its table
(whose class names it, ``class RendererCfg(ComponentTable, kind=RENDERER)``), the context
its components are made from and what a made one must have. The loop makes its
renderers, operators, sensors and platform controllers through it
(:meth:`ComponentKind.build`), a built-in as a plug-in.
"""

from __future__ import annotations

import dataclasses
import operator
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from mhi_mujoco.core.config import build_config, convert, unknown_key
from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.registry import Registry, describe, one_line
from mhi_mujoco.core.validation import check_fields

T = TypeVar("T")  # what a kind's registry holds: a factory called with its context


class TrialColumns:
    """A component's context: ``column`` reads one value per trial of its ``scenarios``."""

    scenarios: Sequence[Any]

    def column(self, get: Callable[[Any], float]) -> np.ndarray:
        """One value per trial, (n,): ``get(scenario)`` for each of ``scenarios``."""
        return np.array([get(s) for s in self.scenarios], dtype=float)


class ComponentTable:
    """What every configuration table holding components' parameters shares: reading it
    from TOML, checking its selector and its ``params`` field, and parsing one
    component's.

    A subclass is a frozen dataclass with a ``params`` field that names its kind,
    ``class RendererCfg(ComponentTable, kind=RENDERER)``, which gives it ``registry`` and
    ``prefix``. Its ``__post_init__``, if it has one of its own, calls this one's, or
    its two checks (``_check_selected``, ``_check_params``) with its own between them.
    """

    kind: ClassVar[ComponentKind]
    registry: ClassVar[Registry]
    prefix: ClassVar[str]
    params: Mapping[str, Mapping[str, Any]]  # component name -> its table

    def __init_subclass__(cls, kind: ComponentKind | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if kind is not None:
            cls.kind, cls.registry, cls.prefix = kind, kind.registry, kind.prefix

    def __post_init__(self) -> None:
        self._check_selected()
        self._check_params()

    @classmethod
    def from_table(cls, data: dict[str, Any], prefix: str | None = None) -> Any:
        """Build from the parsed TOML table (see :func:`component_from_table`)."""
        return component_from_table(cls, cls.registry, data, prefix or cls.prefix)

    def _check_selected(self) -> None:
        # The kind's selector field names registered components: one name (empty only
        # where empty is the field's default, the "choose for me"), or several.
        kind = getattr(self, "kind", None)  # None: a table that names its registry only
        field = kind.selector if kind is not None else ""
        if not field:
            return
        value = getattr(self, field)
        if isinstance(value, str):
            fields = dataclasses.fields(typing.cast(Any, self))  # a dataclass subclass's
            default = {f.name: f.default for f in fields}[field]
            if value or default != "":
                self.registry.require(f"{self.prefix}{field}", value)
            return
        for i, name in enumerate(value):
            self.registry.require(f"{self.prefix}{field}[{i}]", name)

    def _check_params(self) -> None:
        # Copies: a table the caller keeps editing does not change this configuration
        # (the dicts themselves stay plain, so that scenarios pickle for Ray tasks).
        object.__setattr__(self, "params", check_params(self.registry, self.prefix, self.params))

    def parsed_params(self, name: str) -> Any:
        """Component ``name``'s ``Params`` from its table (None for one without)."""
        return parse_params(self.registry, self.prefix, name, self.params.get(name, {}))


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class ComponentKind(Generic[T]):
    """One kind of component, declared once: its registry, its table and how one is made.

    A component is made by calling what its name is registered as with a context of
    class ``context``; for the kinds the loop makes, a frozen dataclass of the trials
    with ``name``, ``scenarios`` and ``params``, one ``Params`` per trial
    (:meth:`context_of`).

    Attributes:
      name: the kind, as ``plugins.register`` and ``mhi-mujoco list`` name it.
      group: the entry-point group installed packages join it through.
      builtins: name -> ``"module:attribute"`` of the built-ins, in documented order.
      prefix: its table's dotted key with the dot (``"platform.controller."``), also
        where the table sits in a scenario (``scenario.platform.controller``).
      context: the class of the context its components are made from; None for a kind
        whose components are made elsewhere (the estimator bank's groups).
      error: the exception of a bad registration or a broken plug-in.
      noun: what a component is, in messages (default: ``name``).
      selector: the table's field naming the chosen component (a name, or a tuple of
        names); empty for a table that chooses none.
      members: what a made component must have; empty for no check.
      base: where a component finds those members' defaults, for the message.
      reserved: names a component may not take (its table's own keys).
      check: ``check(name, obj, where)``, the registration check (default: a class or a
        function called with its context, with a dataclass ``Params`` if any).
      legacy_groups: older entry-point groups still read.
      registry: the kind's :class:`Registry`, made from the above.
    """

    name: str
    group: str
    builtins: Mapping[str, str]
    prefix: str
    context: type | None
    error: type[MhiError]
    noun: str = ""
    selector: str = "name"
    members: tuple[str, ...] = ()
    base: str = ""
    reserved: tuple[str, ...] = ("name",)
    check: Callable[[str, Any, str], None] | None = None
    legacy_groups: tuple[str, ...] = ()
    registry: Registry[T] = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        noun = self.noun or self.name
        object.__setattr__(self, "noun", noun)
        registry: Registry[T] = Registry(
            noun,
            self.group,
            check=self.check or check_factory(noun, self.error),
            builtins=self.builtins,
            reserved=self.reserved,
            error=self.error,
            legacy_groups=self.legacy_groups,
        )
        object.__setattr__(self, "registry", registry)

    def table_of(self, scenario: Any) -> ComponentTable:
        """The kind's table in ``scenario`` (at the path of ``prefix``)."""
        return operator.attrgetter(self.prefix.rstrip("."))(scenario)

    def params_of(self, scenarios: Sequence[Any], names: str | Sequence[str]) -> tuple[Any, ...]:
        """Per trial, the ``Params`` of component ``names`` (or of each trial's own, one
        name per scenario) from the scenario's table (None for one without)."""
        each = [names] * len(scenarios) if isinstance(names, str) else names
        return tuple(
            self.table_of(s).parsed_params(n) for s, n in zip(scenarios, each, strict=True)
        )

    def context_of(self, name: str, scenarios: Sequence[Any], **fields: Any) -> Any:
        """The context component ``name`` is made from for ``scenarios``: ``fields``,
        with ``params`` parsed from each scenario's table unless given."""
        if self.context is None:
            raise TypeError(f"a {self.noun} is not made from a context")
        if "params" not in fields:
            fields["params"] = self.params_of(scenarios, name)
        return self.context(name=name, scenarios=scenarios, **fields)

    def build(self, name: str, context: Any) -> Any:
        """Component ``name`` made from ``context`` through the registry, then checked
        against the kind's contract (``members``), built-in or plug-in alike.

        Raises:
          ScenarioError: no component has that name (listing them), or the made one
            lacks a member (naming the component, what it lacks and ``base``).
          error: the component raised while being made (one line naming it), or its
            plug-in cannot be loaded.
        """
        made = self.make(name, context)
        if self.members:
            conforming(self.noun, name, made, self.members, self.base)
        return made

    def make(self, name: str, context: Any) -> Any:
        """Component ``name`` made from ``context``, unchecked: for the loop's own
        components, which it reads by their concrete classes."""
        if self.context is not None and not isinstance(context, self.context):
            raise TypeError(
                f"{self.noun} {name!r}: made from a {type(context).__name__}, not a "
                f"{self.context.__name__}"
            )
        return self.registry.make(name, context)


def component_from_table(cls: type, registry: Registry, data: dict[str, Any], prefix: str) -> Any:
    """Build ``cls`` (a dataclass with a ``params`` field) from its parsed TOML table:
    its own fields by type, every other sub-table into ``params`` by component name."""
    hints = typing.get_type_hints(cls)
    own = {f.name for f in dataclasses.fields(cls) if f.init and f.name != "params"}
    kwargs: dict[str, Any] = {}
    params: dict[str, dict[str, Any]] = {}
    for key, value in data.items():
        if key in own:
            kwargs[key] = convert(hints[key], value, f"{prefix}{key}")
        elif key == "params" and isinstance(value, dict):
            raise ScenarioError(
                f"{prefix}params: give the {registry.kind}'s parameters in a table named "
                f"after it, e.g. [{prefix}{data.get('name') or 'its_name'}]"
            )
        elif isinstance(value, dict):
            registry.require(f"{prefix}{key}", key)
            params[key] = dict(value)
        else:
            raise ScenarioError(
                unknown_key(prefix, key, cls, extra=f", and a table per {registry.kind}")
            )
    return cls(**kwargs, params=params)


def check_params(registry: Registry, prefix: str, params: Mapping[str, Any]) -> dict:
    """Check every component's table of ``params`` against its ``Params``; return plain
    copies (so that a table the caller keeps editing does not change a configuration)."""
    for name, table in params.items():
        registry.require(f"{prefix}{name}", name)
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{prefix}{name} = {table!r}: must be a table")
        parse_params(registry, prefix, name, table)
    return {k: dict(v) for k, v in params.items()}


def parse_params(registry: Registry, prefix: str, name: str, table: Mapping[str, Any]) -> Any:
    """The ``Params`` of component ``name`` from its table (None for one that takes none).

    Raises:
      ScenarioError: an unknown key or a bad value, naming ``<prefix><name>.<key>``; a
        table for a component that takes no parameters.
    """
    params_type = params_type_of(registry.get(name))
    if params_type is None:
        if table:
            raise ScenarioError(
                f"{prefix}{name}: takes no parameters, got {', '.join(sorted(table))}"
            )
        return None
    try:
        return params_from_table(params_type, table, f"{prefix}{name}.")
    except MhiError:
        raise
    except Exception as error:  # a plug-in's own check raising, say, ValueError
        raise ScenarioError(
            f"{prefix}{name} = {dict(table)!r}: refused by the Params of {registry.kind} "
            f"{name!r} ({describe(params_type)}): {type(error).__name__}: {one_line(error)}"
        ) from None


def params_from_table(params_type: type, table: Mapping[str, Any], prefix: str) -> Any:
    """A component's ``Params`` from its table: the keys and types (``build_config``), then
    the checks declared beside its fields (``Annotated[float, Range(0, 1)]``) under the
    full ``prefix`` (``renderer.passive_wall.``): the framework knows the prefix, so a
    plug-in need not write it.

    Raises:
      ScenarioError: an unknown key, a wrong type or a value a declared check refuses.
    """
    params = build_config(params_type, dict(table), prefix)
    check_fields(params, prefix)
    return params


def params_type_of(component: Any) -> type | None:
    """A component's ``Params`` dataclass (on its class, or on the class a factory
    method belongs to), or None."""
    owner = getattr(component, "__self__", component)  # a bound classmethod's class
    params: type | None = getattr(owner, "Params", None)
    if params is not None and not dataclasses.is_dataclass(params):
        raise ScenarioError(f"{component!r}: its Params must be a dataclass, not {params!r}")
    return params


def check_factory(kind: str, error: type[Exception]):
    """The contract check of a registry whose components are made by calling them with a
    context: a class or a function (``from_context``-style classmethods included)."""

    def check(name: str, obj: object, where: str) -> None:
        if not callable(obj):
            raise error(
                f"{kind} {name!r}{where}: is {type(obj).__name__}, not a class or function "
                "called with its context"
            )
        params_type_of(obj)

    return check


def conforming(kind: str, name: str, component: Any, members: tuple[str, ...], base: str) -> Any:
    """``component`` (a made component) if it has every one of ``members``, else the
    registry's one-line error naming it, what it lacks and the base class with defaults.

    Raises:
      ScenarioError: a member missing.
    """
    missing = [m for m in members if not hasattr(component, m)]
    if missing:
        raise ScenarioError(
            f"{kind} {name!r}: {type(component).__module__}.{type(component).__qualname__} has "
            f"no {', '.join(missing)} (a {kind} has {', '.join(members)}; {base} gives the "
            "defaults)"
        )
    return component
