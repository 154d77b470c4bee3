"""Where telemetry logs things (entity paths) and the viewer layout that shows them.

Every entity path the recorder writes is built from the constants here, so the blueprint, the
recorder and the tests that read recordings back agree on one layout:

- ``tree/graph`` the tree as a graph, ``tree/status/<node path>`` one status lane per node,
  ``tree/feedback`` each node's feedback message at its status changes;
- ``events/<kind>`` text logs, ``documents/<name>`` text documents (``PLAN``, ``PROBLEM``);
- ``metrics/<name>`` scalar series, each shown in the plot of its unit (``METRIC_UNITS``);
- ``world/...`` the 3D scene: ``robots/<arm>``, ``objects/estimated``, ``objects/truth``,
  ``trajectories/<arm>``, ``targets/<arm>``, ``cameras/<name>`` (with ``/rgb`` and ``/depth``).
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

__all__ = [
    "TREE_GRAPH",
    "TREE_STATUS",
    "TREE_FEEDBACK",
    "EVENTS",
    "DOCUMENTS",
    "PLAN",
    "PROBLEM",
    "METRICS",
    "METRIC_UNITS",
    "WORLD",
    "DESK_EYE",
    "default_blueprint",
]

TREE_GRAPH = "tree/graph"
TREE_STATUS = "tree/status"
TREE_FEEDBACK = "tree/feedback"
EVENTS = "events"
DOCUMENTS = "documents"
PLAN = "pddl/plan"  # the current plan, one step a line (``documents/pddl/plan``)
PROBLEM = "pddl/problem"  # the PDDL problem it was planned from
METRICS = "metrics"
WORLD = "world"

# Each plot shows series of one unit: (plot name, series under ``metrics/``; a name ending in ``/**``
# takes every series below it). A series missing here is in no plot; tests check the executor's.
METRIC_UNITS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("distance to goal (m)", ("distance_to_goal/**",)),
    ("latency (ms)", ("tick_ms", "policy_latency_ms")),
    ("count", ("replans", "retargets")),
)

# Where the 3D view's eye starts and what it looks at (world frame, metres): behind and above the two
# arms (bases at y = +-0.35), looking down over them at the drawers' cabinet and the desk top.
DESK_EYE = ((-0.9, -0.45, 1.5), (0.4, 0.0, 0.2))


def _metric_plot(name: str, series: Sequence[str]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=METRICS,
        contents=[f"+ $origin/{s}" for s in series],
        name=name,
        plot_legend=rrb.archetypes.PlotLegend(corner=rrb.components.Corner2D.LeftTop),
    )


def _camera(name: str) -> rrb.Tabs:
    """One camera's RGB and depth in views of their own, RGB shown first."""
    origin = f"{WORLD}/cameras/{name}"
    return rrb.Tabs(
        rrb.Spatial2DView(origin=origin, contents="$origin/rgb/**", name=name),
        rrb.Spatial2DView(origin=origin, contents="$origin/depth/**", name=f"{name} depth"),
        active_tab=0,
    )


def default_blueprint(
    cameras: Sequence[str] = (),
    graph_bounds: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> rrb.Blueprint:
    """The default viewer layout, Rerun's side panels collapsed.

    Top row: the tree graph (its own top-down layout, no force simulation), the 3D scene (opening on
    the desk and both arms; camera images shown in their own views, not in 3D), the cameras. Bottom
    row: the per-node status lanes, one plot per unit (``METRIC_UNITS``), the current plan and the
    PDDL problem in tabs of their own (a text view shows one document), the event and feedback logs.
    ``cameras`` names the cameras; without names one view shows what is under ``world/cameras``.
    ``graph_bounds`` (``(x_range, y_range)`` in the graph's units, ``TreeView.opening_bounds``) is where
    the tree graph opens; without it the viewer fits the graph's first data.
    """
    if cameras:
        cam_views: list[rrb.Container | rrb.View] = [_camera(c) for c in cameras]
    else:
        cam_views = [rrb.Spatial2DView(origin=f"{WORLD}/cameras", name="cameras")]
    eye, target = DESK_EYE
    off = {"enabled": False}
    graph = rrb.GraphView(
        origin=TREE_GRAPH,
        name="behaviour tree",
        force_link=rrb.archetypes.ForceLink(**off),
        force_many_body=rrb.archetypes.ForceManyBody(**off),
        force_position=rrb.archetypes.ForcePosition(**off),
        force_collision_radius=rrb.archetypes.ForceCollisionRadius(**off),
        force_center=rrb.archetypes.ForceCenter(**off),
        visual_bounds=None
        if graph_bounds is None
        else rrb.VisualBounds2D(x_range=graph_bounds[0], y_range=graph_bounds[1]),
    )
    scene = rrb.Spatial3DView(
        origin=WORLD,
        name="scene",
        # Camera frames are shown in their own views: in 3D a depth image under its pinhole becomes
        # points, and the pixels that saw nothing lie at the far clipping distance (slabs in front of
        # each camera, away from the desk); the image planes hide the desk.
        contents=["+ $origin/**", "- $origin/cameras/**"],
        eye_controls=rrb.archetypes.EyeControls3D(
            kind="Orbital", position=eye, look_target=target, eye_up=(0, 0, 1)
        ),
    )
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                graph,
                scene,
                rrb.Vertical(*cam_views) if len(cam_views) > 1 else cam_views[0],
                column_shares=[5, 3, 3],
            ),
            rrb.Horizontal(
                rrb.StateTimelineView(origin=TREE_STATUS, name="node status"),
                rrb.Vertical(*(_metric_plot(n, s) for n, s in METRIC_UNITS)),
                rrb.Vertical(
                    rrb.Tabs(
                        rrb.TextDocumentView(origin=f"{DOCUMENTS}/{PLAN}", name="plan"),
                        rrb.TextDocumentView(origin=f"{DOCUMENTS}/{PROBLEM}", name="PDDL problem"),
                        active_tab=0,
                    ),
                    rrb.Tabs(
                        rrb.TextLogView(origin=EVENTS, name="events"),
                        rrb.TextLogView(origin=TREE_FEEDBACK, name="node feedback"),
                        active_tab=0,
                    ),
                ),
                column_shares=[4, 3, 3],
            ),
            row_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # tick: every row has it (sim_time starts with the executor's clock; what is logged before has none)
        rrb.TimePanel(state="collapsed", timeline="tick"),
    )
