"""Motion planners behind the ``vlinbt.ports.MotionPlanner`` port, and the registry ``--motion`` names.

``MOTION_PLANNERS`` maps a name to a factory ``(robots, checkpoint) -> MotionPlanner``: ``line`` (the
default, ``DEFAULT_MOTION``: the analytic prior, the straight joint line to the verified IK goal,
``LinePolicy``), ``rl`` (the prior plus the learned residual actor, ``vlinbt.policy.ReachPolicy``), ``coordinated`` (the prior
with the two arms' look-ahead, ``vlinbt.policy.coordination``), ``ik`` (closed-loop IK servo), ``waypoints`` (open-loop joint
interpolation, planned once per goal) and ``rrt`` (OMPL RRT-Connect, its planning time charged to the
robot). ``register_motion_planner`` adds one of your own (``docs/architecture.md``).
"""

from __future__ import annotations

from collections.abc import Callable

from vlinbt.errors import ConfigError
from vlinbt.motion.rrt import TimedRRT
from vlinbt.motion.servo import IkServo, Waypoints
from vlinbt.ports import MotionPlanner, RobotIO

__all__ = [
    "DEFAULT_MOTION",
    "MOTION_PLANNERS",
    "MotionPlannerFactory",
    "IkServo",
    "Waypoints",
    "TimedRRT",
    "check_motion_planner",
    "make_motion_planner",
    "register_motion_planner",
]

MotionPlannerFactory = Callable[[RobotIO, "str | None"], MotionPlanner]

DEFAULT_MOTION = "line"
"""The motion planner a run uses unless told otherwise: the analytic prior. The learned residual (``rl``)
did not beat it on the static or the dynamic WsReach split (issue 24, ``docs/experiments/rl_reach.md``), so
it is an option, not the default."""


def _learned(robots: RobotIO, checkpoint: str | None = None) -> MotionPlanner:
    from vlinbt.policy.inference import ReachPolicy  # torch loads only when the policy is asked for

    return ReachPolicy.load(checkpoint)


def _line(robots: RobotIO, checkpoint: str | None = None) -> MotionPlanner:
    from vlinbt.policy.line_policy import LinePolicy

    return LinePolicy()


def _coordinated(robots: RobotIO, checkpoint: str | None = None) -> MotionPlanner:
    from vlinbt.policy.line_policy import LinePolicy

    return LinePolicy(coordinate=True)


MOTION_PLANNERS: dict[str, MotionPlannerFactory] = {
    "rl": _learned,
    "line": _line,
    "coordinated": _coordinated,
    "ik": lambda robots, checkpoint=None: IkServo(robots),
    "waypoints": lambda robots, checkpoint=None: Waypoints(robots),
    "rrt": lambda robots, checkpoint=None: TimedRRT(len(robots.names)),
}


def register_motion_planner(name: str, factory: MotionPlannerFactory) -> None:
    """Make ``factory`` available as ``--motion NAME``; a name already taken is a ConfigError."""
    if name in MOTION_PLANNERS:
        raise ConfigError(f"motion planner {name!r} is already registered")
    MOTION_PLANNERS[name] = factory


def check_motion_planner(name: str) -> None:
    """ConfigError naming the known planners when ``name`` is not one of them."""
    if name not in MOTION_PLANNERS:
        raise ConfigError(f"--motion: unknown planner {name!r} (known: {', '.join(MOTION_PLANNERS)})")


def make_motion_planner(name: str, robots: RobotIO, checkpoint: str | None = None) -> MotionPlanner:
    """The planner ``name`` for these arms."""
    check_motion_planner(name)
    return MOTION_PLANNERS[name](robots, checkpoint)
