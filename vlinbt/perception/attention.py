"""When a wrist camera's due frame is worth rendering (``PerceptionConfig.wrist_on_demand``).

A wrist camera costs a whole TinyRenderer frame each time its arm has moved (~25 ms at 320x240, the
largest share of a run's wall time), and most of its frames show perception nothing new: an object far
below in transit, one the fixed cameras confirm every tenth of a second. A frame is worth rendering when,
at the camera's pose now and before rendering, it would show

- something perception lacks, within ``wrist_view_m`` along the camera's axis: an object's or a drawer
  handle's estimate no frame confirmed for ``wrist_unconfirmed_s``, a drawer no frame has shown (its handle
  where the furniture map has it, closed), or, while an object is out of sight, an open drawer's floor;
- or anything perception tracks (an object, a drawer handle, an open drawer's floor) close up, within
  ``wrist_close_m``: a hand about to grasp, open or place works on the estimates of what is under it, and
  a close-up frame measures them several times finer than a fixed camera a metre away (dynamic_pick_place
  seeds 0-9: median place error 7.3 mm on demand without the close-ups, 5.55 mm with them, 5.45 mm with
  every frame).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vlinbt.sim.camera import in_view

if TYPE_CHECKING:
    from vlinbt.perception.pipeline import Perception

__all__ = ["worth_a_look"]


def worth_a_look(per: Perception, camera: str) -> bool:
    """Whether ``camera``'s due frame would show perception something it lacks or something it tracks
    close up (the module's rules), at the camera's pose now."""
    now, cfg = per.now, per.config
    lacking, tracked = [], []
    for t in per.tracks.values():
        if t.position is not None:
            tracked.append(t.position)
            if now - t.last_seen > cfg.wrist_unconfirmed_s:
                lacking.append(t.position)
    searching = any(not t.visible for t in per.tracks.values())
    for name, track in per.drawer_tracks.items():
        if track.handle_position is None:  # never seen: where the furniture map has its handle
            lacking.append(per.closed_handle(name))
            continue
        tracked.append(track.handle_position)
        if now - track.last_seen > cfg.wrist_unconfirmed_s:
            lacking.append(track.handle_position)
        d = per.drawer(name)
        if d is not None and d.interior_center is not None:
            tracked.append(d.interior_center)
            if searching:
                lacking.append(d.interior_center)
    if not lacking and not tracked:
        return False
    spec = per.cameras.spec(camera)
    eye, rot = per.cameras.camera_pose(camera)
    if lacking and in_view(spec, eye, rot, lacking, cfg.wrist_view_m):
        return True
    return bool(tracked) and cfg.wrist_close_m > 0 and in_view(spec, eye, rot, tracked, cfg.wrist_close_m)
