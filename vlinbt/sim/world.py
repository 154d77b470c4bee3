"""The simulated office: two Pandas at a desk, a cabinet with three sliding drawers, objects, cameras.

``World`` is held by the executor only. Behaviours and perception receive the two restricted faces it
hands out — ``world.robots`` (proprioception and commands) and ``world.cameras`` (RGB-D frames) — and the
evaluator receives ``world.ground_truth()``. Nothing else of the world reaches them, so ground truth stays
out of the loop by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p

from vlinbt.geometry import quat_from_yaw, yaw_of_quat
from vlinbt.sim import panda
from vlinbt.sim.camera import Camera, CameraFrame, CameraSpec
from vlinbt.sim.objects import CATALOGUE, DESK_TOP_Z, create_desk, create_object

__all__ = [
    "ArmConfig",
    "ObjectPlacement",
    "Disturbance",
    "CameraFaults",
    "WorldConfig",
    "World",
    "Robots",
    "Cameras",
    "GroundTruth",
    "Contact",
    "DRAWER_NAMES",
    "DRAWER_TRAVEL",
    "DRAWER_FLOOR_Z",
]

ASSETS = Path(__file__).parent / "assets"
DRAWER_NAMES = ("drawer_left", "drawer_middle", "drawer_right")
DRAWER_TRAVEL = 0.18
DRAWER_FLOOR_Z = 0.020  # top of a drawer's floor above the desk
DRAWER_INNER = (0.01, 0.23, 0.085)  # drawer frame: interior x from, x to, half width in y
HANDLE_OFFSET = np.array([-0.087, 0.0, 0.09])  # handle bar centre in the drawer frame


@dataclass
class ArmConfig:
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


@dataclass
class Contact:
    arm: str
    link: int
    other: str
    other_link: int


class World:
    """Owns the PyBullet client, the bodies by name and sim time."""

    def __init__(self, config: WorldConfig, seed: int = 0, gui: bool = False):
        self.config = config
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / config.physics_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=80, deterministicOverlappingPairs=1, physicsClientId=c
        )
        self.dt = 1.0 / config.physics_hz
        self.step_count = 0
        self._collisions: list[Contact] = []
        self._collisions_at = -1
        self._states: dict[str, tuple[int, panda.ArmState]] = {}  # arm -> (step_count, state)
        self.bodies: dict[str, int] = {}
        self._names: dict[int, str] = {}

        self._add("desk", create_desk(c))
        cab = p.loadURDF(
            str(ASSETS / "cabinet.urdf"),
            basePosition=[config.cabinet_xy[0], config.cabinet_xy[1], 0.0],
            useFixedBase=True,
            physicsClientId=c,
        )
        self._add("cabinet", cab)
        self.drawer_links = {
            p.getJointInfo(cab, j, physicsClientId=c)[1].decode().removesuffix("_slide"): j
            for j in range(p.getNumJoints(cab, physicsClientId=c))
        }
        for name, j in self.drawer_links.items():
            stuck = name in config.stuck_drawers
            force = 5000.0 if stuck else config.drawer_friction_n
            # a velocity motor with target 0 acts as Coulomb friction on the slide
            p.setJointMotorControl2(
                cab, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=force, physicsClientId=c
            )

        self.arm_names = [a.name for a in config.arms]
        for a in config.arms:
            body = panda.load_panda(c, a.base, quat_from_yaw(a.yaw), full_visuals=gui)
            for f in panda.FINGER_JOINTS:
                p.changeDynamics(body, f, lateralFriction=1.6, spinningFriction=0.01, physicsClientId=c)
            panda.couple_fingers(c, body)
            self._add(a.name, body)
        self._q_target = {a: panda.HOME_Q.copy() for a in self.arm_names}
        # a command's start (the servo's setpoint when it was given) and how many physics steps it has run
        self._q_from = {a: panda.HOME_Q.copy() for a in self.arm_names}
        self._interp_k = {a: 0 for a in self.arm_names}
        self._interp_n = max(1, config.physics_hz // config.control_hz) if config.control_hz > 0 else 1
        self._finger_target = {a: panda.FINGER_OPEN for a in self.arm_names}

        for o in config.objects:
            self._add(o.name, self._spawn(o))
        self._rest_z = {o.name: self.pose(o.name)[0][2] for o in config.objects}

        self._cameras: dict[str, Camera] = {}
        for spec in config.cameras:
            mount = self.bodies[spec.mount] if spec.mount else None
            self._cameras[spec.name] = Camera(c, spec, mount, panda.HAND_LINK)
        self.robots = Robots(self)
        self.cameras = Cameras(self)
        self._apply_commands()
        self.step(int(0.3 * config.physics_hz))  # let objects settle

    # ----------------------------------------------------------------- construction
    def _add(self, name: str, body: int) -> None:
        self.bodies[name] = body
        self._names[body] = name

    def drawer_frame(self, drawer: str) -> np.ndarray:
        """World position of a drawer's frame origin (front face centre at the desk)."""
        ls = p.getLinkState(self.bodies["cabinet"], self.drawer_links[drawer], physicsClientId=self.client)
        return np.array(ls[4])

    def _spawn(self, o: ObjectPlacement) -> int:
        spec = CATALOGUE[o.cls]
        if o.drawer is None:
            pos = (o.xy[0], o.xy[1], spec.size[2] / 2 + 0.001)
        else:
            origin = self.drawer_frame(o.drawer)
            pos = (origin[0] + o.xy[0], origin[1] + o.xy[1], DRAWER_FLOOR_Z + spec.size[2] / 2 + 0.001)
        return create_object(self.client, spec, pos, quat_from_yaw(o.yaw))

    # ----------------------------------------------------------------- time
    @property
    def sim_time(self) -> float:
        return self.step_count * self.dt

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self._run_disturbances()
            moving = [a for a in self.arm_names if self._interp_k[a] <= self._interp_n]
            for a in moving:
                self._interp_k[a] += 1
            if moving:
                self._apply_commands(moving, fingers=False)
            p.stepSimulation(physicsClientId=self.client)
            self.step_count += 1

    def invalidate_state(self) -> None:
        """Forget the cached arm states and contacts: call after moving bodies outside ``step`` (a reset)."""
        self._states.clear()
        self._collisions_at = -1

    def _command(self, arm: str, q: np.ndarray) -> None:
        """A new joint target for ``arm``, reached over one control period from the servo's setpoint now."""
        self._q_from[arm] = self._setpoint(arm)
        self._q_target[arm] = q
        self._interp_k[arm] = 0
        self._apply_commands([arm], fingers=False)

    def _setpoint(self, arm: str) -> np.ndarray:
        """The joint target the servo was last sent (a point on the current command's line)."""
        k, n = self._interp_k[arm], self._interp_n
        q0, q1 = self._q_from[arm], self._q_target[arm]
        return q1.copy() if k >= n else q0 + (q1 - q0) * (k / n)

    def _apply_commands(self, arms: list[str] | None = None, fingers: bool = True) -> None:
        """Send the joint motors their targets for the coming physics step.

        A joint target is given once per control period (1 / control_hz). Sent as a step, the position
        servo lunged at it and stalled: within each period the hand sped up to twice its mean speed and
        back (0.1-0.8 m/s at 0.36 m/s mean, measured on a drawer pull), so whatever it pushed or carried
        was jerked 30 times a second. Instead the target moves along the line from the servo's setpoint at
        the command (so the setpoint never jumps) to the commanded joints over the period's physics
        steps, with that line's speed as the servo's target velocity; a period that ends with no new
        command holds the target still.
        """
        c = self.client
        n = self._interp_n
        for a in arms if arms is not None else self.arm_names:
            body = self.bodies[a]
            q = self._setpoint(a)
            if self._interp_k[a] > n:  # the period ended with no new command: hold still
                v = np.zeros(7)
            else:
                v = (self._q_target[a] - self._q_from[a]) / (n * self.dt)
            p.setJointMotorControlArray(
                body,
                list(panda.ARM_JOINTS),
                p.POSITION_CONTROL,
                targetPositions=q.tolist(),
                targetVelocities=v.tolist(),
                forces=[87.0] * 4 + [12.0] * 3,
                positionGains=[0.35] * 7,
                velocityGains=[1.0] * 7,
                physicsClientId=c,
            )
            if not fingers:
                continue
            p.setJointMotorControlArray(
                body,
                list(panda.FINGER_JOINTS),
                p.POSITION_CONTROL,
                targetPositions=[self._finger_target[a]] * 2,
                forces=[40.0, 40.0],
                positionGains=[0.2, 0.2],
                physicsClientId=c,
            )

    # ----------------------------------------------------------------- ground-truth internals
    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = p.getBasePositionAndOrientation(self.bodies[name], physicsClientId=self.client)
        return np.array(pos), np.array(quat)

    def _run_disturbances(self) -> None:
        t = self.sim_time
        for d in self.config.disturbances:
            if d.fired_at is not None:
                continue
            if d.triggered_at is None:
                if d.at_s is not None:
                    if t >= d.at_s:
                        d.triggered_at = t
                    continue
                watched = d.trigger_body or d.body
                if d.when_near is not None:
                    pos = self.pose(watched)[0]
                    if any(np.linalg.norm(self._ee_pos(a) - pos) < d.when_near for a in self.arm_names):
                        d.triggered_at = t
                elif d.when_held and self.pose(watched)[0][2] > self._rest_z[watched] + 0.03:
                    d.triggered_at = t
            if d.triggered_at is not None and t >= d.triggered_at + d.delay_s:
                self._fire(d)
                d.fired_at = t

    def ee_position(self, arm: str) -> np.ndarray:
        """An arm's grasp-frame position: from the state already read this step, else one link read."""
        state = self._state_this_step(arm)
        return state.ee_pos if state is not None else self._ee_pos(arm)

    def _state_this_step(self, arm: str) -> panda.ArmState | None:
        """The arm state already read since the last physics step, if any."""
        cached = self._states.get(arm)
        return cached[1] if cached is not None and cached[0] == self.step_count else None

    def _ee_pos(self, arm: str) -> np.ndarray:
        """Grasp-frame position only (checked every physics step while a when_near trigger waits)."""
        ls = p.getLinkState(
            self.bodies[arm], panda.EE_LINK, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.array(ls[4])

    def _fire(self, d: Disturbance) -> None:
        c, body = self.client, self.bodies[d.body]
        pos, quat = self.pose(d.body)
        if d.move_to is not None or d.move_by is not None:
            if d.move_to is not None:
                x, y, yaw = d.move_to
            else:
                x, y, yaw = pos[0] + d.move_by[0], pos[1] + d.move_by[1], yaw_of_quat(quat) + d.move_by[2]
            p.resetBasePositionAndOrientation(
                body, [x, y, pos[2]], quat_from_yaw(yaw).tolist(), physicsClientId=c
            )
            p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        if d.velocity is not None:
            p.resetBaseVelocity(body, list(d.velocity), [0, 0, 0], physicsClientId=c)

    def collisions(self) -> list[Contact]:
        """Arm contacts that count as collisions: arm-arm, arm-self and arm-furniture (desk, cabinet) for
        every link but the fingers, and arm-object for the links above the hand. The fingers and the palm
        touching a manipulated object is grasping, not a collision."""
        # contact points only change when physics steps, and the leaves and the executor both ask each tick
        if self._collisions_at == self.step_count:
            return list(self._collisions)
        out = []
        objects = {self.bodies[o.name] for o in self.config.objects}
        for a in self.arm_names:
            body = self.bodies[a]
            for cp in p.getContactPoints(bodyA=body, physicsClientId=self.client):
                link, other, olink = cp[3], cp[2], cp[4]
                if link in panda.FINGER_JOINTS or link == -1:
                    continue
                if other == body and (olink in panda.FINGER_JOINTS or link in panda.FINGER_JOINTS):
                    continue
                if other == body and abs(olink - link) <= 2:  # adjacent links (the Panda meshes graze at 6-8)
                    continue
                if cp[8] > -0.001:  # touching, not penetrating
                    continue
                if other in objects and link == panda.HAND_LINK:
                    continue
                out.append(Contact(a, link, self._names.get(other, str(other)), olink))
        self._collisions, self._collisions_at = out, self.step_count
        return list(out)

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(self)

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)


class Robots:
    """What the behaviours may know and command of the arms: proprioception and joint/gripper targets."""

    def __init__(self, world: World):
        self._w = world
        self.names = list(world.arm_names)

    def state(self, arm: str) -> panda.ArmState:
        """Joints, grasp-frame pose and link positions; read once per physics step and shared (read-only
        arrays: a caller that wants to change one takes a copy)."""
        w = self._w
        cached = w._state_this_step(arm)
        if cached is not None:
            return cached
        s = panda.read_arm_state(w.client, w.bodies[arm])
        for v in (s.base_pos, s.base_quat, s.q, s.ee_pos, s.ee_quat, s.link_positions):
            v.setflags(write=False)
        w._states[arm] = (w.step_count, s)
        return s

    def states(self) -> list[panda.ArmState]:
        return [self.state(a) for a in self.names]

    def set_joint_targets(self, arm: str, q) -> None:
        self._w._command(arm, np.clip(np.asarray(q, float), panda.JOINT_LOWER, panda.JOINT_UPPER))

    def move_by(self, arm: str, dq) -> None:
        """Command the measured joints plus a bounded change (the policy's action)."""
        dq = np.clip(np.asarray(dq, float), -panda.MAX_DELTA_Q, panda.MAX_DELTA_Q)
        self.set_joint_targets(arm, self.state(arm).q + dq)

    def hold(self, arm: str) -> None:
        self.set_joint_targets(arm, self.state(arm).q)

    def joint_targets(self, arm: str) -> np.ndarray:
        return self._w._q_target[arm].copy()

    def set_gripper(self, arm: str, width: float) -> None:
        """Target opening between the fingers (0 closed .. 0.08 open)."""
        self._w._finger_target[arm] = float(np.clip(width / 2.0, 0.0, panda.FINGER_OPEN))
        self._w._apply_commands([arm])

    def finger_width(self, arm: str) -> float:
        return self.state(arm).finger_width

    def finger_force(self, arm: str) -> float:
        """Summed normal force on the two fingers from anything else (a tactile reading)."""
        body = self._w.bodies[arm]
        total = 0.0
        for f in panda.FINGER_JOINTS:
            for cp in p.getContactPoints(bodyA=body, linkIndexA=f, physicsClientId=self._w.client):
                if cp[2] != body:
                    total += cp[9]
        return total

    def inverse_kinematics(self, arm: str, pos, quat, iterations: int = 60) -> np.ndarray:
        """Joint configuration placing this arm's grasp frame at (pos, quat), from its own kinematic
        model seeded at the current joints (the arm's controller knows its model; this is no world state)."""
        w, body = self._w, self._w.bodies[arm]
        q0 = self.state(arm).q
        sol = p.calculateInverseKinematics(
            body,
            panda.EE_LINK,
            list(pos),
            list(quat),
            lowerLimits=panda.JOINT_LOWER.tolist() + [0, 0],
            upperLimits=panda.JOINT_UPPER.tolist() + [0.04, 0.04],
            jointRanges=(panda.JOINT_UPPER - panda.JOINT_LOWER).tolist() + [0.04, 0.04],
            restPoses=q0.tolist() + [0.02, 0.02],
            maxNumIterations=iterations,
            residualThreshold=1e-5,
            physicsClientId=w.client,
        )
        return np.clip(np.array(sol[:7]), panda.JOINT_LOWER, panda.JOINT_UPPER)

    def collisions(self) -> list[Contact]:
        """Contact sensing for every arm: the contacts that count as collisions (see World.collisions)."""
        return self._w.collisions()

    def contacts(self, arm: str) -> list[str]:
        """Contact sensing: "link N - what" for each colliding contact of this arm (see World.collisions)."""
        return [f"link {c.link} - {c.other}" for c in self._w.collisions() if c.arm == arm]

    def in_collision(self, arm: str) -> bool:
        return bool(self.contacts(arm))


class Cameras:
    """Camera frames and calibration: the only view of the world perception gets."""

    def __init__(self, world: World):
        self._w = world
        self.names = list(world._cameras)

    def spec(self, name: str) -> CameraSpec:
        return self._w._cameras[name].spec

    def intrinsics(self, name: str) -> np.ndarray:
        return self._w._cameras[name].K.copy()

    def render(self, name: str, with_segmentation: bool = False) -> CameraFrame:
        w = self._w
        frame = w._cameras[name].render(w.sim_time, with_segmentation)
        faults = w.config.camera_faults
        if any(a <= w.sim_time < b for a, b in faults.dropouts):
            frame.rgb[:] = 0
            frame.depth[:] = 0.0
        elif faults.depth_noise_m > 0:
            valid = frame.depth > 0
            frame.depth[valid] += w.rng.normal(0.0, faults.depth_noise_m, int(valid.sum())).astype(np.float32)
        return frame


class GroundTruth:
    """True poses and scene predicates, for the evaluator and the report only."""

    def __init__(self, world: World):
        self._w = world

    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        return self._w.pose(name)

    def pose_tuple(self, name: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``pose`` as PyBullet gives it, (position, quaternion xyzw) tuples: for per-tick recording."""
        w = self._w
        return p.getBasePositionAndOrientation(w.bodies[name], physicsClientId=w.client)

    def drawer_opening(self, drawer: str) -> float:
        w = self._w
        return float(
            p.getJointState(w.bodies["cabinet"], w.drawer_links[drawer], physicsClientId=w.client)[0]
        )

    def handle_position(self, drawer: str) -> np.ndarray:
        return self._w.drawer_frame(drawer) + HANDLE_OFFSET

    def _resting(self, item: str) -> bool:
        w = self._w
        lin, ang = p.getBaseVelocity(w.bodies[item], physicsClientId=w.client)
        held = any(
            cp[2] == w.bodies[item]
            for a in w.arm_names
            for f in panda.FINGER_JOINTS
            for cp in p.getContactPoints(bodyA=w.bodies[a], linkIndexA=f, physicsClientId=w.client)
        )
        return np.linalg.norm(lin) < 0.05 and not held

    def on(self, item: str, surface: str) -> bool:
        """Item rests on top of a surface object (inside its footprint, just above its top face)."""
        ip, _ = self.pose(item)
        sp, sq = self.pose(surface)
        size = CATALOGUE[self._w_cls(surface)].size
        local = _to_local(sp, sq, ip)
        top = sp[2] + size[2] / 2
        inside = abs(local[0]) <= size[0] / 2 and abs(local[1]) <= size[1] / 2
        return bool(inside and 0.0 < ip[2] - top < 0.05 and self._resting(item))

    def inside(self, item: str, container: str) -> bool:
        ip, _ = self.pose(item)
        if container in self._w.drawer_links:
            local = ip - self._w.drawer_frame(container)
            x0, x1, hw = DRAWER_INNER
            return bool(x0 <= local[0] <= x1 and abs(local[1]) <= hw and ip[2] < DRAWER_FLOOR_Z + 0.05)
        cp, cq = self.pose(container)
        size = CATALOGUE[self._w_cls(container)].size
        local = _to_local(cp, cq, ip)
        return bool(
            abs(local[0]) <= size[0] / 2
            and abs(local[1]) <= size[1] / 2
            and local[2] < size[2] / 2
            and self._resting(item)
        )

    def on_desk(self, item: str) -> bool:
        """Item rests on the desk's top face itself (not on another object, in a drawer or a box)."""
        ip, _ = self.pose(item)
        half_h = CATALOGUE[self._w_cls(item)].size[2] / 2
        return bool(
            abs(ip[2] - half_h - DESK_TOP_Z) < 0.02
            and not any(self.inside(item, d) for d in self._w.drawer_links)
            and self._resting(item)
        )

    def gripped_by(self, arm: str) -> set[str]:
        """Objects both fingers of ``arm`` touch."""
        w = self._w
        names = {body: name for name, body in w.bodies.items()}
        touched = [
            {
                names.get(cp[2])
                for cp in p.getContactPoints(bodyA=w.bodies[arm], linkIndexA=f, physicsClientId=w.client)
            }
            for f in panda.FINGER_JOINTS
        ]
        both = set.intersection(*touched) if touched else set()
        return {n for n in both if n is not None and n != arm}

    def tilt_rad(self, item: str) -> float:
        """Angle between the item's up axis and the world's."""
        _, q = self.pose(item)
        rot = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        return float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))

    def _w_cls(self, name: str) -> str:
        return next(o.cls for o in self._w.config.objects if o.name == name)

    def distance_xy(self, a: str, b: str) -> float:
        return float(np.linalg.norm(self.pose(a)[0][:2] - self.pose(b)[0][:2]))


def _to_local(frame_pos, frame_quat, point) -> np.ndarray:
    rot = np.array(p.getMatrixFromQuaternion(frame_quat)).reshape(3, 3)
    return rot.T @ (np.asarray(point) - frame_pos)
