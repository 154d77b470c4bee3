"""The URDF of a cabinet (``vlinbt.furniture.Cabinet``): a low desk cabinet with side-by-side sliding drawers.

Generated from the model each time a world is built (``cabinet_urdf``), never stored in the package. The
cabinet frame sits on the desk at the drawer fronts' bottom centre; +x points into the cabinet (away from
the robots), so a drawer opens along -x. Each drawer is a prismatic joint ``<drawer>_slide`` with limits and
damping; its handle is a T-shaped pull tab sticking out toward the robots, grasped top-down with the fingers
closing across its stem.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from vlinbt.errors import ResourceError
from vlinbt.furniture import Cabinet

__all__ = [
    "cabinet_urdf",
    "cabinet_urdf_file",
    "urdf_cache_dir",
    "CARCASS_RGBA",
    "DRAWER_RGBA",
    "HANDLE_RGBA",
]

CARCASS_RGBA = "0.86 0.86 0.84 1"
DRAWER_RGBA = "0.93 0.93 0.91 1"
HANDLE_RGBA = "0.12 0.55 0.36 1"  # a green pull tab, unlike any object (perception finds handles by it)
_WALL_H = 0.05  # drawer walls: low enough that the palm clears them when the fingers reach a mouse


def _box(name: str, size, xyz, rgba: str) -> str:
    s = " ".join(f"{v:.4f}" for v in size)
    o = " ".join(f"{v:.4f}" for v in xyz)
    mat = rgba.replace(" ", "_")
    geom = f'<origin xyz="{o}" rpy="0 0 0"/><geometry><box size="{s}"/></geometry>'
    return (
        f'    <visual name="{name}">{geom}<material name="m{mat}"><color rgba="{rgba}"/></material></visual>\n'
        f'    <collision name="{name}">{geom}</collision>\n'
    )


def _carcass(cab: Cabinet) -> str:
    depth, width, height, t = cab.depth, cab.width, cab.height, cab.panel
    parts = [
        _box("bottom", (depth, width, t), (depth / 2, 0, t / 2), CARCASS_RGBA),
        _box("top", (depth, width, t), (depth / 2, 0, height - t / 2), CARCASS_RGBA),
        _box("back", (t, width, height), (depth - t / 2, 0, height / 2), CARCASS_RGBA),
        _box("side_l", (depth, t, height), (depth / 2, width / 2 - t / 2, height / 2), CARCASS_RGBA),
        _box("side_r", (depth, t, height), (depth / 2, -width / 2 + t / 2, height / 2), CARCASS_RGBA),
    ]
    for k, y in enumerate(cab.divider_ys()):
        parts.append(
            _box(
                f"divider_{k}",
                (depth - t, t, height - 2 * t),
                (depth / 2 - t / 2, y, height / 2),
                CARCASS_RGBA,
            )
        )
    inertial = (
        '<inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
    )
    return f'  <link name="carcass">\n    {inertial}\n{"".join(parts)}  </link>\n'


def _drawer(cab: Cabinet, name: str) -> str:
    t = cab.panel
    bay = cab.bay_width - t  # inside the dividers
    inner_w = bay - 0.012  # running clearance to the carcass
    d = cab.drawer_depth
    floor_z = t + 0.004
    hx, _, hz = cab.handle_offset
    parts = [
        # front panel (its outer face is at x=0 in the drawer frame, flush with the carcass)
        _box("front", (t, bay - 0.004, cab.height - 2 * t - 0.006), (t / 2, 0, cab.height / 2), DRAWER_RGBA),
        _box("floor", (d, inner_w, 0.006), (t + d / 2, 0, floor_z + 0.003), DRAWER_RGBA),
        _box(
            "wall_l",
            (d, 0.006, _WALL_H),
            (t + d / 2, inner_w / 2 - 0.003, floor_z + _WALL_H / 2),
            DRAWER_RGBA,
        ),
        _box(
            "wall_r",
            (d, 0.006, _WALL_H),
            (t + d / 2, -inner_w / 2 + 0.003, floor_z + _WALL_H / 2),
            DRAWER_RGBA,
        ),
        _box("wall_b", (0.006, inner_w, _WALL_H), (t + d - 0.003, 0, floor_z + _WALL_H / 2), DRAWER_RGBA),
        # T-shaped pull tab: a stem sticking out toward the robots and a cross bar at its end
        # (a long stem keeps the palm clear of the cabinet when the fingers close on its middle)
        _box(
            "handle_stem", (cab.stem_length, cab.stem_width, 0.03), (-cab.stem_length / 2, 0, hz), HANDLE_RGBA
        ),
        _box("handle_bar", (0.014, 0.06, 0.03), (hx, 0, hz), HANDLE_RGBA),
    ]
    inertial = (
        '<inertial><origin xyz="0.1 0 0.05"/><mass value="0.8"/>'
        '<inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.006"/></inertial>'
    )
    joint = (
        f'  <joint name="{name}_slide" type="prismatic">\n'
        f'    <parent link="carcass"/><child link="{name}"/>\n'
        f'    <origin xyz="0 {cab.bay_y(name):.4f} 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>\n'
        f'    <limit lower="0" upper="{cab.travel}" effort="100" velocity="1.0"/>\n'
        f'    <dynamics damping="8.0" friction="0.5"/>\n'
        f"  </joint>\n"
    )
    return f'  <link name="{name}">\n    {inertial}\n{"".join(parts)}  </link>\n{joint}'


def cabinet_urdf(cab: Cabinet) -> str:
    """The URDF text of ``cab``: a fixed carcass and one prismatic drawer per name, in the model's order."""
    body = _carcass(cab) + "".join(_drawer(cab, n) for n in cab.drawers)
    return f'<?xml version="1.0"?>\n<!-- generated by vlinbt.sim.assets.make_cabinet -->\n<robot name="{cab.name}">\n{body}</robot>\n'


def urdf_cache_dir() -> Path:
    """Where generated URDFs are kept: ``$VLINBT_CACHE_DIR/urdf``, else ``$XDG_CACHE_HOME/vlinbt/urdf``, else
    ``~/.cache/vlinbt/urdf``."""
    root = os.environ.get("VLINBT_CACHE_DIR")
    if root:
        return Path(root) / "urdf"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "vlinbt" / "urdf"


def cabinet_urdf_file(cab: Cabinet) -> Path:
    """A file holding ``cabinet_urdf(cab)`` for PyBullet to load, named by the text's hash in the URDF cache:
    written once (atomically) per geometry, so a run on a full disk whose cabinets were built before still
    builds them. A write that fails raises ``ResourceError`` naming the file."""
    text = cabinet_urdf(cab)
    folder = urdf_cache_dir()
    path = folder / f"cabinet-{hashlib.sha256(text.encode()).hexdigest()[:20]}.urdf"
    try:
        if path.read_text() == text:
            return path
    except OSError:
        pass
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=path.stem, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise ResourceError(
            f"cannot write cabinet {cab.name}'s URDF to {path}: {exc.strerror or exc} "
            "(set VLINBT_CACHE_DIR to a writable folder with room)"
        ) from None
    return path
