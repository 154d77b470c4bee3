"""The numpy Panda kinematics agree with PyBullet and the IK solver converges."""

from __future__ import annotations

import numpy as np
import pybullet as p

from vlinbt.geometry import quat_from_yaw
from vlinbt.policy import kinematics as kin
from vlinbt.sim.panda import JOINT_LOWER, JOINT_UPPER, load_panda, read_arm_state, reset_arm


def test_numpy_fk_matches_pybullet_link_frames(rng):
    client = p.connect(p.DIRECT)
    try:
        base_pos, base_quat = np.array([0.1, -0.35, 0.0]), quat_from_yaw(0.52)
        body = load_panda(client, base_pos, base_quat)
        qs = rng.uniform(JOINT_LOWER, JOINT_UPPER, (10, 7))
        ee, rot, links = kin.fk_links(qs, np.repeat(kin.base_matrix(base_pos, base_quat)[None], 10, 0))
        for i, q in enumerate(qs):
            reset_arm(client, body, q)
            s = read_arm_state(client, body)
            np.testing.assert_allclose(links[i], s.link_positions, atol=1e-5)
            np.testing.assert_allclose(ee[i], s.ee_pos, atol=1e-5)
            quat = kin.matrix_to_quat(rot[i : i + 1])[0]
            assert min(np.abs(quat - s.ee_quat).max(), np.abs(quat + s.ee_quat).max()) < 1e-4
    finally:
        p.disconnect(client)


def test_ik_seeded_near_a_solution_converges_to_the_target_pose(rng):
    q_true = rng.uniform(JOINT_LOWER + 0.3, JOINT_UPPER - 0.3, (20, 7))
    p_t, r_t = kin.fk(q_true)
    seed = np.clip(q_true + rng.normal(0, 0.2, q_true.shape), JOINT_LOWER, JOINT_UPPER)
    _, ep, er = kin.solve_ik(p_t, r_t, seed, iters=60, null_gain=0.0)
    assert np.mean((ep < 1e-3) & (er < 1e-2)) >= 0.9


def test_pose_error_is_zero_at_the_target_and_signed_toward_it(rng):
    q = rng.uniform(JOINT_LOWER, JOINT_UPPER, (3, 7))
    pos, rot = kin.fk(q)
    ep, er = kin.pose_error(pos, rot, pos + [0.1, 0, 0], rot)
    np.testing.assert_allclose(ep, np.tile([0.1, 0, 0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(er, 0.0, atol=1e-6)


def test_small_lookahead_rows_are_joint_line_to_the_bit():
    """``line_rows_small`` (the lookahead line of a tick's few arms from Python floats) gives
    ``joint_line``'s numbers, a goal at the joints included; a NaN goal is left to numpy."""
    from vlinbt.policy.goal_tracker import joint_line

    rng = np.random.default_rng(3)
    dq = [0.15, 0.5, np.inf]
    for b in (1, 2, 3, 4):
        for _ in range(50):
            q = rng.uniform(JOINT_LOWER, JOINT_UPPER, (b, 7))
            g = np.clip(q + rng.normal(0, 0.6, q.shape), JOINT_LOWER, JOINT_UPPER)
            g[rng.uniform(size=b) < 0.2] = q[0]  # some goals where the arm is (or another arm's joints)
            got = np.array(kin.line_rows_small(q, g, dq))
            assert got.tobytes() == joint_line(q, g, np.array(dq)).reshape(-1, 7).tobytes()
    g[0, 3] = np.nan
    assert kin.line_rows_small(q, g, dq) is None
