"""The Panda's structural self-overlap (panda_link7 against panda_hand, in every configuration) is not a
contact for physics or for any query, while the arm's real self-collisions still are."""

from __future__ import annotations

import numpy as np
import pybullet as p

from vlinbt.sim.panda import (
    ARM_JOINTS,
    HAND_LINK,
    HOME_Q,
    JOINT_LOWER,
    JOINT_UPPER,
    STRUCTURAL_SELF_PAIRS,
    load_panda,
)


def _self_pairs(client: int, body: int, q) -> set[tuple[int, int]]:
    for j, v in zip(ARM_JOINTS, q):
        p.resetJointState(body, j, float(v), physicsClientId=client)
    p.performCollisionDetection(physicsClientId=client)
    return {tuple(sorted((c[3], c[4]))) for c in p.getContactPoints(body, body, physicsClientId=client)}


def test_link7_and_hand_never_touch_but_a_folded_wrist_still_hits_the_forearm():
    client = p.connect(p.DIRECT)
    try:
        filtered = load_panda(client, [0, 0, 0], [0, 0, 0, 1])
        raw = load_panda(client, [0, 2, 0], [0, 0, 0, 1])
        # the pair switched back on: the overlap is there (what the filter removes)
        p.setCollisionFilterPair(raw, raw, 6, HAND_LINK, 1, physicsClientId=client)
        assert (6, HAND_LINK) in STRUCTURAL_SELF_PAIRS
        rng = np.random.default_rng(0)
        real_hits = 0
        for q in [HOME_Q, *rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(200, 7))]:
            pairs = _self_pairs(client, filtered, q)
            assert not pairs & set(STRUCTURAL_SELF_PAIRS), (q, pairs)
            real_hits += bool(pairs)
        # the filter removes one pair only: random configurations still fold the hand into the arm
        assert real_hits >= 10, real_hits
        assert (6, HAND_LINK) in _self_pairs(client, raw, HOME_Q)
    finally:
        p.disconnect(client)
