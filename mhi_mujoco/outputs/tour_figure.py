"""The figure of a tour (``tour.png``): the path on the room's plan, the error against
the distance walked, and the force error of every touch (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.kernels import BOX, CAPSULE, CYLINDER
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.recording.style import rgb as _rgb
from mhi_mujoco.rendering.environment import Primitives


def draw_plan(ax, primitives: Primitives, height_m: float) -> None:
    """The primitives that reach ``height_m`` (the hand's), seen from above."""
    from matplotlib.patches import Circle, Polygon

    for j in range(len(primitives)):
        kind, pos, rot, size = (
            int(primitives.kinds[j]), primitives.pos[j], primitives.rot[j], primitives.size[j],
        )  # fmt: skip
        rgba = (*primitives.rgba[j][:3], max(primitives.rgba[j][3], 0.5))
        if kind == BOX:
            corners = np.array([[sx, sy, 0] for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
            z = rot @ np.array([0, 0, 1.0])
            if abs(z[2]) > 0.9 and abs(pos[2] - height_m) > size[2] + 0.05:
                continue  # lies flat away from the hand's height (a shelf, a floor slab)
            world = pos + (corners * size) @ rot.T
            ax.add_patch(Polygon(world[:, :2], closed=True, color=rgba, lw=0))
        elif kind == CYLINDER:
            ax.add_patch(Circle(pos[:2], size[0], color=rgba, lw=0))
        elif kind == CAPSULE:
            axis = rot @ np.array([0, 0, size[1]])
            ends = np.array([pos - axis, pos + axis])
            ax.plot(ends[:, 0], ends[:, 1], color=rgba, lw=3, solid_capstyle="round")


def tour_figure(trace: Trace, tours: list[dict[str, Any]], labels: list[str], path: Path) -> None:
    """Three panels: the plan with the true and estimated hand paths, the estimation
    error against the distance walked, and the force error of each touch (a failed
    trial, whose tour is None, is left out)."""
    kept = [k for k, tour in enumerate(tours) if tour is not None]
    labels, tours = [labels[k] for k in kept], [tours[k] for k in kept]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (plan, errors, touches) = plt.subplots(
        1, 3, figsize=(16, 5.2), width_ratios=[1.25, 1, 1.1]
    )
    assert trace.environment is not None and trace.ee_true is not None
    assert trace.platform_true is not None and trace.ee_estimate is not None
    draw_plan(plan, trace.environment.primitives, float(trace.ee_true[0, 0, 2]))
    plan.plot(*trace.ee_true[0, :, :2].T, color="0.35", lw=2.5, label="hand (true)")
    plan.plot(*trace.platform_true[0, :, :2].T, color="0.6", lw=1, ls="--", label="platform (true)")
    for k, label in zip(kept, labels, strict=True):
        plan.plot(*trace.ee_estimate[k, :, :2].T, color=_rgb(label), lw=1, label=f"x̂E {label}")
    plan.set_aspect("equal")
    plan.set_xlabel("x [m]")
    plan.set_ylabel("y [m]")
    plan.set_title(f"{trace.scenarios[0].name}: the path (from above)")
    plan.legend(fontsize=7, loc="best")
    for label, tour in zip(labels, tours, strict=True):
        by = tour["estimate_error_by_distance"]
        mean = np.array([np.nan if v is None else v for v in by["mean_m"]], dtype=float)
        centres = np.array(by["start_m"]) + by["bin_m"] / 2
        errors.plot(centres, mean * 1e3, "o-", ms=3, color=_rgb(label), label=label)
    drift = tours[0]
    heading = drift["odometry_heading_drift_end_deg"]
    errors.set_title(
        f"estimation error |x̂E − xE| against distance walked\n(odometry drift at the end: "
        f"{drift['odometry_drift_end_m'] * 1e3:.0f} mm, {heading:.1f}°"
        f" over {drift['distance_walked_m']:.1f} m)",
        fontsize=9,
    )
    errors.set_xlabel("distance walked [m]")
    errors.set_ylabel("mean error per 0.5 m [mm]")
    errors.set_yscale("log")
    errors.grid(alpha=0.3, which="both")
    errors.legend(fontsize=8)
    width = 0.8 / max(len(labels), 1)
    surfaces: dict[int, tuple[str, set[str]]] = {}  # leg index: its action, surfaces touched
    for tour in tours:
        for t in tour["touches"]:
            surfaces.setdefault(t["leg_index"], (t["leg"], set()))[1].update(t["surfaces"])
    legs = sorted(surfaces)
    names = [f"{i}. {surfaces[i][0]}: {'+'.join(sorted(surfaces[i][1]))}" for i in legs]
    for k, (label, tour) in enumerate(zip(labels, tours, strict=True)):
        values: dict[int, float] = {}
        for t in tour["touches"]:  # the first touch of each leg
            values.setdefault(t["leg_index"], t["force_error_rms_n"])
        x = np.arange(len(legs)) + (k - (len(labels) - 1) / 2) * width
        heights = [values.get(i, np.nan) for i in legs]
        touches.bar(x, heights, width, color=_rgb(label), label=label)
    touches.set_xticks(np.arange(len(names)), names, rotation=55, ha="right", fontsize=7)
    touches.set_ylabel("force error |F − F(true xE)| rms [N]")
    touches.set_title(
        "force error of each touch (no bar: no true contact, or no error)", fontsize=9
    )
    touches.legend(fontsize=8)
    touches.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
