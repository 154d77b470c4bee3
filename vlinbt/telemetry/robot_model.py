"""A PyBullet robot as Rerun draws it: the URDF's meshes once, then one transform per moved joint per sample.

Rerun 0.41's URDF importer attaches every mesh to a named transform frame (one per URDF link) and
describes the kinematic chain as ``parent_frame -> child_frame`` transforms. We load the model with
``rerun.urdf.UrdfTree`` so that

- frames get a per-arm prefix (``left/panda_link3``): two Pandas do not share frame names;
- the static joint transforms are left out: the sampled transforms computed here from the joint values
  and the URDF's joints are then the only definition of each frame, so the arm moves (no static/temporal
  ambiguity);
- entity paths are re-rooted under ``world/robots/<arm>`` ourselves, because ``UrdfTree`` escapes a
  multi-segment ``entity_path_prefix`` into one segment.

pybullet_data's ``panda.urdf`` names meshes ``package://meshes/...``, which Rerun cannot resolve without
a ROS package path; we write a copy of the URDF with absolute mesh paths into a cache folder.
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data
import rerun as rr
import rerun.urdf as rru

from vlinbt.errors import ConfigError
from vlinbt.geometry import floats, quat_multiply

__all__ = ["RobotModel", "resolved_urdf"]

_CACHE = Path(tempfile.gettempdir()) / "vlinbt-telemetry-urdf"


def resolved_urdf(urdf_path: Path) -> Path:
    """A copy of ``urdf_path`` whose ``package://`` mesh URIs point at files beside the URDF.

    The copy lives in a temp-folder cache keyed by the source path and content, so repeated runs reuse it.
    """
    text = urdf_path.read_text()
    if "package://" not in text:
        return urdf_path
    # "package://meshes/x.obj" in pybullet_data means "<urdf folder>/meshes/x.obj".
    fixed = text.replace("package://", f"{urdf_path.parent.as_posix()}/")
    key = hashlib.sha1((str(urdf_path) + text).encode()).hexdigest()[:16]
    _CACHE.mkdir(parents=True, exist_ok=True)
    out = _CACHE / f"{urdf_path.stem}-{key}.urdf"
    if not out.exists() or out.read_text() != fixed:
        tmp = out.with_suffix(f".{id(out)}.tmp")
        tmp.write_text(fixed)
        tmp.replace(out)  # atomic: parallel test workers may race here
    return out


@dataclass
class RobotModel:
    """One PyBullet body drawn in Rerun: its frames, its joints' URDF kinematics, its pending samples.

    Row 0 is the base (``tf#/world`` -> ``<arm>/<root link>``), row ``j + 1`` PyBullet joint ``j``
    (``<arm>/<parent link>`` -> ``<arm>/<child link>``). A sample keeps only the joint values; the
    transforms are computed at ``flush`` from the URDF joints (origin, then the joint's motion about or
    along its axis), all samples at once in numpy, so sampling costs a few microseconds a tick, and a
    block of samples (``sample_block``) one append.
    """

    arm: str
    client: int
    body: int
    entity: str
    frames: list[str]
    parent_frames: list[str]
    moving_rows: np.ndarray  # rows of the non-fixed joints, joint-index order
    prismatic: np.ndarray  # per row: True for a prismatic joint
    origin_t: np.ndarray  # (rows, 3) joint origin translation in the parent link frame
    origin_q: np.ndarray  # (rows, 4) joint origin rotation (xyzw)
    origin_r: np.ndarray  # (rows, 3, 3) the same rotation as a matrix
    axes: np.ndarray  # (rows, 3) joint axis in the joint frame
    base_from_com: tuple[tuple[float, ...], tuple[float, ...]]
    last_values: np.ndarray | None = None  # each joint's last sent value
    last_base: tuple[float, ...] | None = None
    sent_fixed: bool = False
    last_sample: tuple | None = None  # (joints, base) of the last sample queued
    # queued blocks of samples: (ticks, sim times or None, joint values (S, moving), bases (S, 7)), each
    # as given (a one-sample block holds sequences of one)
    pending: list[tuple] = field(default_factory=list)

    @classmethod
    def load(
        cls,
        rec: rr.RecordingStream,
        arm: str,
        client: int,
        body: int,
        world_entity: str,
        urdf: Path | None = None,
    ) -> RobotModel:
        """Log the body's URDF meshes (static) under ``<world_entity>/robots/<arm>``; return the model.

        ``urdf`` is the file the body was loaded from; PyBullet does not keep it, so the default is a
        Panda (the only robot vlinbt loads): vlinbt's own (``vlinbt.sim.panda.RENDER_URDF``, collision
        meshes as visuals, 0.4 MB in a recording) when the body's meshes are that file's, else
        pybullet_data's (its visual meshes, 4.6 MB); any other body needs it given.
        """
        info = p.getBodyInfo(body, physicsClientId=client)
        root_link = info[0].decode()
        urdf = urdf if urdf is not None else _default_urdf(info[1].decode(), client, body)
        entity = f"{world_entity}/robots/{arm}"
        prefix = f"{arm}/"
        tree = rru.UrdfTree.from_file_path(resolved_urdf(urdf), None, frame_prefix=prefix)
        for chunk in tree.stream(include_joint_transforms=False).to_chunks():
            path = chunk.entity_path
            if path.startswith("/__") or "/collision_geometries" in path:
                continue  # recording properties are ours to send; collision meshes double the file
            rec.send_chunks(chunk.with_entity_path(entity + path))
        urdf_joints = {j.name: j for j in tree.joints()}
        n = p.getNumJoints(body, physicsClientId=client)
        rows = n + 1
        frames, parent_frames = [prefix + root_link], ["tf#/" + world_entity.strip("/")]
        origin_t, origin_q = np.zeros((rows, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (rows, 1))
        axes, prismatic, moving = np.zeros((rows, 3)), np.zeros(rows, dtype=bool), []
        for j in range(n):
            ji = p.getJointInfo(body, j, physicsClientId=client)
            name = ji[1].decode()
            uj = urdf_joints.get(name)
            if uj is None:
                raise ConfigError(f"telemetry.robot: joint {name!r} of {arm}'s body is not in {urdf}")
            frames.append(prefix + uj.child_link)
            parent_frames.append(prefix + uj.parent_link)
            origin_t[j + 1] = uj.origin_xyz
            origin_q[j + 1] = p.getQuaternionFromEuler(uj.origin_rpy)
            axes[j + 1] = uj.axis
            if ji[2] != p.JOINT_FIXED:
                if ji[2] not in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                    raise ConfigError(
                        f"telemetry.robot: joint {name!r} of {arm} is neither revolute nor prismatic"
                    )
                moving.append(j + 1)
                prismatic[j + 1] = ji[2] == p.JOINT_PRISMATIC
        origin_r = np.array([np.reshape(p.getMatrixFromQuaternion(q), (3, 3)) for q in origin_q])
        dyn = p.getDynamicsInfo(body, -1, physicsClientId=client)
        # PyBullet reports the base's centre of mass; the URDF root frame is that times inv(inertial).
        base_from_com = p.invertTransform(dyn[3], dyn[4])
        return cls(
            arm,
            client,
            body,
            entity,
            frames,
            parent_frames,
            np.asarray(moving, dtype=np.int64),
            prismatic,
            origin_t,
            origin_q,
            origin_r,
            axes,
            base_from_com,
        )

    @property
    def moving_joints(self) -> list[int]:
        """PyBullet indices of the joints ``sample`` takes values for, in order."""
        return [int(r) - 1 for r in self.moving_rows]

    def sample(self, tick: int, sim_time: float | None, joints=None, base=None) -> None:
        """Queue the robot's pose now: ``joints`` (the moving joints' values, ``moving_joints`` order)
        and ``base`` (PyBullet's base (pos, quat)); each read from PyBullet when not given.

        A sample exactly like the one before adds nothing and is dropped at once (an arm at rest); what
        is given is kept as it is until ``flush`` (arrays are not copied, so they must not change in
        place; the executor's arm states are read-only).
        """
        if joints is None:
            js = p.getJointStates(self.body, self.moving_joints, physicsClientId=self.client)
            joints = [s[0] for s in js]
        elif len(joints) != len(self.moving_rows):
            raise ValueError(
                f"telemetry.robot({self.arm!r}): {len(joints)} joint values for "
                f"{len(self.moving_rows)} moving joints"
            )
        if base is None:
            base = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        base = (*floats(base[0]), *floats(base[1]))
        if self.last_sample is not None and _equal(self.last_sample, (joints, base)):
            return  # the arm stands exactly as in the last sample: it would add no row
        self.last_sample = (joints, base)
        self.pending.append(((tick,), None if sim_time is None else (sim_time,), (joints,), (base,)))

    def sample_block(
        self, ticks: np.ndarray, sim_times: np.ndarray | None, joints: np.ndarray, bases: np.ndarray
    ) -> None:
        """Queue S samples at once: ``joints`` (S, moving joints) in ``moving_joints`` order, ``bases``
        (S, 7) as position and quaternion xyzw; the arrays are kept as given."""
        if joints.shape[1:] != (len(self.moving_rows),) or bases.shape[1:] != (7,):
            raise ValueError(
                f"telemetry.robot({self.arm!r}): samples of {joints.shape[1:]} joint values and "
                f"{bases.shape[1:]} base values for {len(self.moving_rows)} moving joints and 7"
            )
        if len(ticks):
            self.pending.append((ticks, sim_times, joints, bases))
            self.last_sample = None  # the single-sample repeat check compares against what it queued

    def _base_transform(self, base: tuple[float, ...]) -> tuple[tuple, tuple]:
        return p.multiplyTransforms(base[:3], base[3:], *self.base_from_com)

    def flush(self, rec: rr.RecordingStream) -> None:
        """Send all queued samples in one ``send_columns`` call: per sample, a row for each joint that
        moved since the sample before (the fixed joints once, the base when it moved)."""
        pending, self.pending = self.pending, []
        if not pending:
            return
        n = len(self.moving_rows)
        # (S, moving) and (S, 7), all blocks in order
        values = np.concatenate([np.asarray(b[2], dtype=float).reshape(-1, n) for b in pending])
        # against the last *sent* value of each joint, so a slow drift is sent once it adds up
        sent = self.last_values if self.last_values is not None else np.full(values.shape[1], np.inf)
        step = np.abs(values - np.vstack([sent, values[:-1]]))
        if not ((step > 0) & (step < 1e-7)).any():
            # every step is either none or a sent one: the last sent value is the previous sample's
            changed = step >= 1e-7
            sent = np.where(changed.any(axis=0), values[-1], sent)
        else:
            changed = np.zeros(values.shape, dtype=bool)
            for k, row in enumerate(values):
                changed[k] = np.abs(row - sent) >= 1e-7
                sent = np.where(changed[k], row, sent)
        bases = np.concatenate([np.asarray(b[3], dtype=float).reshape(-1, 7) for b in pending])
        last = np.full(7, np.nan) if self.last_base is None else np.asarray(self.last_base)
        # exact: a base is placed, not simulated
        moved = (bases != np.vstack([last, bases[:-1]])).any(axis=1)
        self.last_values = sent
        if self.sent_fixed and not changed.any() and not moved.any():
            return  # the arm stood still: nothing to send
        sample_idx, col = np.nonzero(changed)
        rows = self.moving_rows[col]
        vals = values[sample_idx, col]
        trans = self.origin_t[rows].copy()
        quat = self.origin_q[rows].copy()
        rev = ~self.prismatic[rows]
        half = 0.5 * vals[rev]
        motion = np.concatenate([self.axes[rows][rev] * np.sin(half)[:, None], np.cos(half)[:, None]], axis=1)
        quat[rev] = quat_multiply(self.origin_q[rows][rev], motion)  # row by row
        pri = self.prismatic[rows]
        trans[pri] += np.einsum(
            "nij,nj->ni", self.origin_r[rows][pri], self.axes[rows][pri] * vals[pri, None]
        )
        extra_idx, extra_rows, extra_t, extra_q = [], [], [], []
        if not self.sent_fixed:
            fixed = [r for r in range(len(self.frames)) if r and r not in set(self.moving_rows.tolist())]
            extra_idx += [0] * len(fixed)
            extra_rows += fixed
            extra_t += [self.origin_t[r] for r in fixed]
            extra_q += [self.origin_q[r] for r in fixed]
            self.sent_fixed = True
        for s in np.flatnonzero(moved).tolist():
            base = tuple(bases[s].tolist())
            bt = self._base_transform(base)
            extra_idx.append(s)
            extra_rows.append(0)
            extra_t.append(bt[0])
            extra_q.append(bt[1])
        self.last_base = tuple(bases[-1].tolist())
        if extra_rows:
            sample_idx = np.concatenate([sample_idx, np.asarray(extra_idx, dtype=np.int64)])
            rows = np.concatenate([rows, np.asarray(extra_rows, dtype=np.int64)])
            trans = np.vstack([trans, np.asarray(extra_t, float).reshape(-1, 3)])
            quat = np.vstack([quat, np.asarray(extra_q, float).reshape(-1, 4)])
        order = np.argsort(sample_idx, kind="stable")
        sample_idx, rows, trans, quat = sample_idx[order], rows[order], trans[order], quat[order]
        if not len(rows):
            return
        ticks = np.concatenate([np.asarray(b[0], dtype=np.int64) for b in pending])[sample_idx]
        indexes = [rr.TimeColumn("tick", sequence=ticks)]
        if all(b[1] is not None for b in pending):
            sims = np.concatenate([np.asarray(b[1], dtype=float) for b in pending])
            indexes.append(rr.TimeColumn("sim_time", duration=sims[sample_idx]))
        columns = rr.Transform3D.columns(
            translation=trans,
            quaternion=quat,
            parent_frame=[self.parent_frames[i] for i in rows],
            child_frame=[self.frames[i] for i in rows],
        )
        rec.send_columns(f"{self.entity}/joints", indexes=indexes, columns=columns)


def _equal(a: tuple, b: tuple) -> bool:
    """``a == b`` as one C-level compare; False (only "maybe not") where it would compare arrays."""
    try:
        return bool(a == b)
    except ValueError:
        return False


def _default_urdf(robot_name: str, client: int, body: int) -> Path:
    """The Panda URDF a body whose URDF robot name is ``panda`` was loaded from: vlinbt's render Panda
    when the body's visual meshes lie beside it, else pybullet_data's."""
    if robot_name != "panda":
        raise ConfigError(
            f"telemetry.robot: body is robot {robot_name!r}; pass urdf=PATH (only the Panda is known by default)"
        )
    from vlinbt.sim.panda import RENDER_URDF, urdf_of

    loaded = urdf_of(client, body)
    if loaded is not None:
        return loaded
    own = RENDER_URDF.parent.resolve()
    meshes = [
        Path(v[4].decode(errors="replace"))
        for v in p.getVisualShapeData(body, physicsClientId=client)
        if v[4]
    ]
    if meshes and all(m.resolve().is_relative_to(own) for m in meshes):
        return RENDER_URDF
    return Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
