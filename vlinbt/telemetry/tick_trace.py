"""``TickTrace``: what a control loop hands telemetry each tick, kept raw and turned into series at flush.

A control tick already has what its telemetry shows: when it began and ended, the arm states the leaves
read (read-only arrays, new each physics step, so they are kept, not copied), each running Reach's goal
(a tuple the Reach replaces when it retargets) and the run's counters. The trace keeps them as they are
(three C-array appends a tick; a tuple and two references a sample, every few ticks) and derives every
series when the telemetry sends its batch, with numpy over all queued rows at once:

- ``tick_ms`` from each tick's start and end;
- ``retargets``, ``replans``, ``distance_to_goal/<arm>`` (end effector to the goal of the arm's running
  Reach) and ``policy_latency_ms`` (the mean of the policy calls since the sample before) per sample;
- each arm's end-effector trajectory per sample, and its joint transforms per sample taken with
  ``robots=True``.

What is derived is what the executor used to log call by call. Samples that repeat an arm state or a
goal object (no physics step, no retarget between them) are converted once. The policy's mean call time
is the exception: it is averaged when sampled, while the list's floats are in the cache (reading them
back at flush cost more than the averaging does).
"""

from __future__ import annotations

import math
import time
from array import array
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from vlinbt.telemetry.recorder import Telemetry

__all__ = ["TickTrace"]

_perf_counter = time.perf_counter


class TickTrace:
    """One control loop's per-tick hand-over to a ``Telemetry`` (made by ``Telemetry.tick_trace``).

    ``arms`` are the arm names in the order ``sample`` gives their states; ``client`` and ``bodies``
    (arm -> PyBullet body) draw the robots, whose meshes are logged when the trace is made. An arm state
    has ``ee_pos``, ``q`` (arm joints), ``finger_q`` (finger joints: with ``q`` the body's moving joints
    in joint-index order), ``base_pos`` and ``base_quat`` (xyzw). ``policy_ms`` is the run's list of
    policy call times (ms), which the run only appends to.
    """

    def __init__(
        self,
        telemetry: Telemetry,
        arms: Sequence[str],
        client: int,
        bodies: Mapping[str, int],
        policy_ms: list[float] | None = None,
    ) -> None:
        self.telemetry = telemetry
        self.arms = tuple(arms)
        self.policy_ms: list[float] = [] if policy_ms is None else policy_ms
        self._column = {a: i for i, a in enumerate(self.arms)}
        # per tick, in flat C arrays (read at flush without a Python object a row)
        self._tick_no, self._tick_sim, self._tick_s = array("q"), array("d"), array("d")
        # per sample: (tick, sim time, retargets, replans, policy latency or NaN, robots drawn), the arm
        # states and the running Reaches' goals
        self._rows: list[tuple[int, float, int, int, float, bool]] = []
        self._states: list[Sequence[Any]] = []
        self._goals: list[Sequence[tuple[str, tuple | None]]] = []
        self._last_state: list[Any] = [None] * len(self.arms)  # each arm's last state sampled, and
        self._last_drawn: list[Any] = [None] * len(self.arms)  # drawn
        self._policy_seen = 0  # calls already averaged into a sample
        for arm in self.arms:
            telemetry.robot(arm, client, bodies[arm])

    def tick(self, tick: int, sim_time: float, t_start: float) -> None:
        """The end of a control tick that began at ``t_start`` (``time.perf_counter()``)."""
        self._tick_no.append(tick)
        self._tick_sim.append(sim_time)
        self._tick_s.append(_perf_counter() - t_start)

    def sample(
        self,
        tick: int,
        sim_time: float,
        states: Sequence[Any],
        goals: Sequence[tuple[str, tuple | None]],
        retargets: int,
        replans: int,
        robots: bool,
    ) -> None:
        """The tick's arm states (``arms`` order), ``(arm, goal pose or None)`` of each running Reach,
        the counters, and whether the robots are drawn at this sample. Nothing given may change in place
        afterwards."""
        # the policy's mean time since the sample before, now: its list's floats are in the cache now,
        # not when the batch is sent
        calls, seen = self.policy_ms, self._policy_seen
        latency = math.nan
        if len(calls) > seen:
            latency = sum(calls[seen:]) / (len(calls) - seen)
            self._policy_seen = len(calls)
        self._rows.append((tick, sim_time, retargets, replans, latency, robots))
        self._states.append(states)
        self._goals.append(goals)

    def flush(self) -> None:
        """Derive the series of every queued row and hand them to the telemetry (which sends them)."""
        tel = self.telemetry
        if self._tick_no:
            ticks = np.frombuffer(self._tick_no, dtype=np.int64)
            sims = np.frombuffer(self._tick_sim, dtype=float)
            ms = np.frombuffer(self._tick_s, dtype=float) * 1000.0
            self._tick_no, self._tick_sim, self._tick_s = array("q"), array("d"), array("d")
            tel._add_scalar_columns(ticks, sims, {"tick_ms": ms})
        if self._rows:
            rows = np.array(self._rows, dtype=float)
            states, goals = self._states, self._goals
            self._rows, self._states, self._goals = [], [], []
            ticks, sims = rows[:, 0].astype(np.int64), rows[:, 1]
            every: dict[str, np.ndarray] = {}
            # a series with values at only some samples goes in a batch of its own rows
            for name, (values, at) in self._flush_samples(rows, states, goals).items():
                if at is None or len(at) == len(rows):
                    every[name] = values
                else:
                    tel._add_scalar_columns(ticks[at], sims[at], {name: values})
            tel._add_scalar_columns(ticks, sims, every)

    def _flush_samples(
        self, rows: np.ndarray, states: list[Sequence[Any]], goals: list[Sequence]
    ) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Queue the samples' trajectory points and robot poses; return their scalar series, each as
        (values, the samples they are at or None for all)."""
        tel = self.telemetry
        ticks, sims = rows[:, 0].astype(np.int64), rows[:, 1]
        series: dict[str, tuple[np.ndarray, np.ndarray | None]] = {
            "retargets": (rows[:, 2], None),
            "replans": (rows[:, 3], None),
        }
        by_arm = [self._distinct(i, [s[i] for s in states]) for i in range(len(self.arms))]
        for arm, (at, goal_pos) in self._goal_rows(goals).items():
            before, distinct, owner = by_arm[self._column[arm]]
            known = distinct if before is None else [before, *distinct]  # no -1 owner without one before
            ee = np.array([st.ee_pos for st in known], dtype=float).reshape(-1, 3)
            ee = ee[owner[at] + (before is not None)]
            d = np.linalg.norm(ee - _stack(goal_pos), axis=1)
            series[f"distance_to_goal/{arm}"] = (d, np.asarray(at, dtype=np.int64))
        at = np.flatnonzero(~np.isnan(rows[:, 4]))
        if len(at):
            series["policy_latency_ms"] = (rows[at, 4], at)

        for arm, (_, distinct, _) in zip(self.arms, by_arm):
            if distinct:  # else every sample repeats the state the last flush ended with
                points = np.array([st.ee_pos for st in distinct], dtype=float).reshape(-1, 3)
                tel._add_trajectory_points(arm, points)
        drawn = np.flatnonzero(rows[:, 5] != 0).tolist()
        for i, arm in enumerate(self.arms):
            keep, last = [], self._last_drawn[i]
            for k in drawn:  # a drawn state like the one drawn before adds no row
                if states[k][i] is not last:
                    last = states[k][i]
                    keep.append(k)
            self._last_drawn[i] = last
            if keep:
                self._draw(arm, [states[k][i] for k in keep], ticks[keep], sims[keep])
        return series

    def _draw(self, arm: str, states: list[Any], ticks: np.ndarray, sims: np.ndarray) -> None:
        joints = np.concatenate(
            [
                np.array([st.q for st in states], dtype=float),
                np.array([st.finger_q for st in states], dtype=float),
            ],
            axis=1,
        )
        bases = np.concatenate(
            [
                np.array([st.base_pos for st in states], dtype=float),
                np.array([st.base_quat for st in states], dtype=float),
            ],
            axis=1,
        )
        self.telemetry._robots[arm].sample_block(ticks, sims, joints, bases)

    def _distinct(self, i: int, states: list[Any]) -> tuple[Any, list[Any], np.ndarray]:
        """Arm ``i``'s states without repeats: a sample with the state object of the one before (no
        physics step between them) holds the same values. Returns the last flush's last state, the new
        distinct states, and per sample the index of its state among them (-1: that last state)."""
        prev = self._last_state[i]
        new = [st is not before for st, before in zip(states, [prev, *states[:-1]])]
        self._last_state[i] = states[-1]
        owner = np.cumsum(new) - 1
        return prev, [st for st, is_new in zip(states, new) if is_new], owner

    @staticmethod
    def _goal_rows(goals: list[Sequence]) -> dict[str, tuple[list[int], list]]:
        """arm -> the samples where it has a running Reach with a goal, and that goal's position (the
        last such Reach's, where two run)."""
        out: dict[str, tuple[list[int], list]] = {}
        for k, running in enumerate(goals):
            for arm, goal in running:
                if goal is None:
                    continue
                rows = out.get(arm)
                if rows is None:
                    rows = out[arm] = ([], [])
                if rows[0] and rows[0][-1] == k:
                    rows[1][-1] = goal[0]
                else:
                    rows[0].append(k)
                    rows[1].append(goal[0])
        return out


def _stack(points: list) -> np.ndarray:
    """``points`` (3-vectors) as an (n, 3) array, converting each distinct object once: a goal stays
    the same object for as long as its Reach does not retarget."""
    distinct, index = [], []
    for pt in points:
        if not distinct or pt is not distinct[-1]:
            distinct.append(pt)
        index.append(len(distinct) - 1)
    return np.asarray(distinct, dtype=float).reshape(-1, 3)[index]
