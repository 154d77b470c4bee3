"""Perception accuracy and speed over random placements, scored against simulator ground truth.

Each placement is a fresh World (from the dynamic_pick_place scenario's arms and cameras) with the mouse,
remote, mouse pad and box at random desk poses; every ``--drawer-every``-th placement hides the mouse in a
random drawer instead, alternately left closed (the mouse must not be reported) and opened by the bench
(the mouse must be found inside it). One perception update renders and processes every camera once (the
wrist cameras too: ``wrist_on_demand`` off, so the figures score the detector on every camera's frame).

"Visible" for recall means the overhead camera's segmentation buffer (read here, by the evaluator) shows
at least ``--visible-share`` of the object's footprint. A false positive is an object reported visible
that is not in view at all, or reported more than 5 cm from where it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import cv2
import numpy as np
import pybullet as p

from vlinbt.bench.run_speed import parse_size
from vlinbt.catalogue import builtin_catalogue
from vlinbt.furniture import office_cabinet
from vlinbt.geometry import top_down_quat, yaw_of_quat
from vlinbt.perception import Perception, PerceptionConfig
from vlinbt.perception.detection import SegmentationOracleDetector
from vlinbt.scenario import load_scenario
from vlinbt.sim import panda
from vlinbt.sim.renderer import RENDERERS
from vlinbt.sim.world import DRAWER_NAMES, CameraFaults, ObjectPlacement, World

__all__ = ["add_arguments", "run", "random_desk_objects", "open_drawer", "hover_arm", "bench_world_config"]

DESK_OBJECTS = {"mouse": "mouse", "remote": "remote", "mouse_pad": "mouse_pad", "box": "box"}
_FP_DISTANCE_M = 0.05


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--placements", type=int, default=100, help="random scenes to score (default 100)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--drawer-every", type=int, default=5, help="every n-th placement hides the mouse in a drawer"
    )
    parser.add_argument("--detector", default="colour", choices=["colour", "segmentation_oracle"])
    parser.add_argument(
        "--depth-noise", type=float, default=0.0, help="Gaussian depth noise (m) the cameras add"
    )
    parser.add_argument(
        "--arm-clutter", action="store_true", help="park both arms over random desk points (occlusion)"
    )
    parser.add_argument(
        "--visible-share", type=float, default=0.5, help="footprint share seen to count as visible"
    )
    parser.add_argument(
        "--renderer",
        default=None,
        choices=list(RENDERERS),
        help="the cameras' renderer (vlinbt.sim.renderer; default $VLINBT_RENDERER, else tiny)",
    )
    parser.add_argument(
        "--wrist-size",
        default=None,
        help="WIDTHxHEIGHT of the wrist cameras' frames (WorldConfig.wrist_camera_size; default the scenario's)",
    )


def bench_world_config(
    objects: list[ObjectPlacement],
    depth_noise_m: float = 0.0,
    renderer: str | None = None,
    wrist_size: tuple[int, int] | None = None,
):
    """The dynamic_pick_place office (arms, cameras, cabinet) holding ``objects``, with no disturbances."""
    sc = load_scenario("dynamic_pick_place", seed=0)
    return dataclasses.replace(
        sc.world,
        objects=objects,
        disturbances=[],
        camera_faults=CameraFaults(depth_noise_m=depth_noise_m),
        renderer=renderer,
        wrist_camera_size=wrist_size,
    )


def _clear_of_furniture(x: float, y: float, r: float, cabinet_xy) -> bool:
    # keep footprints off the drawer handles (the pull tabs' cross bars stick out in front of the cabinet)
    cx, cy = cabinet_xy
    cab = office_cabinet(cabinet_xy)
    return not (x + r > cx + cab.handle_offset[0] - 0.02 and abs(y - cy) < cab.width / 2 + r)


def random_desk_objects(
    rng: np.random.Generator, classes: dict[str, str], cabinet_xy=(0.62, 0.0)
) -> list[ObjectPlacement]:
    """Non-overlapping random desk poses in the overhead camera's view and the arms' reach."""
    for _ in range(200):
        out: list[ObjectPlacement] = []
        discs: list[tuple[float, float, float]] = []
        for name, cls in classes.items():
            size = builtin_catalogue()[cls].size
            r = 0.5 * float(np.hypot(size[0], size[1])) + 0.005
            for _ in range(100):
                x, y = rng.uniform(0.12, 0.56), rng.uniform(-0.42, 0.42)
                if _clear_of_furniture(x, y, r, cabinet_xy) and all(
                    np.hypot(x - a, y - b) > r + rb for a, b, rb in discs
                ):
                    discs.append((x, y, r))
                    out.append(
                        ObjectPlacement(name, cls, (float(x), float(y)), float(rng.uniform(-np.pi, np.pi)))
                    )
                    break
            else:
                break  # start the whole scene again
        if len(out) == len(classes):
            return out
    raise RuntimeError(f"could not place {list(classes)} without overlap")


def open_drawer(world: World, drawer: str, opening: float, riders: tuple[str, ...] = ()) -> None:
    """Evaluator/test helper: slide a drawer out to ``opening`` and carry the named bodies with it."""
    c, cab = world.client, world.drawer_body(drawer)
    j = world.drawer_links[drawer]
    before = world.drawer_frame(drawer)
    p.resetJointState(cab, j, opening, physicsClientId=c)
    shift = world.drawer_frame(drawer) - before
    for name in riders:
        pos, quat = p.getBasePositionAndOrientation(world.bodies[name], physicsClientId=c)
        p.resetBasePositionAndOrientation(
            world.bodies[name], np.add(pos, shift).tolist(), quat, physicsClientId=c
        )
    world.step(24)


def hover_arm(world: World, arm: str, xyz, yaw: float) -> None:
    """Evaluator/test helper: put an arm's fingertips at ``xyz`` pointing down (IK) and hold it there."""
    body = world.bodies[arm]
    q = p.calculateInverseKinematics(
        body, panda.EE_LINK, list(xyz), top_down_quat(yaw).tolist(), physicsClientId=world.client
    )
    panda.reset_arm(world.client, body, np.array(q[:7]))
    world.robots.set_joint_targets(arm, np.array(q[:7]))


def _visible_share(world: World, name: str, seg: np.ndarray, K: np.ndarray, cam_z: float) -> float:
    """Share of an object's footprint that the overhead camera's segmentation shows."""
    bid = world.bodies[name]
    pixels = int(((seg & ((1 << 24) - 1)) == bid).sum() if seg is not None else 0)
    pos, _ = world.ground_truth().pose(name)
    size = next(o.model.size for o in world.config.objects if o.name == name)
    top = pos[2] + size[2] / 2
    px_area = ((cam_z - top) / K[0, 0]) ** 2
    return min(1.0, pixels * px_area / (size[0] * size[1]))


def _score_placement(
    world: World, per: Perception, hidden: str | None, share_min: float, out: dict, index: int
) -> None:
    gt = world.ground_truth()
    opened = hidden is not None and gt.drawer_opening(hidden) > 0.1
    frame = world.cameras.render("overhead", with_segmentation=True)
    for name, cls in per.config.objects.items():
        est = per.estimate(name)
        seen = est is not None and est.visible
        share = _visible_share(world, name, frame.segmentation, frame.K, float(frame.cam_pos[2]))
        pos, quat = gt.pose(name)
        if seen:
            err = float(np.linalg.norm(est.position - pos))
            # a wrist camera may see what the overhead one cannot: only a wrong place, or a view into a
            # closed drawer, is a false positive
            if err > _FP_DISTANCE_M or (name == "mouse" and hidden is not None and not opened):
                out["false_positives"] += 1
                out["fp_log"].append(
                    {
                        "placement": index,
                        "name": name,
                        "camera": est.camera,
                        "share": round(share, 3),
                        "error_m": round(err, 4),
                    }
                )
                continue
        if share >= share_min:
            out["visible"] += 1
            if seen:
                out["detected"] += 1
                out["pos_err"].append(float(np.linalg.norm(est.position - pos)))
                sym = np.deg2rad(per.config.catalogue[cls].symmetry_deg)
                d = (est.yaw - yaw_of_quat(quat) + sym / 2) % sym - sym / 2
                out["yaw_err"].append(abs(float(np.rad2deg(d))))
                if hidden is None:
                    out["on_checked"] += 1
                    out["on_correct"] += int((est.on == "desk") and est.inside is None)
            else:
                out["missed"].append({"name": name, "share": round(share, 3)})
    for d in DRAWER_NAMES:
        est = per.drawer(d)
        truth = gt.drawer_opening(d)
        if est is None:
            out["drawer_unseen"] += 1
            continue
        out["drawer_err"].append(abs(est.opening - truth))
        out["drawer_state_errors"] += int(est.is_open != (truth >= per.config.open_threshold_m))
    if hidden is not None:
        seen = per.seen_in("mouse", hidden)
        out["inside_checked"] += 1
        out["inside_correct"] += int(seen is True if opened else seen is None)


def run(args: argparse.Namespace) -> dict:
    cv2.setNumThreads(1)  # the target is per frame on one core
    wrist_size = parse_size(getattr(args, "wrist_size", None))
    rng = np.random.default_rng(args.seed)
    out = {
        "visible": 0,
        "detected": 0,
        "false_positives": 0,
        "pos_err": [],
        "yaw_err": [],
        "missed": [],
        "fp_log": [],
        "drawer_err": [],
        "drawer_state_errors": 0,
        "drawer_unseen": 0,
        "on_checked": 0,
        "on_correct": 0,
        "inside_checked": 0,
        "inside_correct": 0,
    }
    process_ms, process_overhead_ms, render_ms = [], [], []
    t_start = time.perf_counter()
    n_drawer = 0
    renderer_used = None
    for i in range(args.placements):
        hidden = None
        classes = dict(DESK_OBJECTS)
        if args.drawer_every > 0 and i % args.drawer_every == args.drawer_every - 1:
            hidden = str(rng.choice(DRAWER_NAMES))
            del classes["mouse"]
        objects = random_desk_objects(rng, classes)
        if hidden is not None:
            yaw = float(np.pi / 2 + rng.uniform(-0.3, 0.3))
            xy = (0.075 + rng.uniform(-0.012, 0.012), rng.uniform(-0.012, 0.012))
            objects.append(ObjectPlacement("mouse", "mouse", xy, yaw, drawer=hidden))
        world = World(
            bench_world_config(objects, args.depth_noise, getattr(args, "renderer", None), wrist_size),
            seed=args.seed + i,
        )
        try:
            if hidden is not None and n_drawer % 2 == 1:
                open_drawer(world, hidden, 0.18, riders=("mouse",))
            if hidden is not None:
                n_drawer += 1
            if args.arm_clutter:
                for arm, side in (("left", 1.0), ("right", -1.0)):
                    xyz = (
                        rng.uniform(0.2, 0.55),
                        side * rng.uniform(0.0, 0.4),
                        rng.uniform(0.12, 0.35),
                    )  # fingertips above every object
                    hover_arm(world, arm, xyz, rng.uniform(-np.pi, np.pi))
                world.step(12)
            # every camera's frame is scored: a run's wrist cameras look on demand, the bench asks all
            config = PerceptionConfig(objects={o.name: o.cls for o in objects}, wrist_on_demand=False)
            detector = None
            if args.detector == "segmentation_oracle":
                detector = SegmentationOracleDetector(
                    config.catalogue, {n: world.bodies[n] for n in config.objects}, config.objects
                )
            renderer_used = world.renderer
            per = Perception(world.cameras, config, detector=detector)
            per.update(world.sim_time)
            for t in per.timings:
                process_ms.append(t.process_ms)
                render_ms.append(t.render_ms)
                if t.camera == "overhead":
                    process_overhead_ms.append(t.process_ms)
            _score_placement(world, per, hidden, args.visible_share, out, i)
        finally:
            world.close()

    def med(v):
        return float(np.median(v)) if v else None

    return {
        "placements": args.placements,
        "renderer": renderer_used,
        "wrist_size": None if wrist_size is None else list(wrist_size),
        "detector": args.detector,
        "depth_noise_m": args.depth_noise,
        "arm_clutter": args.arm_clutter,
        "median_pos_error_m": med(out["pos_err"]),
        "p90_pos_error_m": float(np.percentile(out["pos_err"], 90)) if out["pos_err"] else None,
        "median_yaw_error_deg": med(out["yaw_err"]),
        "p90_yaw_error_deg": float(np.percentile(out["yaw_err"], 90)) if out["yaw_err"] else None,
        "recall": out["detected"] / out["visible"] if out["visible"] else None,
        "visible_objects": out["visible"],
        "false_positives": out["false_positives"],
        "false_positive_log": out["fp_log"][:20],
        "missed": out["missed"][:20],
        "median_drawer_opening_error_m": med(out["drawer_err"]),
        "drawer_state_errors": out["drawer_state_errors"],
        "drawers_unseen": out["drawer_unseen"],
        "on_desk_accuracy": out["on_correct"] / out["on_checked"] if out["on_checked"] else None,
        "seen_in_accuracy": out["inside_correct"] / out["inside_checked"] if out["inside_checked"] else None,
        "median_process_ms": med(process_ms),
        "median_process_ms_overhead": med(process_overhead_ms),
        "median_process_ms_wrist": med([t for t in process_ms if t not in set(process_overhead_ms)]),
        "max_process_ms": float(np.max(process_ms)) if process_ms else None,
        "median_render_ms": med(render_ms),
        "frames": len(process_ms),
        "wall_s": round(time.perf_counter() - t_start, 1),
    }
