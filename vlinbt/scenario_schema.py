"""The schema of a scenario file (``vlinbt/scenarios/*.yaml``): every key, its type, default and range.

``vlinbt.schema.validate`` checks a parsed file against ``SCENARIO_SCHEMA``; ``vlinbt.scenario`` then
checks what a schema cannot say (names, references between sections, the desk layout).
"""

from __future__ import annotations

import re

from vlinbt.schema import Field

__all__ = ["SCENARIO_SCHEMA", "PDDL_NAME"]

# A PDDL name: a letter, then letters, digits, '-' or '_' (names also become entity paths and file names).
PDDL_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_\-]{0,63}")

# Ranges: positions within 5 m of the world origin, times up to a day, cameras up to 2048 px.
_POS = {"lo": -5.0, "hi": 5.0}
_F, _V2, _V3 = Field("float"), Field("vec", n=2, **_POS), Field("vec", n=3, **_POS)
_ANGLE = Field("float", default=0.0, lo=-100.0, hi=100.0)
_JITTER = Field("float", default=0.0, lo=0.0, hi=0.5)
_SECONDS = Field("float", lo=0.0, hi=86_400.0)
_CAMERA = Field(
    "dict",
    schema={
        "eye": _V3,
        "target": _V3,
        "up": Field("vec", n=3, default=[1.0, 0.0, 0.0], lo=-1.0, hi=1.0),
        "mount": Field("str"),
        "width": Field("int", default=320, lo=16, hi=2048),
        "height": Field("int", default=240, lo=16, hi=2048),
        "fov_deg": Field("float", default=60.0, lo=1.0, hi=170.0),
        "rate_hz": Field("float", default=10.0, lo=0.0, lo_open=True, hi=240.0),
    },
)
_OBJECT = Field(
    "dict",
    schema={
        "class": Field(
            "str", required=True, help="a catalogue class (built-in or the scenario's catalogue:)"
        ),
        "xy": Field(
            "vec", n=2, **_POS, help="desk position, or position in the drawer frame when in_drawer is set"
        ),
        "in_drawer": Field(
            "list", item=Field("str"), help="drawers the seed picks from (names of the scene's drawers)"
        ),
        "yaw": _ANGLE,
        "jitter_xy": _JITTER,
        "jitter_yaw": Field("float", default=0.0, lo=0.0, hi=3.2),
        "rgb": Field("vec", n=3, lo=0.0, hi=1.0, help="this object's own albedo (overrides its class's)"),
    },
)
_CABINET = Field(
    "dict",
    schema={
        "xy": Field("vec", n=2, required=True, help="the drawer fronts' centre on the desk", **_POS),
        "yaw": _ANGLE,
        "drawers": Field("any", required=True, help="a number N (drawers NAME_1..N) or a list of names"),
        "width": Field("float", lo=0.05, hi=3.0, help="outer width (default 0.2 m per drawer)"),
    },
)
_REGION = Field(
    "dict",
    schema={
        "xy": Field("vec", n=2, required=True, help="the region's centre on the desk", **_POS),
        "size": Field("vec", n=2, required=True, lo=0.02, hi=3.0, help="its x, y extent"),
    },
)
_DISTURBANCE = Field(
    "dict",
    schema={
        "body": Field("str", required=True),
        "at_s": _SECONDS,
        "trigger_body": Field("str"),
        "when_near": Field("float", lo=0.0, lo_open=True, hi=5.0),
        "when_held": Field("bool", default=False),
        "delay_s": Field("float", default=0.0, lo=0.0, hi=86_400.0),
        "move_to": _V3,
        "move_by": _V3,
        "velocity": Field("vec", n=3, lo=-5.0, hi=5.0),
        "jitter_xy": _JITTER,
    },
)
SCENARIO_SCHEMA = Field(
    "dict",
    schema={
        "name": Field("str", required=True),
        "description": Field("str"),
        "instruction": Field("str", required=True),
        "domain": Field("str", required=True, help="path of the PDDL domain, relative to this file"),
        "catalogue": Field(
            "any",
            help="object classes merged over the built-in ones: a file (relative to this one) or a mapping",
        ),
        "success": Field(
            "dict",
            required=False,
            schema={
                "placed_on": Field("list", item=Field("str")),
                "inside": Field("list", item=Field("str")),
            },
            help="placed_on: [item, surface] or inside: [item, container]",
        ),
        "rates": Field(
            "dict",
            default={},
            schema={
                "physics_hz": Field("int", default=240, lo=30, hi=10_000),
                "control_hz": Field("int", default=30, lo=1, hi=1_000),
                "camera_hz": Field("float", default=10.0, lo=0.0, lo_open=True, hi=240.0),
            },
        ),
        "limits": Field(
            "dict",
            default={},
            schema={
                "max_sim_time_s": Field("float", default=120.0, lo=0.0, lo_open=True, hi=86_400.0),
                "max_replans": Field("int", default=5, lo=0, hi=100),
                "max_rounds": Field("int", default=3, lo=1, hi=20),
                "reach_timeout_s": Field("float", default=8.0, lo=0.0, lo_open=True, hi=3_600.0),
                "target_lost_s": Field("float", default=2.0, lo=0.0, lo_open=True, hi=3_600.0),
            },
        ),
        "scene": Field(
            "dict",
            required=True,
            schema={
                "arms": Field(
                    "map",
                    required=True,
                    item=Field(
                        "dict",
                        schema={
                            "base": Field("vec", n=3, required=True, **_POS),
                            "yaw": _ANGLE,
                            "reach": Field(
                                "list",
                                item=Field("str"),
                                help="names of the places this arm may reach (a cabinet's name: all its "
                                "drawers); left out: every place, as the reach model allows",
                            ),
                        },
                    ),
                ),
                "cabinet": Field(
                    "dict",
                    default={},
                    schema={"xy": Field("vec", n=2, default=[0.62, 0.0], **_POS)},
                    help="the office's one cabinet (drawers drawer_left, drawer_middle, drawer_right)",
                ),
                "cabinets": Field("map", item=_CABINET, help="NAME: {xy, yaw, drawers: N or [names]}"),
                "surfaces": Field("map", item=_REGION, help="NAME: {xy, size}: a named region of the desk"),
                "objects": Field("map", required=True, item=_OBJECT),
                "cameras": Field("map", required=True, item=_CAMERA),
            },
        ),
        "disturbances": Field("list", default=[], item=_DISTURBANCE),
        "faults": Field(
            "dict",
            default={},
            schema={
                "stuck_drawers": Field("list", item=Field("str"), default=[]),
                "camera_dropouts": Field(
                    "list", item=Field("vec", n=2, lo=0.0, hi=86_400.0), default=[], help="[start_s, end_s]"
                ),
                "depth_noise_m": Field("float", default=0.0, lo=0.0, hi=0.5),
            },
        ),
        "bindings": Field("any", default={}, help="action -> subtree template (see the tree builder)"),
        "plugins": Field("list", default=[], item=Field("str"), help="modules of custom leaves to import"),
    },
)
