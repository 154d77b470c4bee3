"""Two arms setting items down on the desk at once get a spot each: the first arm's choice is kept while
it carries its item, the other's keeps clear of it, and a spot is free again once its item is let go.
Real target code on a small stand-in of the ports (positions only)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vlinbt.behaviours.context import Grip
from vlinbt.behaviours.targets import HANDOVER_CLEAR_M, _free_desk_spot


def _ctx(on_desk: dict[str, tuple[float, float]] | None = None):
    bases = {"left": np.array([0.0, 0.35, 0.0]), "right": np.array([0.0, -0.35, 0.0])}
    on_desk = on_desk or {}
    perception = SimpleNamespace(
        names=["mouse", "remote", "cup"],
        pose=lambda n: (np.array([*on_desk[n], 0.02]), None) if n in on_desk else None,
    )
    return SimpleNamespace(
        robots=SimpleNamespace(state=lambda a: SimpleNamespace(base_pos=bases[a])),
        arm_names=["left", "right"],
        perception=perception,
        grips={"left": Grip("mouse", 0.01, 0.0), "right": Grip("remote", 0.01, 0.0)},
        desk_spots={},
    )


def test_two_carried_items_get_two_spots_that_stay_put():
    ctx = _ctx()
    a = _free_desk_spot(ctx, None, "mouse")
    b = _free_desk_spot(ctx, None, "remote")
    assert np.hypot(*(a[:2] - b[:2])) >= HANDOVER_CLEAR_M
    for _ in range(3):  # resolved again every tick: nobody trades spots
        np.testing.assert_array_equal(_free_desk_spot(ctx, None, "remote"), b)
        np.testing.assert_array_equal(_free_desk_spot(ctx, None, "mouse"), a)
    # the mouse is let go: its spot is forgotten (perception sees the mouse there now), the remote keeps its own
    del ctx.grips["left"]
    np.testing.assert_array_equal(_free_desk_spot(ctx, None, "remote"), b)
    assert set(ctx.desk_spots) == {"remote"}


def test_a_kept_spot_is_given_up_when_something_is_seen_on_it():
    ctx = _ctx()
    a = _free_desk_spot(ctx, None, "mouse")
    ctx.perception = _ctx({"cup": tuple(a[:2] + 0.01)}).perception
    moved = _free_desk_spot(ctx, None, "mouse")
    assert np.hypot(*(moved[:2] - (a[:2] + 0.01))) >= HANDOVER_CLEAR_M


def test_without_a_carried_item_the_first_free_spot_is_the_answer_and_nothing_is_kept():
    ctx = _ctx({"cup": (0.40, 0.0)})
    spot = _free_desk_spot(ctx, None, None)
    assert np.hypot(*(spot[:2] - np.array([0.40, 0.0]))) >= HANDOVER_CLEAR_M
    assert ctx.desk_spots == {}
