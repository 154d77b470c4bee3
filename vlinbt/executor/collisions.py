"""The run report's collision count: what the robots sense, and two arms pressed together."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vlinbt.executor.report import RunReport
    from vlinbt.ports import RobotIO
    from vlinbt.sim.ground_truth import GroundTruth

__all__ = ["count_collisions"]


def count_collisions(
    report: RunReport, telemetry, robots: RobotIO, truth: GroundTruth, seen: set[tuple]
) -> None:
    """Count each new collision of this tick once into ``report.collisions``, with a telemetry event:

    - each (arm, link, other) contact the robots sense (``RobotIO.collisions``: 1 mm deep or more), what
      the leaves react to;
    - each (arm, link, other arm, link) pair pressed together (``GroundTruth.arm_presses``: ~1e-5 m deep at
      a newton or more), which the depth rule misses and no leaf senses; also in ``report.arm_presses``.
    """
    for c in robots.collisions():
        key = (c.arm, c.link, c.other)
        if key not in seen:
            seen.add(key)
            report.collisions += 1
            telemetry.event("collision", f"{c.arm} link {c.link} touched {c.other}", "WARN")
    for arm, link, other, olink, force in truth.arm_presses():
        key = (arm, link, other, olink, "pressed")
        if key not in seen:
            seen.add(key)
            report.collisions += 1
            report.arm_presses += 1
            telemetry.event(
                "collision", f"{arm} link {link} pressed on {other} link {olink} ({force:.0f} N)", "WARN"
            )
