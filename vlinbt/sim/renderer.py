"""Which renderer draws the simulated cameras: PyBullet's EGL plugin or its CPU TinyRenderer.

``tiny`` is PyBullet's built-in software rasteriser, always there, and the default. ``egl`` is the
``eglRenderer`` plugin PyBullet ships: OpenGL through EGL, which on a machine without a GPU is Mesa's
llvmpipe (software GL). ``auto`` is ``egl`` when the plugin loads and draws a correct test frame (a box of
known colour at a known depth, in a throwaway client, once per process), else ``tiny``; it says which on
stderr once.

The plugin works per physics client and only sees bodies created after it was loaded, so a world loads it
right after connecting (``attach``) and unloads it before disconnecting (``detach``). Once loaded, every
``getCameraImage`` of that client goes through it, whatever ``renderer=`` asks for. Its frames, moved by
half a pixel (``vlinbt.sim.camera.EGL_PIXEL_SHIFT``), have the TinyRenderer's geometry: the same
segmentation and depth to a fraction of a millimetre; its shading differs (its own lights, shadows,
highlights; getCameraImage's light coefficients do not reach it).

Why tiny stays the default (measured on the 2-core llvmpipe machine): a whole 320x240 frame costs about the
same CPU either way (~25 ms), but a plugin call costs ~15 ms whatever its size, so the cameras' redraw of
only the pixels around what moved (``vlinbt.sim.camera``), which is most frames, pays only with the
TinyRenderer; and the plugin's shadows would make such patches wrong anyway.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pybullet as p

from vlinbt.errors import ConfigError

__all__ = [
    "RENDERERS",
    "DEFAULT_RENDERER",
    "RENDERER_ENV",
    "egl_works",
    "resolve",
    "attach",
    "detach",
    "quiet_output",
]

RENDERERS = ("auto", "egl", "tiny")
DEFAULT_RENDERER = "tiny"
# overrides the default renderer of worlds whose config does not name one (benchmarks, tests)
RENDERER_ENV = "VLINBT_RENDERER"
# llvmpipe's rasteriser threads (read by Mesa when the plugin creates its context)
LP_THREADS_ENV = "LP_NUM_THREADS"
DEFAULT_LP_THREADS = "1"

_probe: tuple[bool, str] | None = None  # (works, why) of this process's test frame
_said = False


_libc = None


@contextmanager
def quiet_output() -> Iterator[None]:
    """Drop what the plugin prints with C's printf (its GL vendor and "EGL device choice" at load,
    "ven = ..." at every frame, "Destroy EGL OpenGL window" at unload), so that stdout stays the caller's
    (a benchmark's JSON) and stderr the run's own messages."""
    global _libc
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        fds = (sys.__stdout__.fileno(), sys.__stderr__.fileno())
        saved = [os.dup(fd) for fd in fds]
    except (AttributeError, OSError, ValueError):
        yield
        return
    if _libc is None:
        import ctypes

        _libc = ctypes.CDLL(None)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        _libc.fflush(None)  # C's buffered text goes where it was printed to, not to the restored streams
        for fd, old in zip(fds, saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


def _plugin_path() -> str | None:
    import importlib.util

    spec = importlib.util.find_spec("eglRenderer")
    return None if spec is None else spec.origin


def _load(client: int) -> int:
    """The plugin's id in ``client``, or -1 when it does not load."""
    path = _plugin_path()
    if path is None:
        return -1
    # llvmpipe reads its thread count when the plugin makes its context: one thread, unless the user set it
    # (measured: a frame is no faster on two, and slower with a busy neighbour); not left in the environment
    own = LP_THREADS_ENV not in os.environ
    if own:
        os.environ[LP_THREADS_ENV] = DEFAULT_LP_THREADS
    try:
        with quiet_output():
            return p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=client)
    finally:
        if own:
            os.environ.pop(LP_THREADS_ENV, None)


def _test_frame() -> tuple[bool, str]:
    """Draw a red box 1 m in front of a camera through the plugin in a client of its own; whether the
    frame shows it (colour, depth) and, if not, why."""
    if _plugin_path() is None:
        return False, "pybullet has no eglRenderer plugin"
    c = p.connect(p.DIRECT)
    try:
        plugin = _load(c)
        if plugin < 0:
            return False, "the eglRenderer plugin did not load (no libEGL?)"
        box = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.2, 0.2, 0.05], rgbaColor=[1, 0, 0, 1], physicsClientId=c
        )
        p.createMultiBody(0, -1, box, basePosition=[0, 0, 0], physicsClientId=c)
        near, far, w, h = 0.1, 3.0, 64, 48
        view = p.computeViewMatrix([0, 0, 1.05], [0, 0, 0], [1, 0, 0], physicsClientId=c)
        proj = p.computeProjectionMatrixFOV(60, w / h, near, far, physicsClientId=c)
        with quiet_output():
            _, _, rgba, depth_buf, _ = p.getCameraImage(
                w,
                h,
                view,
                proj,
                renderer=p.ER_BULLET_HARDWARE_OPENGL,
                flags=p.ER_NO_SEGMENTATION_MASK,
                physicsClientId=c,
            )
            p.unloadPlugin(plugin, physicsClientId=c)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[..., :3].astype(int)
        d = np.asarray(depth_buf, dtype=np.float64).reshape(h, w)
        z = far * near / (far - (far - near) * d)
        centre, corner = rgb[h // 2, w // 2], rgb[0, 0]
        if not (centre[0] > 100 and centre[0] > centre[1] + 60 and centre[0] > centre[2] + 60):
            return False, f"the plugin's test frame shows no red box (centre pixel {centre.tolist()})"
        if abs(z[h // 2, w // 2] - 1.0) > 0.01 or d[0, 0] < 0.999 or (corner == centre).all():
            return False, f"the plugin's test frame has the box at {z[h // 2, w // 2]:.3f} m, not 1.000 m"
        return True, "the eglRenderer plugin drew a correct test frame"
    finally:
        p.disconnect(c)


def egl_works() -> tuple[bool, str]:
    """Whether the EGL plugin loads and draws a correct test frame here (worked out once per process)."""
    global _probe
    if _probe is None:
        try:
            _probe = _test_frame()
        except p.error as exc:
            _probe = (False, f"the eglRenderer plugin failed: {exc}")
    return _probe


def resolve(requested: str | None) -> str:
    """The renderer a world uses for ``requested`` (None: ``$VLINBT_RENDERER``, else the default):
    ``egl`` or ``tiny``. ``egl`` where the plugin does not work is an error that says why."""
    global _said
    name = requested or os.environ.get(RENDERER_ENV) or DEFAULT_RENDERER
    if name not in RENDERERS:
        raise ConfigError(f"renderer: unknown renderer {name!r} (expected one of {', '.join(RENDERERS)})")
    if name == "tiny":
        return name
    works, why = egl_works()
    if name == "egl":
        if not works:
            raise ConfigError(f"renderer: egl is not available here: {why} (use --renderer tiny or auto)")
        return name
    chosen = "egl" if works else "tiny"
    if not _said:
        print(f"vlinbt: renderer auto: {chosen} ({why})", file=sys.stderr)
        _said = True
    return chosen


def attach(client: int, renderer: str) -> int | None:
    """Load the plugin into a fresh ``client`` for ``renderer`` (``egl``): its id to ``detach``, or None
    for ``tiny``. Call before any body is created: the plugin draws only bodies made after it."""
    if renderer != "egl":
        return None
    plugin = _load(client)
    if plugin < 0:
        raise ConfigError("renderer: egl: the eglRenderer plugin did not load into the world's client")
    return plugin


def detach(client: int, plugin: int | None) -> None:
    """Unload the plugin ``attach`` loaded (nothing for None or a client already gone)."""
    if plugin is None or not p.isConnected(client):
        return
    with quiet_output():
        p.unloadPlugin(plugin, physicsClientId=client)
