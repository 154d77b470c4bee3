"""``arm_frames_small`` (a control tick's frames from Python floats) gives ``arm_frames``' bytes, or None.

Random states of one to ``SMALL_ROWS`` rows with the other arm on its line, the IK goal, this arm's
lookahead and Jacobian (the deployed case), including targets right at the grasp (rotation error near
zero); the rows it leaves to ``arm_frames`` (a NaN arm, a rotation error near pi, too many rows).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_policy_equivalence import _random_inputs

from vlinbt.policy import kinematics as kin
from vlinbt.policy.features import arm_frames, to_base
from vlinbt.policy.frames_small import PYTHON_MATH_MATCHES, SMALL_ROWS, arm_frames_small


def _small_args(args):
    """arm_frames' arguments -> arm_frames_small's: the target in the base frame, the Jacobian at q."""
    base_pos, base_rot, q, ee_pos, ee_rot, links, t_pos, t_rot, other, goal, ahead, own = args
    t_b = to_base(base_rot, base_pos, t_pos)
    t_rb = base_rot.transpose(0, 2, 1) @ t_rot
    return (
        base_pos,
        base_rot,
        q,
        ee_pos,
        ee_rot,
        links,
        t_b,
        t_rb,
        other,
        goal,
        ahead,
        own,
        kin.jacobian(q)[0],
    )


def test_python_math_gives_numpys_numbers_here():
    assert PYTHON_MATH_MATCHES  # else the small path never runs (and the tests below would not test it)


@pytest.mark.parametrize("b", list(range(1, SMALL_ROWS + 1)))
def test_small_frames_are_arm_frames_to_the_bit_on_random_states(b):
    rng = np.random.default_rng(100 + b)
    for _ in range(60):
        args = _random_inputs(rng, b, True, True, True, True)
        small = _small_args(args)
        got = arm_frames_small(*small)
        assert got is not None
        want = arm_frames(*args, small[-1])
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


def test_rows_the_small_path_leaves_to_arm_frames():
    rng = np.random.default_rng(7)
    args = list(_random_inputs(rng, 2, True, True, True, True))
    gone = list(args)
    gone[8] = gone[8].copy()
    gone[8][1] = np.nan  # the other arm absent for row 1
    assert arm_frames_small(*_small_args(tuple(gone))) is None
    turned = list(args)  # a target turned by pi about x from the grasp: the rotation error near pi
    turned[7] = args[4] @ np.diag([1.0, -1.0, -1.0])
    assert arm_frames_small(*_small_args(tuple(turned))) is None
    many = _random_inputs(rng, SMALL_ROWS + 1, True, True, True, True)
    assert arm_frames_small(*_small_args(many)) is None
