"""``mhi_mujoco.plugins``: every kind's contract, the declared checks and ``register``."""

import dataclasses
from typing import Annotated

import numpy as np
import pytest

from mhi_mujoco import plugins
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario


def test_every_exported_name_resolves_and_every_kind_has_its_registry():
    for name in plugins.__all__:
        assert getattr(plugins, name) is not None, name
    for kind in plugins.KINDS.values():
        registry = plugins.registry(kind.name)
        # every kind has built-ins, the studies too (the bundled kinds of file)
        assert registry.builtin(), kind.name
        assert hasattr(plugins, kind.contract), kind.contract


def test_an_unknown_kind_lists_the_kinds():
    with pytest.raises(ScenarioError, match=r"plug-in kind = 'rendrer': .* renderer, operator"):
        plugins.register("rendrer", "x", object)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Params:
    scale: Annotated[float, plugins.Range(0.0, 2.0)] = 1.0


class _ScaledWall(plugins.RendererBase):
    """The built-in wall's force times ``scale``: parameters parsed, checked, never None."""

    Params = _Params

    def __init__(self, context):
        from mhi_mujoco.rendering.wall import WallRenderer

        self.wall = WallRenderer.from_context(context)
        assert all(isinstance(p, _Params) for p in context.params)
        self.scale = np.array([p.scale for p in context.params])

        self.force, self.depth = np.zeros_like(self.wall.force), self.wall.depth

    def reset(self, x):
        self.wall.reset(x)

    def render(self, x):
        np.multiply(self.wall.render(x), self.scale[:, None], out=self.force)  # in place
        return self.force


def test_a_script_registered_renderer_gets_checked_params_under_its_full_key():
    plugins.register("renderer", "test_scaled", _ScaledWall, replace=True)
    try:
        with pytest.raises(ScenarioError, match=r"renderer\.test_scaled\.scale = 3\.0: must be in"):
            load_scenario(
                "wall_press", ["renderer.name=test_scaled", "renderer.test_scaled.scale=3"]
            )
        base = load_scenario("wall_press", ["duration_s=1.5"])
        half = load_scenario(
            "wall_press",
            ["duration_s=1.5", "renderer.name=test_scaled", "renderer.test_scaled.scale=0.5"],
        )
        default = load_scenario("wall_press", ["duration_s=1.5", "renderer.name=test_scaled"])
        wall, scaled, same = (simulate([s]).force[0] for s in (base, half, default))
        assert np.abs(wall).max() > 0
        np.testing.assert_array_equal(same, wall)  # the default Params: scale 1
        assert np.abs(scaled).max() < np.abs(wall).max()
    finally:
        plugins.unregister("renderer", "test_scaled")
