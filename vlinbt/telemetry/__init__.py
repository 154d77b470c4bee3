"""Telemetry: a vlinbt run as a Rerun recording, attached from outside the tree.

``Telemetry`` logs the tree (graph + per-node status lanes) from a post-tick handler, events and
documents, batched scalars, the robots, objects, targets, trajectories and camera frames, under the
entity layout in ``vlinbt.telemetry.blueprint``; ``TickTrace`` is a control loop's per-tick hand-over
(raw rows, turned into series when the batches are sent). ``robot``, ``objects`` and ``scalars`` serve
callers without a trace. ``read_recording`` reads a file back for tests and tools.
No behaviour imports this package.

How an executor drives it::

    tele = Telemetry(rrd_path=default_rrd_path(scenario, seed), spawn=args.spawn, enabled=not args.no_telemetry)
    try:
        tele.attach(tree)                        # after building the tree; again via tree_changed()
        trace = tele.tick_trace(arms, client, bodies, policy_ms)  # draws the robots
        while running:
            tele.set_time(tick, sim_time_s)      # first, every tick: the one clock
            tele.camera(...)                     # when a frame is due (optical RDF pose, depth in m)
            tree.tick()                          # the post-tick handler logs what changed
            if tick % trace.sample_every == 0:   # 5 Hz
                trace.sample(tick, sim_time_s, arm_states, goals, retargets, replans, robots=True)
                trace.objects(estimates, truth_of, names)  # ground truth read when due
            tele.target(arm, pos, quat)              # on change
            trace.rows.extend((tick, sim_time_s, time.perf_counter() - t_start))  # last: tick_ms
            tele.event("replan", reason, "WARN")  # as things happen; tree_changed(tree) after replace_subtree
    finally:
        tele.close()                             # complete file even after an exception or Ctrl-C
"""

from vlinbt.telemetry.blueprint import default_blueprint
from vlinbt.telemetry.reader import Event, Recording, Row, read_recording, verify_recording
from vlinbt.telemetry.recorder import Telemetry, default_rrd_path
from vlinbt.telemetry.tick_trace import TickTrace
from vlinbt.telemetry.tree_status import STATUS_COLORS
from vlinbt.telemetry.tree_view import TreeView, sanitise

__all__ = [
    "Telemetry",
    "TickTrace",
    "default_blueprint",
    "default_rrd_path",
    "read_recording",
    "verify_recording",
    "Recording",
    "Row",
    "Event",
    "STATUS_COLORS",
    "TreeView",
    "sanitise",
]
