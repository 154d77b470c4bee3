"""Faults in the world, applied to a loaded Scenario before it runs.

Each ``FaultCase`` names a base scenario (``vlinbt/scenarios/<name>.yaml``), which seeds it applies to, and a
function that returns a changed copy of the scenario: scripted disturbances (``Disturbance``), camera
faults (``CameraFaults``) or stuck drawers. The scenario file itself is never changed, so a fault is a
pure function of (scenario, seed) and the benchmark ``python -m vlinbt.bench faults`` and the tests
build exactly the same worlds.

``expect`` says what a good ending is: ``"recover"`` (the run succeeds, through guards or replanning)
or ``"fail-clearly"`` (the task cannot be done; the run must fail within its limits with a reason).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from vlinbt.errors import ConfigError
from vlinbt.scenario import Scenario, load_scenario
from vlinbt.sim.world import DRAWER_NAMES, CameraFaults, Disturbance

__all__ = [
    "FaultCase",
    "FAULTS",
    "fault_seeds",
    "apply_fault",
    "load_faulted",
    "LAST_SEARCHED_DRAWER",
    "GRASP_NUDGE_M",
    "AT_GRASP_M",
    "NEAR_GRASP_M",
    "KNOCK_M",
]

# The rule interpreter's plans search the drawers left to right, so the right drawer is searched last.
LAST_SEARCHED_DRAWER = DRAWER_NAMES[-1]
GRASP_NUDGE_M = 0.08  # clears an 8 cm finger opening: the open fingers then close on nothing
# Fires whenever the reach to the grasp can have succeeded: its tolerance is 8 mm and the fingertip target
# sits about 2 mm above the item's centre (measured with ik: 6 mm as the fingers start to close).
AT_GRASP_M = 0.0105
NEAR_GRASP_M = 0.04  # the fingertips are around the item, the final approach still running
KNOCK_M = 0.12  # a carried item is knocked this far sideways and drops to the desk
CAMERA_DROPOUT_S = 1.0
DEPTH_NOISE_M = 0.005


@dataclass(frozen=True)
class FaultCase:
    """One kind of fault: where it happens, to which seeds, and what a good ending is.

    name:        key in ``FAULTS`` and in the benchmark's JSON.
    scenario:    base scenario name.
    description: what happens, in words (for the report table).
    expect:      "recover" or "fail-clearly".
    change:      (scenario) -> changed copy; the input is left untouched.
    accepts:     (scenario) -> whether this seed's scenario fits the case (e.g. the mouse in the last
                 drawer); None accepts every seed.
    """

    name: str
    scenario: str
    description: str
    expect: str
    change: Callable[[Scenario], Scenario]
    accepts: Callable[[Scenario], bool] | None = field(default=None)


def _copy(sc: Scenario) -> Scenario:
    # Disturbances carry their own firing state, so a faulted scenario must not share them.
    return replace(sc, world=copy.deepcopy(sc.world))


def _placement(sc: Scenario, name: str):
    try:
        return next(o for o in sc.world.objects if o.name == name)
    except StopIteration:
        raise ConfigError(f"{sc.path}: fault needs object {name!r}, which the scenario lacks") from None


def _as_is(sc: Scenario) -> Scenario:
    return _copy(sc)


def _nudge(near_m: float) -> Callable[[Scenario], Scenario]:
    """Only this: when an end effector comes within ``near_m`` of the item's centre it slides sideways,
    across the fingers' closing direction and away from the desk's centre line (and the box there)."""

    def change(sc: Scenario) -> Scenario:
        out = _copy(sc)
        item = sc.success[1]
        place = _placement(sc, item)
        side = -1.0 if place.xy[1] < 0 else 1.0
        # the fingers close across the item's long axis, so a move along (-sin, cos) takes it out of them
        dx, dy = -math.sin(place.yaw) * GRASP_NUDGE_M, math.cos(place.yaw) * GRASP_NUDGE_M
        if dy * side < 0:
            dx, dy = -dx, -dy
        out.world.disturbances = [Disturbance(item, when_near=near_m, move_by=(dx, dy, 0.0))]
        return out

    return change


def _knock_from_gripper(sc: Scenario) -> Scenario:
    """Only this: shortly after the item is lifted it is knocked out of the hand and drops to the desk,
    away from the container; the fingers close on nothing, which the carrying reach detects."""
    out = _copy(sc)
    item = sc.success[1]
    y = _placement(sc, item).xy[1]
    side = -1.0 if y < 0 else 1.0  # outwards, away from the box in the middle of the desk
    out.world.disturbances = [
        Disturbance(item, when_held=True, delay_s=0.3, move_by=(0.0, side * KNOCK_M, 0.0))
    ]
    return out


def _stuck(which: Callable[[Scenario], str]) -> Callable[[Scenario], Scenario]:
    def change(sc: Scenario) -> Scenario:
        out = _copy(sc)
        out.world.stuck_drawers = (which(sc),)
        return out

    return change


def _first_empty_drawer(sc: Scenario) -> str:
    return next(d for d in DRAWER_NAMES if d != sc.hidden_in)


def _camera_dropout(sc: Scenario) -> Scenario:
    """Every camera gives blank frames for one second, starting when the seed says (1.5, 2.5 or 3.5 s:
    during the first reach, the grasp or the carry of the pick-and-place)."""
    out = _copy(sc)
    start = 1.5 + (sc.seed % 3)
    out.world.camera_faults = CameraFaults(
        dropouts=[(start, start + CAMERA_DROPOUT_S)], depth_noise_m=sc.world.camera_faults.depth_noise_m
    )
    return out


def _depth_noise(sc: Scenario) -> Scenario:
    out = _copy(sc)
    out.world.camera_faults = CameraFaults(
        dropouts=list(sc.world.camera_faults.dropouts), depth_noise_m=DEPTH_NOISE_M
    )
    return out


FAULTS: dict[str, FaultCase] = {
    c.name: c
    for c in (
        FaultCase(
            "target_moved",
            "dynamic_pick_place",
            "remote slid aside during the reach, box moved during the carry (retarget, no replan)",
            "recover",
            _as_is,
        ),
        FaultCase(
            "item_moved_near_grasp",
            "dynamic_pick_place",
            f"remote slides {GRASP_NUDGE_M * 100:.0f} cm when the hand is {NEAR_GRASP_M * 100:.0f} cm from it "
            "(the approach is still running: retarget)",
            "recover",
            _nudge(NEAR_GRASP_M),
        ),
        FaultCase(
            "item_moved_at_grasp",
            "dynamic_pick_place",
            f"remote slides {GRASP_NUDGE_M * 100:.0f} cm out of the fingers as they close "
            "(grasp fails -> replan)",
            "recover",
            _nudge(AT_GRASP_M),
        ),
        FaultCase(
            "item_knocked_from_gripper",
            "dynamic_pick_place",
            f"carried remote knocked {KNOCK_M * 100:.0f} cm sideways onto the desk (slip -> replan)",
            "recover",
            _knock_from_gripper,
        ),
        FaultCase(
            "stuck_drawer",
            "find_mouse",
            "an empty drawer will not open (the mouse is in another)",
            "recover",
            _stuck(_first_empty_drawer),
            accepts=lambda sc: sc.hidden_in != DRAWER_NAMES[0],  # the stuck one is searched first
        ),
        FaultCase(
            "stuck_drawer_with_item",
            "find_mouse",
            "the drawer holding the mouse will not open (the task cannot be done)",
            "fail-clearly",
            _stuck(lambda sc: sc.hidden_in),
        ),
        FaultCase(
            "camera_dropout",
            "dynamic_pick_place",
            f"all cameras blank for {CAMERA_DROPOUT_S:g} s mid-task, with the scenario's moving targets",
            "recover",
            _camera_dropout,
        ),
        FaultCase(
            "depth_noise",
            "dynamic_pick_place",
            f"Gaussian depth noise, sigma {DEPTH_NOISE_M * 1000:.0f} mm, on every camera",
            "recover",
            _depth_noise,
        ),
        FaultCase(
            "hidden_in_last_drawer",
            "find_mouse",
            f"the mouse is in {LAST_SEARCHED_DRAWER}, the last drawer searched",
            "recover",
            _as_is,
            accepts=lambda sc: sc.hidden_in == LAST_SEARCHED_DRAWER,
        ),
    )
}


def _case(name: str) -> FaultCase:
    try:
        return FAULTS[name]
    except KeyError:
        raise ConfigError(f"unknown fault {name!r} (known: {', '.join(FAULTS)})") from None


def fault_seeds(name: str, runs: int, start: int = 0, max_tries: int = 200) -> list[int]:
    """The first ``runs`` seeds from ``start`` whose scenario fits the fault case."""
    case = _case(name)
    if case.accepts is None:
        return list(range(start, start + runs))
    seeds: list[int] = []
    s = start
    while len(seeds) < runs and s < start + max_tries:
        if case.accepts(load_scenario(case.scenario, seed=s)):
            seeds.append(s)
        s += 1
    if len(seeds) < runs:
        raise ConfigError(f"fault {name!r}: only {len(seeds)} fitting seeds in {start}..{s - 1}")
    return seeds


def apply_fault(name: str, sc: Scenario) -> Scenario:
    """A changed copy of ``sc`` with fault ``name`` in it (``sc`` is left as it was)."""
    case = _case(name)
    if sc.name != case.scenario:
        raise ConfigError(f"fault {name!r} applies to scenario {case.scenario!r}, not {sc.name!r}")
    if case.accepts is not None and not case.accepts(sc):
        raise ConfigError(f"fault {name!r} does not fit {sc.name} seed {sc.seed} (see fault_seeds)")
    return case.change(sc)


def load_faulted(name: str, seed: int) -> Scenario:
    """The fault case's scenario for ``seed``, with the fault applied."""
    return apply_fault(name, load_scenario(_case(name).scenario, seed=seed))
