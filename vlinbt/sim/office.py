"""What a simulated office is made of and how it is put into PyBullet: its configuration (arms, objects,
cameras, disturbances, faults), the cabinet's drawer geometry, and the builders for cabinet, arms and
objects. ``World`` builds one from a ``WorldConfig``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p

from vlinbt.catalogue import ObjectClass, builtin_catalogue
from vlinbt.geometry import quat_from_yaw
from vlinbt.sim import panda
from vlinbt.sim.camera import CameraSpec
from vlinbt.sim.objects import create_object

__all__ = [
    "ArmConfig",
    "ObjectPlacement",
    "Disturbance",
    "CameraFaults",
    "WorldConfig",
    "DRAWER_NAMES",
    "DRAWER_FLOOR_Z",
    "DRAWER_INNER",
    "HANDLE_OFFSET",
    "load_cabinet",
    "load_arm",
    "spawn_object",
]

ASSETS = Path(__file__).parent / "assets"
DRAWER_NAMES = ("drawer_left", "drawer_middle", "drawer_right")
DRAWER_FLOOR_Z = 0.020  # top of a drawer's floor above the desk
DRAWER_INNER = (0.01, 0.23, 0.085)  # drawer frame: interior x from, x to, half width in y
HANDLE_OFFSET = np.array([-0.087, 0.0, 0.09])  # handle bar centre in the drawer frame


@dataclass
class ArmConfig:
    """One Panda: its name, base position on the desk and heading (rad about z)."""

    name: str
    base: tuple[float, float, float]
    yaw: float = 0.0


@dataclass
class ObjectPlacement:
    """Where an object starts. On the desk: ``xy``; in a drawer: ``drawer`` and ``xy`` in the drawer frame
    (x from the drawer front inward, y across). ``yaw`` about z in the world."""

    name: str
    cls: str
    xy: tuple[float, float]
    yaw: float = 0.0
    drawer: str | None = None
    # its class from the scenario's catalogue, with the object's own albedo when it has one (None: the built-in
    # class of that name)
    model: ObjectClass | None = None

    def __post_init__(self) -> None:
        if self.model is None:
            self.model = builtin_catalogue()[self.cls]


@dataclass
class Disturbance:
    """A scripted push or teleport of one body.

    Fires at ``at_s`` (sim time), or ``delay_s`` after its trigger, which watches ``trigger_body`` (default:
    the disturbed body): ``when_near`` (an end effector comes within that distance of it) or ``when_held``
    (it is lifted 3 cm above its resting height, i.e. carried).
    Effect: ``move_to`` (x, y, yaw on the desk), ``move_by`` (dx, dy, dyaw) or ``velocity`` (vx, vy, vz).
    """

    body: str
    at_s: float | None = None
    trigger_body: str | None = None
    when_near: float | None = None
    when_held: bool = False
    delay_s: float = 0.0
    move_to: tuple[float, float, float] | None = None
    move_by: tuple[float, float, float] | None = None
    velocity: tuple[float, float, float] | None = None
    triggered_at: float | None = field(default=None, repr=False)
    fired_at: float | None = field(default=None, repr=False)


@dataclass
class CameraFaults:
    """Injected camera faults: blank frames in [start, end) windows and Gaussian depth noise (m)."""

    dropouts: list[tuple[float, float]] = field(default_factory=list)
    depth_noise_m: float = 0.0


@dataclass
class WorldConfig:
    """Everything a World is built from: arms, objects, cameras, the cabinet's place and behaviour
    (stuck drawers, slide friction), the physics and control rates, scripted disturbances and faults."""

    arms: list[ArmConfig]
    objects: list[ObjectPlacement]
    cameras: list[CameraSpec]
    cabinet_xy: tuple[float, float] = (0.62, 0.0)
    physics_hz: int = 240
    disturbances: list[Disturbance] = field(default_factory=list)
    camera_faults: CameraFaults = field(default_factory=CameraFaults)
    stuck_drawers: tuple[str, ...] = ()
    drawer_friction_n: float = 1.5
    # Joint targets set once per control period are interpolated over its physics steps (see
    # World._apply_commands); 0 leaves each command as a step.
    control_hz: int = 30


def load_cabinet(client: int, config: WorldConfig) -> tuple[int, dict[str, int]]:
    """The cabinet at ``config.cabinet_xy``: its body and drawer name -> slide joint. Each slide has a
    velocity motor with target 0, which acts as Coulomb friction (a stuck drawer's is too strong to pull)."""
    cab = p.loadURDF(
        str(ASSETS / "cabinet.urdf"),
        basePosition=[config.cabinet_xy[0], config.cabinet_xy[1], 0.0],
        useFixedBase=True,
        physicsClientId=client,
    )
    drawer_links = {
        p.getJointInfo(cab, j, physicsClientId=client)[1].decode().removesuffix("_slide"): j
        for j in range(p.getNumJoints(cab, physicsClientId=client))
    }
    for name, j in drawer_links.items():
        force = 5000.0 if name in config.stuck_drawers else config.drawer_friction_n
        p.setJointMotorControl2(
            cab, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=force, physicsClientId=client
        )
    return cab, drawer_links


def load_arm(client: int, arm: ArmConfig, full_visuals: bool = False) -> int:
    """A Panda at its base with grippy fingers coupled to close together."""
    body = panda.load_panda(client, arm.base, quat_from_yaw(arm.yaw), full_visuals=full_visuals)
    for f in panda.FINGER_JOINTS:
        p.changeDynamics(body, f, lateralFriction=1.6, spinningFriction=0.01, physicsClientId=client)
    panda.couple_fingers(client, body)
    return body


def spawn_object(client: int, o: ObjectPlacement, drawer_origin: np.ndarray | None = None) -> int:
    """An object just above the desk at ``o.xy`` or, with ``drawer_origin`` (the drawer frame's world
    position), just above that drawer's floor at ``o.xy`` in the drawer frame."""
    spec = o.model
    if drawer_origin is None:
        pos = (o.xy[0], o.xy[1], spec.size[2] / 2 + 0.001)
    else:
        x, y = drawer_origin[0] + o.xy[0], drawer_origin[1] + o.xy[1]
        pos = (x, y, DRAWER_FLOOR_Z + spec.size[2] / 2 + 0.001)
    return create_object(client, spec, pos, quat_from_yaw(o.yaw))
