"""Reaction to a moved target: the guard path (re-target in the tree) against escalate-and-replan.

Runs dynamic_pick_place, where the remote is moved while an arm reaches for it and the box while the remote
is carried. For every retarget it measures, from the camera frame whose processing first reported the move to
the first policy action toward the new goal, the ticks and the wall milliseconds. The escalation path is timed
in the same run: describe the scene, interpret, check and plan with Fast Downward, compile the new subtree
(what a replan costs before the robot can act again), repeated to get a median.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from vlinbt.motion import DEFAULT_MOTION

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=3, help="runs of dynamic_pick_place (seeds 0..N-1)")
    parser.add_argument(
        "--motion", default=DEFAULT_MOTION, help=f"motion planner of the runs (default: {DEFAULT_MOTION})"
    )
    parser.add_argument("--replan-repeats", type=int, default=10)


def run(args: argparse.Namespace) -> dict:
    from vlinbt.executor import Executor, RunOptions, describe_scene
    from vlinbt.perception import Perception, PerceptionConfig
    from vlinbt.scenario import load_scenario
    from vlinbt.sim import World

    ticks, ms, per_run = [], [], []
    for seed in range(args.seeds):
        sc = load_scenario("dynamic_pick_place", seed=seed)
        rep = Executor(sc, RunOptions(seed=seed, motion=args.motion, telemetry=False)).run()
        done = [r for r in rep.retarget_log if "first_action_tick" in r and r.get("frame_tick") is not None]
        for r in done:
            ticks.append(r["first_action_tick"] - r["frame_tick"])
            ms.append((r["first_action_wall_s"] - r["frame_wall_s"]) * 1000.0)
        per_run.append(
            {"seed": seed, "success": rep.success, "retargets": rep.retargets, "replans": len(rep.replans)}
        )

    # the escalation path, timed on the same scenario's perceived scene
    sc = load_scenario("dynamic_pick_place", seed=0)
    ex = Executor(sc, RunOptions(telemetry=False))
    world = World(sc.world)
    perception = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
    while world.sim_time < 0.4:
        world.step(8)
        perception.update(world.sim_time)
    from vlinbt.telemetry import Telemetry

    ex.telemetry = Telemetry(enabled=False)
    replan = []
    for _ in range(args.replan_repeats):
        t = time.perf_counter()
        result = ex._plan(describe_scene(sc, perception, None, world.sim_time))
        ex._compile(result)
        replan.append((time.perf_counter() - t) * 1000.0)
    world.close()
    control_ms = 1000.0 / sc.rates["control_hz"]
    replan_ms = statistics.median(replan)
    return {
        "retargets_measured": len(ticks),
        "retarget_ticks": max(ticks) if ticks else None,
        "retarget_ticks_median": statistics.median(ticks) if ticks else None,
        "retarget_ms": round(statistics.median(ms), 3) if ms else None,
        "retarget_ms_max": round(max(ms), 3) if ms else None,
        "replan_ms": round(replan_ms, 1),
        # a replan blocks the tick it runs in; the robot acts again after ceil(replan / control period) ticks
        "replan_ticks": 1 + math.ceil(replan_ms / control_ms),
        "motion": args.motion,
        "runs": per_run,
        "target": "retarget in the same tick as the frame that shows the move (retarget_ticks == 0)",
    }
