"""``NumpyActor.mean_action_carried``: the actor's two-frame pass with the LSTM's first step carried
from the call whose current frames are this call's previous ones gives the reference's actions to the
bit, whether the first step is carried or computed, over a chain of calls as ``ReachPolicy.act`` makes."""

from __future__ import annotations

import frozen_policy_reference as ref
import numpy as np
import pytest
from test_policy_equivalence import _actor

from vlinbt.policy.numpy_actor import NumpyActor


@pytest.mark.parametrize("b", [1, 2, 3])
def test_a_carried_first_step_gives_the_reference_actions(b):
    actor = _actor()
    fast = NumpyActor(actor)
    if not (fast._transposed_ok(2) and fast._transposed_ok(b)):
        pytest.skip("this BLAS takes the plain products (no column layout)")
    rng = np.random.default_rng(20 + b)
    frames = rng.normal(0, 0.5, (6, b, actor.cfg.frame_dim)).astype(np.float32)
    frames[:, :, ref.OBS.goal_step] = rng.uniform(-1, 1, (6, b, 7))
    carry = None
    for t in range(1, 6):  # a chain of ticks: frame t-1 is the previous frame of tick t
        obs = np.stack([frames[t - 1], frames[t]], axis=1)
        want = ref.ref_mean_action(actor, obs)
        prev_g, cur_g = fast.input_gate_columns(frames[t - 1]), fast.input_gate_columns(frames[t])
        fresh, _ = fast.mean_action_carried(obs, prev_g, cur_g)
        got, carry = fast.mean_action_carried(obs, prev_g, cur_g, carry)
        np.testing.assert_array_equal(fresh, want)  # to the bit
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(got, fast.mean_action_columns(obs, [prev_g, cur_g]))
