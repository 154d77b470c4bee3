"""The simulated office: two Pandas at a desk, cabinets of sliding drawers, objects, cameras.

``World`` is held by the executor only. Behaviours and perception receive the two restricted faces it
hands out: ``world.robots`` (proprioception and commands, ``vlinbt.sim.robots``) and ``world.cameras``
(RGB-D frames, ``vlinbt.sim.camera``); the evaluator receives ``world.ground_truth()``
(``vlinbt.sim.ground_truth``). Nothing else of the world reaches them, so ground truth stays out of the
loop by construction. The configuration and the builders are in ``vlinbt.sim.office``; this module is the
stepped world (physics time, command interpolation, scripted disturbances, contacts) and re-exports the
names its users import from it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p

from vlinbt.furniture import Cabinet
from vlinbt.geometry import quat_from_yaw, yaw_of_quat
from vlinbt.sim import panda
from vlinbt.sim.backdrop import Backdrop
from vlinbt.sim.camera import Camera, Cameras
from vlinbt.sim.ground_truth import GroundTruth
from vlinbt.sim.objects import create_desk
from vlinbt.sim.office import (
    DRAWER_NAMES,
    ArmConfig,
    CameraFaults,
    Disturbance,
    ObjectPlacement,
    WorldConfig,
    load_arm,
    load_cabinet,
    spawn_object,
)
from vlinbt.sim.renderer import attach as attach_renderer
from vlinbt.sim.renderer import detach as detach_renderer
from vlinbt.sim.renderer import resolve as resolve_renderer
from vlinbt.sim.robots import Contact, Robots

# Penetration from which an arm's contact counts as a collision: shallower, the meshes graze (a palm on the
# handle it pulls).
COLLISION_DEPTH_M = 0.001
# Normal force from which two arms touching count as pressed together however shallow the contact: the
# solver holds bodies driven into each other ~1e-5 m apart, under COLLISION_DEPTH_M (two_goals seed 0: the
# left arm's panda_link6 on the right arm's panda_link5 at up to 621 N for 0.3 s, no contact 1 mm deep;
# two arms swung into each other: 140-195 N at 1e-5 m).
ARM_PRESS_N = 1.0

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
]


class World:
    """Owns the PyBullet client, the bodies by name and sim time."""

    def __init__(self, config: WorldConfig, seed: int = 0, gui: bool = False, renderer: str | None = None):
        self.config = config
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        # the cameras' renderer (vlinbt.sim.renderer): the argument, else the config's, else the default
        self.renderer = "tiny" if gui else resolve_renderer(renderer or config.renderer)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        self._plugin: int | None = None
        try:
            self._build(config, gui)
        except BaseException:
            self.close()
            raise

    def _build(self, config: WorldConfig, gui: bool) -> None:
        c = self.client
        self._plugin = attach_renderer(c, self.renderer)  # before any body: the plugin sees only later ones
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / config.physics_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=80, deterministicOverlappingPairs=1, physicsClientId=c
        )
        self.dt = 1.0 / config.physics_hz
        self.step_count = 0
        self._collisions: list[Contact] = []
        self._presses: list[tuple[str, int, str, int, float]] = []
        self._collisions_at = -1
        self._states: dict[str, tuple[int, panda.ArmState]] = {}  # arm -> (step_count, state)
        self.bodies: dict[str, int] = {}
        self._names: dict[int, str] = {}

        self._add("desk", create_desk(c))
        self.furniture = config.furniture
        self.drawer_links: dict[str, int] = {}  # drawer -> its slide joint in its cabinet's body
        self.drawer_cabinet: dict[str, Cabinet] = {}  # drawer -> the cabinet (model) it is in
        for model in config.cabinets:
            cab, links = load_cabinet(c, model, config)
            self._add(model.name, cab)
            self.drawer_links.update(links)
            self.drawer_cabinet.update(dict.fromkeys(links, model))

        self.arm_names = [a.name for a in config.arms]
        for a in config.arms:
            self._add(
                a.name, load_arm(c, a, full_visuals=gui, wrist_overlap_contact=config.wrist_overlap_contact)
            )
        self._q_target = {a: panda.HOME_Q.copy() for a in self.arm_names}
        # a command's start (the servo's setpoint when it was given) and how many physics steps it has run
        self._q_from = {a: panda.HOME_Q.copy() for a in self.arm_names}
        self._interp_k = {a: 0 for a in self.arm_names}
        self._interp_n = max(1, config.physics_hz // config.control_hz) if config.control_hz > 0 else 1
        self._finger_target = {a: panda.FINGER_OPEN for a in self.arm_names}

        for o in config.objects:
            origin = None if o.drawer is None else self.drawer_frame(o.drawer)
            cabinet = None if o.drawer is None else self.drawer_cabinet[o.drawer]
            self._add(o.name, spawn_object(c, o, origin, cabinet))
        self._rest_z = {o.name: self.pose(o.name)[0][2] for o in config.objects}

        self._cameras: dict[str, Camera] = {}
        # the desk never moves: a fixed camera draws it once (vlinbt.sim.backdrop)
        backdrop = None
        if self.renderer == "tiny" and not gui and config.camera_backdrop:
            backdrop = Backdrop(c, [(self.bodies["desk"], create_desk)])
        for spec in config.cameras:
            mount = self.bodies[spec.mount] if spec.mount else None
            if mount is not None and config.wrist_camera_size is not None:
                width, height = config.wrist_camera_size
                spec = dataclasses.replace(spec, width=width, height=height)
            self._cameras[spec.name] = Camera(
                c, spec, mount, panda.HAND_LINK, self.renderer, config.camera_patches, backdrop
            )
        self.robots = Robots(self)
        self.cameras = Cameras(self)
        self._apply_commands()
        self.step(int(0.3 * config.physics_hz))  # let objects settle

    # ----------------------------------------------------------------- construction
    def _add(self, name: str, body: int) -> None:
        self.bodies[name] = body
        self._names[body] = name

    def furniture_bounds(self) -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
        """Axis-aligned bounds (min, max) of the desk, each cabinet's carcass (by cabinet name) and each
        drawer (by drawer name) as they are now, for drawing them (a turned cabinet's are its hull's)."""
        c = self.client
        out = {"desk": p.getAABB(self.bodies["desk"], -1, physicsClientId=c)}
        for model in self.config.cabinets:
            out[model.name] = p.getAABB(self.bodies[model.name], -1, physicsClientId=c)
        out.update(
            {d: p.getAABB(self.drawer_body(d), j, physicsClientId=c) for d, j in self.drawer_links.items()}
        )
        return out

    def drawer_body(self, drawer: str) -> int:
        """The body of the cabinet a drawer is in."""
        return self.bodies[self.drawer_cabinet[drawer].name]

    def drawer_frame(self, drawer: str) -> np.ndarray:
        """World position of a drawer's frame origin (front face centre at the desk)."""
        ls = p.getLinkState(self.drawer_body(drawer), self.drawer_links[drawer], physicsClientId=self.client)
        return np.array(ls[4])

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
        """Forget the cached arm states, contacts and camera frames: call after moving bodies outside ``step``
        (a reset)."""
        self._states.clear()
        self._collisions_at = -1
        for cam in self._cameras.values():
            cam.forget()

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

        A joint target is given once per control period (1 / control_hz). Within the period the servo's
        target moves along the line from its setpoint at the command (so the setpoint never jumps) to the
        commanded joints, one physics step at a time, with that line's speed as the servo's target
        velocity; a period that ends with no new command holds the target still. (A target sent as a step
        makes the position servo lunge and stall in every period, jerking whatever the hand pushes or
        carries at the control rate.)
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
        arms = {self.bodies[a]: i for i, a in enumerate(self.arm_names)}
        presses: dict[tuple[str, int, str, int], float] = {}
        for i, a in enumerate(self.arm_names):
            body = self.bodies[a]
            for cp in p.getContactPoints(bodyA=body, physicsClientId=self.client):
                link, other, olink = cp[3], cp[2], cp[4]
                # two arms pressed together, whatever the depth (GroundTruth.arm_presses), from one side
                if cp[9] >= ARM_PRESS_N and arms.get(other, -1) > i and cp[8] > -COLLISION_DEPTH_M:
                    key = (a, link, self.arm_names[arms[other]], olink)
                    presses[key] = max(presses.get(key, 0.0), float(cp[9]))
                if link in panda.FINGER_JOINTS or link == -1:
                    continue
                if other == body and (olink in panda.FINGER_JOINTS or link in panda.FINGER_JOINTS):
                    continue
                if other == body and abs(olink - link) <= 2:  # adjacent links (the Panda meshes graze at 6-8)
                    continue
                # touching, not penetrating (two arms pressed together are counted above, for the report)
                if cp[8] > -COLLISION_DEPTH_M:
                    continue
                if other in objects and link == panda.HAND_LINK:
                    continue
                out.append(Contact(a, link, self._names.get(other, str(other)), olink))
        self._collisions, self._collisions_at = out, self.step_count
        self._presses = [(*k, f) for k, f in presses.items()]
        return list(out)

    def arm_presses(self) -> list[tuple[str, int, str, int, float]]:
        """Two different arms pressed together with ``ARM_PRESS_N`` or more at under 1 mm of depth, which
        ``collisions`` does not count: (arm, link, other arm, its link, normal force N), each pair once,
        read with the same contact query (ground truth: see ``GroundTruth.arm_presses``)."""
        if self._collisions_at != self.step_count:
            self.collisions()
        return list(self._presses)

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(self)

    def close(self) -> None:
        """Unload the renderer plugin and disconnect (again: nothing)."""
        try:
            detach_renderer(self.client, self._plugin)
        finally:
            self._plugin = None
            panda.forget_client(self.client)
            if p.isConnected(self.client):
                p.disconnect(self.client)
