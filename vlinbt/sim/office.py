"""What a simulated office is made of and how it is put into PyBullet: its configuration (arms, objects,
cameras, furniture, disturbances, faults) and the builders for cabinets, arms and objects. ``World`` builds
one from a ``WorldConfig``. The cabinets' geometry is ``vlinbt.furniture.Cabinet``; their bodies are built
from a URDF generated from it into the URDF cache (``make_cabinet.cabinet_urdf_file``; nothing is written
into the package).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from vlinbt.catalogue import ObjectClass, builtin_catalogue
from vlinbt.furniture import DEFAULT_DRAWERS, Cabinet, DeskRegion, Furniture, office_cabinet
from vlinbt.geometry import quat_from_yaw
from vlinbt.sim import panda
from vlinbt.sim.assets.make_cabinet import cabinet_urdf_file
from vlinbt.sim.camera import CameraSpec
from vlinbt.sim.objects import create_object

__all__ = [
    "ArmConfig",
    "ObjectPlacement",
    "Disturbance",
    "CameraFaults",
    "WorldConfig",
    "DRAWER_NAMES",
    "load_cabinet",
    "load_arm",
    "spawn_object",
]

DRAWER_NAMES = DEFAULT_DRAWERS  # the drawers of the office's one cabinet (a scenario's ``cabinet:`` key)


@dataclass
class ArmConfig:
    """One Panda: its name, base position on the desk and heading (rad about z)."""

    name: str
    base: tuple[float, float, float]
    yaw: float = 0.0


@dataclass
class ObjectPlacement:
    """Where an object starts. On the desk: ``xy``; in a drawer: ``drawer`` and ``xy`` in the drawer frame
    (x from the drawer front inward, y across, turned with the cabinet). ``yaw`` about z in the world."""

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
    """Everything a World is built from: arms, objects, cameras, the cabinets (geometry; stuck drawers and
    slide friction) and desk regions, the physics and control rates, scripted disturbances and faults."""

    arms: list[ArmConfig]
    objects: list[ObjectPlacement]
    cameras: list[CameraSpec]
    cabinets: list[Cabinet] = field(default_factory=lambda: [office_cabinet()])
    regions: list[DeskRegion] = field(default_factory=list)
    physics_hz: int = 240
    disturbances: list[Disturbance] = field(default_factory=list)
    camera_faults: CameraFaults = field(default_factory=CameraFaults)
    stuck_drawers: tuple[str, ...] = ()
    drawer_friction_n: float = 1.5
    # Joint targets set once per control period are interpolated over its physics steps (see
    # World._apply_commands); 0 leaves each command as a step.
    control_hz: int = 30
    # the cameras' renderer (vlinbt.sim.renderer: auto, egl, tiny); None: $VLINBT_RENDERER, else tiny
    renderer: str | None = None
    # cameras draw again only around what moved (None or True: with the TinyRenderer; never with EGL;
    # False: whole frames; vlinbt.sim.camera)
    camera_patches: bool | None = None
    # fixed cameras draw the static bodies (the desk) once and frames without them (TinyRenderer only;
    # the same pixels, vlinbt.sim.backdrop); False: every frame draws them
    camera_backdrop: bool = True
    # (width, height) of every wrist camera's frames in place of its spec's; None: the spec's (320 x 240).
    # An option to measure (bench run-speed / perception --wrist-size), not the default
    wrist_camera_size: tuple[int, int] | None = None
    # True (what every table was measured with): physics resolves the panda_link7 / panda_hand mesh
    # overlap (vlinbt.sim.panda.STRUCTURAL_SELF_PAIRS) as a contact every step, ~15 kN inside the wrist.
    # False filters it as the collision queries do: a physics step ~45% cheaper and a wrist that tracks
    # its target, but grasps and places come out differently (a mouse lowered onto its pad drags the pad),
    # so it is an option to measure and retune with, not yet the default.
    wrist_overlap_contact: bool = True

    @property
    def furniture(self) -> Furniture:
        return Furniture(tuple(self.cabinets), tuple(self.regions))


def load_cabinet(client: int, model: Cabinet, config: WorldConfig) -> tuple[int, dict[str, int]]:
    """A cabinet built from its model: its body and drawer name -> slide joint. Each slide has a velocity
    motor with target 0, which acts as Coulomb friction (a stuck drawer's is too strong to pull)."""
    cab = p.loadURDF(
        str(cabinet_urdf_file(model)),
        basePosition=[model.xy[0], model.xy[1], 0.0],
        baseOrientation=quat_from_yaw(model.yaw).tolist(),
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


def load_arm(
    client: int, arm: ArmConfig, full_visuals: bool = False, wrist_overlap_contact: bool = True
) -> int:
    """A Panda at its base with grippy fingers coupled to close together (``WorldConfig.wrist_overlap_contact``:
    whether physics keeps the wrist's structural mesh overlap as a contact)."""
    body = panda.load_panda(
        client,
        arm.base,
        quat_from_yaw(arm.yaw),
        full_visuals=full_visuals,
        filter_structural=not wrist_overlap_contact,
    )
    for f in panda.FINGER_JOINTS:
        p.changeDynamics(body, f, lateralFriction=1.6, spinningFriction=0.01, physicsClientId=client)
    panda.couple_fingers(client, body)
    return body


def spawn_object(
    client: int, o: ObjectPlacement, drawer_origin: np.ndarray | None = None, cabinet: Cabinet | None = None
) -> int:
    """An object just above the desk at ``o.xy`` or, with ``drawer_origin`` (the drawer frame's world
    position) and its ``cabinet``, just above that drawer's floor at ``o.xy`` in the drawer frame."""
    spec = o.model
    if drawer_origin is None or cabinet is None:
        pos = (o.xy[0], o.xy[1], spec.size[2] / 2 + 0.001)
    else:
        c, s_ = np.cos(cabinet.yaw), np.sin(cabinet.yaw)
        x = drawer_origin[0] + (c * o.xy[0] - s_ * o.xy[1])
        y = drawer_origin[1] + (s_ * o.xy[0] + c * o.xy[1])
        pos = (x, y, cabinet.floor_z + spec.size[2] / 2 + 0.001)
    return create_object(client, spec, pos, quat_from_yaw(o.yaw))
