"""``TickTrace``: what a control loop hands telemetry each tick, kept raw and turned into series at flush.

A control tick already has what its telemetry shows: when it began and ended, the arm states the leaves
read (read-only arrays, new each physics step, so they are kept, not copied), each running Reach's goal
(a tuple the Reach replaces when it retargets) and the run's counters. The trace keeps them as they are
(one list extend a tick; one tuple a sample, every ``sample_every`` ticks) and derives every series
when the telemetry sends its batches, with numpy over all queued rows at once, into
``Telemetry.batches``:

- ``tick_ms`` from each tick's start and end;
- ``retargets``, ``replans``, ``distance_to_goal/<arm>`` (end effector to the goal of the arm's running
  Reach) and ``policy_latency_ms`` (the mean of the policy calls since the sample before) per sample;
- each arm's end-effector trajectory per sample, and its joint transforms per sample taken with
  ``robots=True``.

Samples that repeat an arm state or a goal object (no physics step, no retarget between them) are
converted once.

Rates, and why: a tick costs tens of microseconds and every telemetry call in it is paid cold (what the
tick touched before pushed telemetry's code and data out of the CPU caches), so the per-tick part is
one list extend (``rows``, which the executor extends in line by ``(tick, sim time, seconds the
tick took)``: a list's extend by a tuple copies three references, where an ``array('d')`` parses each
float), and
everything else is sampled. The executor samples every ``sample_every`` ticks (6: 5 Hz at 30 Hz
control): the viewer interpolates nothing, but five frames a second read well. Object poses go through
``objects``: estimates at every call, ground truth (a PyBullet read per object, the costliest part of a
sample) at every ``truth_every``-th call (every 2 s at 5 Hz) and, in between, for each object whose estimate
moved more than ``truth_step_m`` since its truth was last read, so an object perception sees move has its
true pose beside the estimate at the sample it moved.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from itertools import compress
from operator import is_not
from typing import Any, Protocol

import numpy as np

from vlinbt.telemetry.batches import Batches

__all__ = ["TickTrace", "Recorder", "SAMPLE_EVERY"]

SAMPLE_EVERY = 6  # control ticks between two samples: 5 Hz at 30 Hz


class Recorder(Protocol):
    """What a trace needs of the ``Telemetry`` that made it: its batches, and robots and objects logged
    through it (which do nothing once it is closed)."""

    batches: Batches

    def robot(self, arm: str, client: int, body: int) -> None: ...

    def objects(self, estimates: Mapping[str, tuple], truth: Mapping[str, tuple] | None = None) -> None: ...


class TickTrace:
    """One control loop's per-tick hand-over to a ``Telemetry`` (made by ``Telemetry.tick_trace``).

    ``arms`` are the arm names in the order ``sample`` gives their states; ``client`` and ``bodies``
    (arm -> PyBullet body) draw the robots, whose meshes are logged when the trace is made. An arm state
    has ``ee_pos``, ``q`` (arm joints), ``finger_q`` (finger joints: with ``q`` the body's moving joints
    in joint-index order), ``base_pos`` and ``base_quat`` (xyzw). ``policy_ms`` is the run's list of
    policy call times (ms), which the run only appends to.
    """

    truth_every = 10  # ``objects`` calls between two reads of every object's ground truth
    truth_step_m = 0.01  # an estimate that moved this far has its object's truth read at once

    def __init__(
        self,
        telemetry: Recorder,
        arms: Sequence[str],
        client: int,
        bodies: Mapping[str, int],
        policy_ms: list[float] | None = None,
    ) -> None:
        # What the executor reads every tick, first (neighbours in the instance's values)
        # per tick, (tick, sim time, seconds the tick took), flat; emptied in place when flushed, so a
        # caller may keep the list
        self.rows: list[float] = []
        self.clock = telemetry.batches.clock  # the tick and sim time set_time gave last
        self.telemetry = telemetry
        self._batches = telemetry.batches
        self.policy_ms: list[float] = [] if policy_ms is None else policy_ms
        self.sample_every = SAMPLE_EVERY  # control ticks between two samples (the executor's cadence)
        self.arms = tuple(arms)
        self._column = {a: i for i, a in enumerate(self.arms)}
        # per sample: (tick, sim time, arm states, running Reaches' goals, retargets, replans, policy
        # calls so far, robots drawn)
        self._samples: list[
            tuple[int, float, Sequence[Any], Sequence[tuple[str, tuple | None]], int, int, int, bool]
        ] = []
        self._last_state: list[Any] = [None] * len(self.arms)  # each arm's last state sampled, and
        self._last_drawn: list[Any] = [None] * len(self.arms)  # drawn
        self._policy_seen = 0  # calls already averaged into a sample
        self._objects_calls = 0
        self._truth: dict[str, tuple] = {}  # each object's last truth read, and the estimate then
        self._truth_at: dict[str, Any] = {}
        self._estimates: Mapping[str, tuple] | None = None  # the last estimates handed over
        for arm in self.arms:
            telemetry.robot(arm, client, bodies[arm])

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
        self._samples.append((tick, sim_time, states, goals, retargets, replans, len(self.policy_ms), robots))

    def objects(
        self, estimates: Mapping[str, tuple], truth: Callable[[str], tuple], names: Sequence[str]
    ) -> None:
        """Estimated object poses (``name -> (pos, yaw or quat xyzw)``, as ``Telemetry.objects`` takes
        them) and each of ``names``' ground truth, read by ``truth(name)`` when due (see the module
        docstring); both go to ``Telemetry.objects`` at the current time, when anything is new."""
        due = self._objects_calls % self.truth_every == 0
        self._objects_calls += 1
        at_read = self._truth_at
        read = list(names) if due else None  # a list made only for objects to read (a sample runs cold)
        if not due:  # in line, not a call an object: this runs cold at every sample
            step_sq = self.truth_step_m**2
            for name in names:
                now, then = estimates.get(name), at_read.get(name)
                if now is None or then is None:
                    if now is not then:  # seen or lost since the truth was read
                        read = [name] if read is None else [*read, name]
                elif now[0] is not then[0]:  # perception replaces an estimate's arrays to change them
                    (x, y, z), (x0, y0, z0) = now[0], then[0]
                    if (x - x0) ** 2 + (y - y0) ** 2 + (z - z0) ** 2 > step_sq:
                        read = [name] if read is None else [*read, name]
        fresh = None
        if read:
            known = self._truth
            for name in read:
                known[name] = truth(name)
                at_read[name] = estimates.get(name)
            fresh = dict(known)
        elif self._estimates is not None:
            try:
                if estimates == self._estimates:  # the same arrays: nothing new to hand over
                    return
            except ValueError:  # arrays compared as values: they differ
                pass
        self._estimates = estimates
        self.telemetry.objects(estimates, fresh)

    def flush(self) -> None:
        """Derive the series of every queued row and hand them to the telemetry (which sends them): in
        one block when every sample is at a tick of the tick rows (the executor's case), the sample
        series then present only at the samples' rows."""
        batches = self._batches
        rows = np.fromiter(self.rows, dtype=float, count=len(self.rows)).reshape(-1, 3)
        self.rows.clear()
        samples, self._samples = self._samples, []
        tick_rows = rows[:, 0].astype(np.int64)
        series: dict[str, np.ndarray | tuple[np.ndarray, np.ndarray]] = {}
        if len(rows):
            series["tick_ms"] = rows[:, 2] * 1000.0
        if not samples:
            batches.scalar_columns(tick_rows, rows[:, 1], series)
            return
        # the samples' fields as columns (one C-level transposition, not a loop a field)
        columns = list(zip(*samples))
        ticks = np.array(columns[0], dtype=np.int64)
        sims = np.array(columns[1], dtype=float)
        at_row = None
        if len(rows) and (np.diff(tick_rows) > 0).all():
            at_row = np.minimum(np.searchsorted(tick_rows, ticks), len(rows) - 1)
            if not ((tick_rows[at_row] == ticks).all() and (np.diff(at_row) > 0).all()):
                at_row = None
        if at_row is None:  # samples of their own (a trace without tick rows, a restarted clock)
            batches.scalar_columns(tick_rows, rows[:, 1], series)
            series = {}
        at_samples = None  # the mask of the samples' rows, one object for every series at all of them
        for name, (values, at) in self._flush_samples(columns, ticks, sims).items():
            if at_row is not None:  # the sample series present at their samples' tick rows only
                if at is None and at_samples is not None:
                    series[name] = (values, at_samples)
                    continue
                present = np.zeros(len(rows), dtype=bool)
                present[at_row if at is None else at_row[at]] = True
                if at is None:
                    at_samples = present
                series[name] = (values, present)
            elif at is None or len(at) == len(samples):
                series[name] = values
            else:  # a series with values at only some samples goes in a batch of its own rows
                batches.scalar_columns(ticks[at], sims[at], {name: values})
        if at_row is not None:
            batches.scalar_columns(tick_rows, rows[:, 1], series)
        else:
            batches.scalar_columns(ticks, sims, series)

    def _flush_samples(
        self, columns: list[tuple], ticks: np.ndarray, sims: np.ndarray
    ) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Queue the samples' trajectory points and robot poses; return their scalar series, each as
        (values, the samples they are at or None for all). ``columns``: the samples' fields, a tuple a
        field (``sample``'s order)."""
        _, _, states, goals, retargets, replans, calls, robots = columns
        n = len(ticks)
        series: dict[str, tuple[np.ndarray, np.ndarray | None]] = {
            "retargets": (np.array(retargets, dtype=float), None),
            "replans": (np.array(replans, dtype=float), None),
        }
        per_arm = list(zip(*states))  # each arm's state at each sample
        by_arm = [self._distinct(i, per_arm[i]) for i in range(len(self.arms))]
        for arm, (at, goal_pos) in self._goal_rows(goals).items():
            before, distinct, owner = by_arm[self._column[arm]]
            known = distinct if before is None else [before, *distinct]  # no -1 owner without one before
            ee = np.array([st.ee_pos for st in known], dtype=float).reshape(-1, 3)
            ee = ee[owner[at] + (before is not None)]
            d = np.sqrt(np.square(ee - _stack(goal_pos)).sum(axis=1))
            series[f"distance_to_goal/{arm}"] = (d, None if len(at) == n else np.asarray(at, dtype=np.int64))
        latency, at = self._latencies(calls)
        if at:
            series["policy_latency_ms"] = (np.asarray(latency), None if len(at) == n else np.asarray(at))

        for arm, (_, distinct, owner) in zip(self.arms, by_arm):
            if distinct:  # else every sample repeats the state the last flush ended with
                points = np.array([st.ee_pos for st in distinct], dtype=float).reshape(-1, 3)
                first = np.searchsorted(owner, np.arange(len(distinct)))  # the sample each state came at
                self._batches.trajectory_points(arm, points, ticks[first], sims[first])
        drawn = list(compress(range(n), robots))
        for i, arm in enumerate(self.arms):
            # a drawn state like the one drawn before adds no row
            arm_states, last = per_arm[i], self._last_drawn[i]
            if len(drawn) == n:  # every sample drawn (the executor's case): each against the one before
                keep = list(compress(range(n), map(is_not, arm_states, (last, *arm_states[:-1]))))
                last = arm_states[-1]
            else:
                keep = []
                for k in drawn:
                    if arm_states[k] is not last:
                        last = arm_states[k]
                        keep.append(k)
            self._last_drawn[i] = last
            if keep:
                self._draw(arm, [arm_states[k] for k in keep], ticks[keep], sims[keep])
        return series

    def _latencies(self, calls_so_far: Sequence[int]) -> tuple[list[float], list[int]]:
        """The mean of the policy calls since the sample before, at the samples that had any."""
        calls, seen = self.policy_ms, self._policy_seen
        values, at = [], []
        for k, end in enumerate(calls_so_far):
            if end > seen:
                values.append(sum(calls[seen:end]) / (end - seen))
                at.append(k)
                seen = end
        self._policy_seen = seen
        return values, at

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
        self._batches.robot_samples(arm, ticks, sims, joints, bases)

    def _distinct(self, i: int, states: Sequence[Any]) -> tuple[Any, list[Any], np.ndarray]:
        """Arm ``i``'s states without repeats: a sample with the state object of the one before (no
        physics step between them) holds the same values. Returns the last flush's last state, the new
        distinct states, and per sample the index of its state among them (-1: that last state)."""
        prev = self._last_state[i]
        new = list(map(is_not, states, (prev, *states[:-1])))
        self._last_state[i] = states[-1]
        owner = np.cumsum(new) - 1
        return prev, list(compress(states, new)), owner

    @staticmethod
    def _goal_rows(goals: Sequence[Sequence]) -> dict[str, tuple[list[int], list]]:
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
