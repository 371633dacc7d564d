"""Several renderers in one batch: each trial rendered by the renderer its scenario names,
side by side (``mhi-mujoco run wall_slide --renderer wall,proxy``), as the estimator bank
runs estimators side by side.

Trials naming the same renderer share one instance, made on their rows (its context holds
their scenarios, wall points, normals and parameters only); the bank is itself a
:class:`~mhi_mujoco.rendering.base.Renderer` whose ``force`` and ``depth`` gather the
groups' every tick. The loop's safety scales ``force`` in place after rendering: the bank
hands each group the force as the safety left it before the group's next render, as a
lone renderer would see it. A batch of one renderer runs that renderer directly (no
bank): a renderer's numbers do not depend on what else the batch renders.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from mhi_mujoco.rendering.base import Renderer, RendererContext


def renderer_groups(names: Sequence[str]) -> dict[str, np.ndarray]:
    """Each renderer's trials (indices into the batch), in order of first appearance."""
    groups: dict[str, list[int]] = {}
    for k, name in enumerate(names):
        groups.setdefault(name, []).append(k)
    return {name: np.array(rows) for name, rows in groups.items()}


def group_context(context: RendererContext, name: str, rows: np.ndarray) -> RendererContext:
    """``context`` restricted to the trials ``rows`` of renderer ``name``."""
    return dataclasses.replace(
        context,
        name=name,
        scenarios=[context.scenarios[k] for k in rows],
        wall_point=context.wall_point[rows],
        normal=context.normal[rows],
        params=tuple(context.params[k] for k in rows),
    )


class RendererBank:
    """The trials' renderers, several in one batch (see the module's docstring).

    Attributes:
      force, depth: every trial's last force (n, 3) [N] and penetration (n,) [m].
      renders_truth: whether any group renders the true end-effector too.
    """

    def __init__(self, groups: Sequence[tuple[np.ndarray, Renderer]], nsim: int):
        self._groups = [(rows, renderer) for rows, renderer in groups]
        self.force = np.zeros((nsim, 3))
        self.depth = np.zeros(nsim)
        self.renders_truth = any(r.renders_truth for _, r in self._groups)
        # Each group's extra series, gathered into arrays over every trial (NaN where a
        # trial's renderer has no such series).
        self._series: dict[str, np.ndarray] = {}
        self._gathers: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # whole, rows, part
        for rows, renderer in self._groups:
            for name, values in renderer.series().items():
                whole = self._series.get(name)
                if whole is None:
                    whole = np.full((nsim, *np.shape(values)[1:]), np.nan)
                    self._series[name] = whole
                self._gathers.append((whole, rows, values))

    def reset(self, ee_estimate: np.ndarray) -> None:
        for rows, renderer in self._groups:
            renderer.reset(ee_estimate[rows])
        self._collect()

    def render(self, ee_estimate: np.ndarray) -> np.ndarray:
        for rows, renderer in self._groups:
            renderer.force[:] = self.force[rows]  # as the safety left it
            renderer.render(ee_estimate[rows])
        self._collect()
        return self.force

    def series(self) -> dict[str, np.ndarray]:
        return self._series

    def _collect(self) -> None:
        for rows, renderer in self._groups:
            self.force[rows] = renderer.force
            self.depth[rows] = renderer.depth
        for whole, rows, values in self._gathers:
            whole[rows] = values
