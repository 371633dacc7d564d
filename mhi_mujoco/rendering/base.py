"""The renderer contract: the force of the virtual world at the estimated end-effector.

A renderer is made once per run by calling its registered factory (a class, or a
``from_context`` classmethod) with a :class:`RendererContext`; every haptic tick the loop
calls ``render(ee_estimate)`` and applies the safety to the force it returns. It is chosen
by name, ``renderer.name`` in a scenario (built-ins: ``wall``, the flat wall's law, and
``proxy``, the god-object on an environment's primitives); its parameters are the table
``[renderer.<name>]``, parsed into its ``Params`` dataclass. Installed packages join
through the entry-point group ``mhi_mujoco.renderers``. The kind is declared once, in
:data:`RENDERER`, from which its registry :data:`RENDERERS` and its table
:class:`RendererCfg` are made.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

from mhi_mujoco.core.components import ComponentKind, ComponentTable, TrialColumns
from mhi_mujoco.core.errors import MhiError

if TYPE_CHECKING:
    from mhi_mujoco.rendering.environment import Environment


class RendererError(MhiError):
    """A renderer is unknown, badly configured, or broke its contract while running."""


@dataclasses.dataclass(frozen=True)
class RendererContext(TrialColumns):
    """What a renderer is made from, for the trials of one batch.

    Attributes:
      name: the renderer's registered name.
      scenarios: the trials' scenarios (their ``wall`` and ``environment`` tables).
      period_s: TH, the haptic period [s].
      wall_point: a point of each trial's flat wall, (n, 3) [m] (placed at the start).
      normal: each flat wall's inward unit normal, (n, 3).
      environment: the loaded environment (its primitives), or None for the flat wall.
      params: per trial, the renderer's ``Params`` (None for a renderer without).
    """

    name: str
    scenarios: Sequence[Any]
    period_s: float
    wall_point: np.ndarray
    normal: np.ndarray
    environment: Environment | None
    params: tuple[Any, ...]


class Renderer(Protocol):
    """What the loop calls every haptic tick.

    Attributes:
      force: the last force (n, 3) [N] in the world frame, updated in place.
      depth: the last rendered penetration (n,) [m], updated in place.
      renders_truth: whether the loop should also render the true end-effector with a
        second instance (the force a perfect localization would give).
    """

    force: np.ndarray
    depth: np.ndarray
    renders_truth: bool

    def reset(self, ee_estimate: np.ndarray) -> None:
        """Start at the estimated end-effector position (n, 3)."""
        ...

    def render(self, ee_estimate: np.ndarray) -> np.ndarray:
        """The force (n, 3) [N] for the estimated end-effector x̂E (n, 3)."""
        ...

    def series(self) -> dict[str, np.ndarray]:
        """Extra per-tick arrays a trace may record (``proxy``, ``contacts``), by name."""
        ...


class RendererBase:
    """Defaults for a renderer: no truth rendering, no extra series."""

    renders_truth: ClassVar[bool] = False

    def series(self) -> dict[str, np.ndarray]:
        return {}

    def compiled_law(self, ee_estimate: np.ndarray) -> Any:
        """``render(ee_estimate)`` as a step law of the compiled tick, or None (the
        default): the Python path. A ``kernels.fuse.CompiledLaw`` of a ``numba.njit``
        function of ``(tick, time_s, *args)`` that leaves ``force`` and ``depth`` as
        ``render`` would; ``ee_estimate`` (n, 3) is the loop's x̂E, current at each call.
        Asked once per run, after ``reset``."""
        del ee_estimate
        return None


RENDERER: ComponentKind[Callable[[RendererContext], Renderer]] = ComponentKind(
    name="renderer",
    group="mhi_mujoco.renderers",
    builtins={
        "wall": "mhi_mujoco.rendering.wall:WallRenderer.from_context",
        "proxy": "mhi_mujoco.rendering.proxy:ProxyRenderer.from_context",
    },
    prefix="renderer.",
    context=RendererContext,
    error=RendererError,
    members=("reset", "render", "force", "depth", "series", "renders_truth"),
    base="rendering.base.RendererBase",
)
RENDERERS = RENDERER.registry


@dataclasses.dataclass(frozen=True, kw_only=True)
class RendererCfg(ComponentTable, kind=RENDERER):
    """The ``[renderer]`` table: which renderer, and each renderer's parameters.

    Attributes:
      name: a registered renderer; empty (the default) for the environment's choice
        (``environment.renderer``: the proxy with an environment file, else the wall).
      params: each renderer's own table, by name.
    """

    name: str = ""
    params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict, hash=False)
