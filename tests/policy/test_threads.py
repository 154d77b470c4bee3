"""The per-tick policy, goal tracker and IK run with one BLAS thread, restore the pool, and give the same numbers."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from threadpoolctl import ThreadpoolController, threadpool_limits

from vlinbt.policy import kinematics as kin
from vlinbt.policy import numpy_actor
from vlinbt.policy.inference import ReachPolicy
from vlinbt.policy.threads import blas_limit, one_blas_thread
from vlinbt.sim.panda import HOME_Q, load_panda, read_arm_state

BASES = [np.array([0.0, 0.35, 0.0]), np.array([0.0, -0.35, 0.0])]


def blas_threads() -> int:
    """The largest thread count of the loaded BLAS libraries right now (1 inside ``one_blas_thread``)."""
    libs = ThreadpoolController().select(user_api="blas").lib_controllers
    return max((lib.get_num_threads() for lib in libs), default=1)


@pytest.fixture()
def two_threads():
    """numpy's BLAS pool at two threads (as on a 2-core machine without OMP_NUM_THREADS) for the test."""
    with threadpool_limits(2, user_api="blas"):
        if blas_threads() != 2:
            pytest.skip("this BLAS cannot be set to two threads")
        yield


@pytest.fixture(scope="module")
def policy() -> ReachPolicy:
    return ReachPolicy.load()


@pytest.fixture()
def arms_and_targets():
    client = p.connect(p.DIRECT)
    bodies = [load_panda(client, b, [0, 0, 0, 1]) for b in BASES]
    states = [read_arm_state(client, b) for b in bodies]
    targets = []
    for b in BASES:
        pos, rot = kin.fk((HOME_Q + 0.2)[None], kin.base_matrix(b, np.array([0, 0, 0, 1.0]))[None])
        targets.append((pos[0], kin.matrix_to_quat(rot)[0]))
    yield states, targets
    p.disconnect(client)


def _spy(monkeypatch, owner, name: str) -> list[int]:
    """Record the BLAS thread count each time ``owner.name`` is called (then call it)."""
    seen: list[int] = []
    real = getattr(owner, name)

    def spy(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, spy)
    return seen


def test_policy_step_and_goal_tracker_run_with_one_blas_thread(
    two_threads, policy, arms_and_targets, monkeypatch
):
    states, targets = arms_and_targets
    # inside the actor's pass (the column layout's sigmoid, or the plain rows' where this BLAS needs them)
    in_cols, in_rows = (_spy(monkeypatch, numpy_actor, name) for name in ("_sigmoid_into", "_sigmoid"))
    in_tracker = _spy(monkeypatch, policy.goals, "_advance")  # inside GoalTracker.update
    policy.reset()
    policy.act(states, targets)
    in_actor = in_cols + in_rows
    assert in_actor and set(in_actor) == {1}
    assert in_tracker and set(in_tracker) == {1}
    assert blas_threads() == 2  # the pool is given back


def test_each_entry_point_limits_on_its_own(two_threads, policy, arms_and_targets, monkeypatch):
    seen = _spy(monkeypatch, kin, "jacobian")  # inside solve_ik
    kin.solve_ik(np.zeros((1, 3)) + 0.4, np.eye(3)[None], HOME_Q[None], iters=2)
    assert seen == [1, 1] and blas_threads() == 2
    obs = np.zeros((2, 2, policy.fast.frame_dim), np.float32)
    cols, rows = (_spy(monkeypatch, numpy_actor, name) for name in ("_sigmoid_into", "_sigmoid"))
    policy.fast.mean_action(obs)
    actor = cols + rows
    assert actor and set(actor) == {1} and blas_threads() == 2


def test_limited_steps_give_the_same_actions_to_the_bit(two_threads, policy, arms_and_targets):
    states, targets = arms_and_targets
    policy.reset()
    limited = policy.act(states, targets)
    with blas_limit(False):
        policy.reset()
        pooled = policy.act(states, targets)
        assert blas_threads() == 2
    for a, b in zip(limited, pooled):
        np.testing.assert_array_equal(a, b)
    policy.reset()
    _, obs = policy.observe(states, targets)
    limited = policy.fast.mean_action(obs)
    with blas_limit(False):
        pooled = policy.fast.mean_action(obs)
    np.testing.assert_array_equal(limited, pooled)


def test_nested_limits_restore_the_pool_once_at_the_outermost_call(two_threads):
    inner_seen = []

    @one_blas_thread
    def inner():
        inner_seen.append(blas_threads())

    @one_blas_thread
    def outer():
        inner()
        return blas_threads()

    assert outer() == 1 and inner_seen == [1]
    assert blas_threads() == 2


def test_the_pool_is_restored_when_the_call_raises(two_threads):
    @one_blas_thread
    def fails():
        raise ValueError("boom")

    with pytest.raises(ValueError):
        fails()
    assert blas_threads() == 2
