"""``TickTrace``: what a control loop hands telemetry each tick, kept raw and turned into series at flush.

A control tick already has what its telemetry shows: when it began and ended, the arm states the leaves
read (read-only arrays, new each physics step, so they are kept, not copied), each running Reach's goal
(a tuple the Reach replaces when it retargets) and the run's counters. The trace keeps them as one tuple
a tick (and one more every few ticks) and derives every series when the telemetry sends its batch, with
numpy over all queued rows at once:

- ``tick_ms`` from each tick's start and end;
- ``retargets``, ``replans``, ``distance_to_goal/<arm>`` (end effector to the goal of the arm's running
  Reach) and ``policy_latency_ms`` (the mean of the policy calls since the sample before) per sample;
- each arm's end-effector trajectory per sample, and its joint transforms per sample taken with
  ``robots=True``.

What is derived is what the executor used to log call by call; a tick now costs an append or two.
"""

from __future__ import annotations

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
        self._samples: list[tuple] = []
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
        self._samples.append((tick, sim_time, states, goals, retargets, replans, len(self.policy_ms), robots))

    def flush(self) -> None:
        """Derive the series of every queued row and hand them to the telemetry (which sends them)."""
        if self._tick_no:
            ticks = np.frombuffer(self._tick_no, dtype=np.int64)
            sims = np.frombuffer(self._tick_sim, dtype=float)
            ms = np.frombuffer(self._tick_s, dtype=float) * 1000.0
            self._tick_no, self._tick_sim, self._tick_s = array("q"), array("d"), array("d")
            self.telemetry._add_scalar_columns(ticks, sims, {"tick_ms": ms})
        samples, self._samples = self._samples, []
        if samples:
            self._flush_samples(samples)

    def _flush_samples(self, samples: list[tuple]) -> None:
        tel, n = self.telemetry, len(samples)
        ticks = np.fromiter((s[0] for s in samples), dtype=np.int64, count=n)
        sims = np.fromiter((s[1] for s in samples), dtype=float, count=n)
        counts = np.array([(s[4], s[5]) for s in samples], dtype=float).reshape(n, 2)
        every: dict[str, np.ndarray] = {"retargets": counts[:, 0], "replans": counts[:, 1]}
        ee = np.array([[st.ee_pos for st in s[2]] for s in samples], dtype=float).reshape(
            n, len(self.arms), 3
        )

        # series with a value at only some samples go in blocks of their own rows
        partial: list[tuple[str, np.ndarray, np.ndarray]] = []
        for arm, (at, goal_pos) in self._goal_rows(samples).items():
            i = self._column[arm]
            d = np.linalg.norm(ee[at, i] - np.asarray(goal_pos, dtype=float).reshape(-1, 3), axis=1)
            partial.append((f"distance_to_goal/{arm}", np.asarray(at), d))
        at, latency = self._policy_latency(samples)
        if len(at):
            partial.append(("policy_latency_ms", at, latency))
        for name, at, values in partial:
            if len(at) == n:
                every[name] = values
            else:
                tel._add_scalar_columns(ticks[at], sims[at], {name: values})
        tel._add_scalar_columns(ticks, sims, every)

        for i, arm in enumerate(self.arms):
            tel._add_trajectory_points(arm, ee[:, i])
        drawn = [k for k, s in enumerate(samples) if s[7]]
        if drawn:
            for i, arm in enumerate(self.arms):
                states = [samples[k][2][i] for k in drawn]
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
                tel._robots[arm].sample_block(ticks[drawn], sims[drawn], joints, bases)

    def _goal_rows(self, samples: list[tuple]) -> dict[str, tuple[list[int], list]]:
        """arm -> the samples where it has a running Reach with a goal, and that goal's position (the
        last such Reach's, where two run)."""
        out: dict[str, tuple[list[int], list]] = {}
        for k, s in enumerate(samples):
            for arm, goal in s[3]:
                if goal is None:
                    continue
                at, pos = out.setdefault(arm, ([], []))
                if at and at[-1] == k:
                    pos[-1] = goal[0]
                else:
                    at.append(k)
                    pos.append(goal[0])
        return out

    def _policy_latency(self, samples: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
        """The samples after which the policy was called, and the mean time of those calls (ms)."""
        counts = np.fromiter((s[6] for s in samples), dtype=np.int64, count=len(samples))
        seen = self._policy_seen
        self._policy_seen = int(counts[-1])
        prev = np.concatenate([[seen], counts[:-1]])
        at = np.flatnonzero(counts > prev)
        if not len(at):
            return at, np.zeros(0)
        total = np.concatenate([[0.0], np.cumsum(self.policy_ms[seen : counts[-1]])])
        new = counts[at] - prev[at]
        return at, (total[counts[at] - seen] - total[prev[at] - seen]) / new
