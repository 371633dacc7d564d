"""The default layout a recording opens with.

The 3D scene beside four plots, top to bottom:
(a) the platform along the wall normal: x̂M, yM and the truth;
(b) the end-effector along the normal from the wall surface (x̂E and the truth; above
    zero is penetration);
(c) the rendered force, with a marker at every odometry update;
(d) the estimation error against the paper's bound VM·TM;
(e) the passivity observer: the energy the wall has given to the hand;
and the events (phases, contact, saturation, warnings) under the 3D view.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import rerun.blueprint as rrb
import rerun.blueprint.components as rrbc

from mhi_mujoco.outputs.recording.style import TIMELINE

# Rerun's vertical field of view of a 3D view's eye (re_view_spatial's
# ``Eye::DEFAULT_FOV_Y``) [deg].
EYE_FOV_Y_DEG = 55.0
# The narrowest a tour's 3D view is, width over height, that its eye still frames the
# whole environment in: the view takes 1.6/4 of the viewer's width and nearly all its
# height, about 0.68 in a 1600 × 1000 window, 0.58 in a 1024 × 768 one.
TOUR_VIEW_MIN_ASPECT = 0.58
# How far below the horizon a tour's eye looks [deg], and the room it leaves around the
# environment (a fraction of the distance that just frames it).
_TOUR_PITCH_DEG = 60.0
_TOUR_MARGIN = 1.05


class Eye(NamedTuple):
    """Where a 3D view's eye is [m]: its position and the point it looks at, +z up."""

    position: np.ndarray  # (3,)
    look_target: np.ndarray  # (3,)


def framing_eye(lower: np.ndarray, upper: np.ndarray) -> Eye:
    """An eye that sees the whole box ``lower``–``upper`` [m] in a tour's 3D view.

    It looks at the box's centre along the box's longer horizontal side (which then runs
    up the view, the tall way of the tour's layout), ``_TOUR_PITCH_DEG`` below the
    horizon, from the nearest distance at which every corner lies inside the field of
    view (vertical ``EYE_FOV_Y_DEG``, width over height ``TOUR_VIEW_MIN_ASPECT``).
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    centre = (lower + upper) / 2
    along = np.eye(3)[int(np.argmax((upper - lower)[:2]))]
    pitch = np.radians(_TOUR_PITCH_DEG)
    forward = np.cos(pitch) * along - np.sin(pitch) * np.array([0.0, 0.0, 1.0])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_y = np.tan(np.radians(EYE_FOV_Y_DEG) / 2)
    tan_x = TOUR_VIEW_MIN_ASPECT * tan_y
    corners = np.array(np.meshgrid(*zip(lower, upper, strict=True))).reshape(3, -1).T - centre
    # A corner at (x, y) across the view and p·forward beyond the centre is inside for
    # an eye at distance d when |x| ≤ (d + p·forward)·tan_x and likewise for y.
    depth = corners @ forward
    distance = np.max(
        np.maximum(np.abs(corners @ right) / tan_x, np.abs(corners @ up) / tan_y) - depth
    )
    return Eye(centre - _TOUR_MARGIN * distance * forward, centre)


def default_blueprint(labels: Sequence[str]) -> rrb.Blueprint:
    """Layout for a recording whose trials are under ``labels`` (first one drawn in 3D)."""
    first = labels[0]
    scene = [f"+ /{first}/scene/**"] + [f"+ /{label}/scene/markers/**" for label in labels[1:]]
    estimates = [f"+ /{label}/along_normal/platform/estimate" for label in labels]
    if "raw" not in labels:
        estimates.append(f"+ /{first}/along_normal/platform/odometry")
    plot_a = rrb.TimeSeriesView(
        name="(a) platform along the wall normal [m]: x̂M, yM, true",
        contents=[*estimates, f"+ /{first}/along_normal/platform/true"],
        plot_legend=rrbc.Corner2D.RightBottom,
    )
    plot_b = rrb.TimeSeriesView(
        name="(b) end-effector from the wall along its normal [m] (> 0: penetration)",
        contents=[f"+ /{label}/along_normal/end_effector/estimate" for label in labels]
        + [f"+ /{first}/along_normal/end_effector/true"],
        plot_legend=rrbc.Corner2D.RightTop,
    )
    plot_c = rrb.TimeSeriesView(
        name="(c) rendered force |F| [N], dots at odometry updates",
        contents=[f"+ /{label}/wall/force/magnitude" for label in labels]
        + [f"+ /{label}/wall/force/odometry_updates" for label in labels],
        plot_legend=rrbc.Corner2D.RightBottom,
    )
    plot_d = rrb.TimeSeriesView(
        name="(d) estimation error |x̂E − xE| [m] against VM·TM",
        contents=[f"+ /{label}/estimate_error" for label in labels] + ["+ /bound/**"],
        plot_legend=rrbc.Corner2D.RightTop,
    )
    plot_e = rrb.TimeSeriesView(
        name="(e) energy the wall has given to the hand [J] (> 0: the wall is active)",
        contents=[f"+ /{label}/wall/energy" for label in labels],
        plot_legend=rrbc.Corner2D.LeftTop,
    )
    view_3d = rrb.Spatial3DView(
        name="MHI",
        origin="/",
        contents=scene,
        # Looking along the wall, so that the hand is seen against its surface, and
        # following the hand as it walks along the wall.
        eye_controls=rrb.EyeControls3D(
            kind=rrbc.Eye3DKind.Orbital,
            position=[0.2, -0.8, 1.15],
            look_target=[0.33, 0.0, 0.77],
            eye_up=[0, 0, 1],
            tracking_entity=f"/{first}/scene/bodies/hand",
        ),
    )
    events = rrb.TextLogView(
        name="events",
        contents=[f"+ /{label}/events" for label in labels],
        columns=rrb.archetypes.TextLogColumns(
            text_log_columns=[
                rrbc.TextLogColumn("EntityPath", visible=False),
                rrbc.TextLogColumn("LogLevel"),
                rrbc.TextLogColumn("Body"),
            ]
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view_3d, events, row_shares=[3, 1]),
            rrb.Vertical(plot_a, plot_b, plot_c, plot_d, plot_e),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        collapse_panels=True,
    )


def tour_blueprint(labels: Sequence[str], eye: Eye) -> rrb.Blueprint:
    """Layout for a tour of an environment: the events and (c) the distance walked, the
    room from above (seen by ``eye``, see :func:`framing_eye`) with the paths and where
    the proxy touched, and (a) the estimation error and (b) the force against the force
    perfect localization would render."""
    first = labels[0]
    scene = [f"+ /{first}/scene/**"] + [f"+ /{label}/scene/markers/**" for label in labels[1:]]
    view_3d = rrb.Spatial3DView(
        name="the tour (the proxy: the large dot on the surfaces)",
        origin="/",
        contents=scene,
        eye_controls=rrb.EyeControls3D(
            kind=rrbc.Eye3DKind.Orbital,
            position=eye.position,
            look_target=eye.look_target,
            eye_up=[0, 0, 1],
        ),
    )
    plot_a = rrb.TimeSeriesView(
        name="(a) estimation error |x̂E − xE| [m]",
        contents=[f"+ /{label}/tour/estimate_error" for label in labels],
        plot_legend=rrbc.Corner2D.LeftTop,
    )
    plot_b = rrb.TimeSeriesView(
        name="(b) rendered force |F| and the force on the true xE [N]",
        contents=[f"+ /{label}/tour/force" for label in labels] + [f"+ /{first}/tour/force_true"],
        plot_legend=rrbc.Corner2D.LeftTop,
    )
    plot_c = rrb.TimeSeriesView(
        name="(c) distance walked [m]",
        contents=[f"+ /{first}/tour/distance_walked"],
        plot_legend=rrbc.Corner2D.LeftTop,
    )
    events = rrb.TextLogView(name="events", contents=[f"+ /{label}/events" for label in labels])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(events, plot_c),
            view_3d,
            rrb.Vertical(plot_a, plot_b),
            column_shares=[1.2, 1.6, 1.2],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        collapse_panels=True,
    )
