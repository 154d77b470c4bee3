"""Rigid-body maths: quaternion <-> matrix both ways, the quaternion product, one value or a batch."""

from __future__ import annotations

import numpy as np
import pytest

from vlinbt.geometry import matrix_to_quat, quat_from_yaw, quat_multiply, quat_rotate, quat_to_matrix


def random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def same_rotation(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.allclose(a, b, atol=1e-12) or np.allclose(a, -b, atol=1e-12))


def test_matrix_to_quat_inverts_quat_to_matrix_for_one_and_for_a_batch():
    q = random_quats(200)
    m = quat_to_matrix(q)
    assert m.shape == (200, 3, 3)
    back = matrix_to_quat(m)
    assert back.shape == (200, 4) and np.all(back[:, 3] >= 0)
    assert all(same_rotation(back[i], q[i]) for i in range(200))
    for i in range(20):
        one = matrix_to_quat(quat_to_matrix(q[i]))
        assert one.shape == (4,) and np.array_equal(one, back[i])
        assert np.array_equal(quat_to_matrix(q[i]), m[i])


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -2, 3)])
@pytest.mark.parametrize("angle", [2 * np.pi / 3, 2.5, np.pi - 1e-9, np.pi])
def test_matrix_to_quat_is_exact_where_the_trace_is_not_positive(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    q = np.append(axis * np.sin(angle / 2), np.cos(angle / 2))
    m = quat_to_matrix(q)
    assert np.trace(m) <= 1e-9  # 120 degrees or more: w is small, dividing by it would not do
    got = matrix_to_quat(m)
    assert got[3] >= 0 and abs(np.linalg.norm(got) - 1) < 1e-12
    assert np.allclose(quat_to_matrix(got), m, atol=1e-12)


def test_quat_multiply_composes_rotations_and_broadcasts():
    a, b = random_quats(2, seed=1)
    ab = quat_multiply(a, b)
    assert np.allclose(quat_to_matrix(ab), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12)
    v = np.array([0.3, -0.2, 0.9])
    assert np.allclose(quat_rotate(ab, v), quat_rotate(a, quat_rotate(b, v)), atol=1e-12)
    rows = random_quats(5, seed=2)
    assert np.allclose(quat_multiply(a, rows), [quat_multiply(a, r) for r in rows], atol=0)
    assert np.allclose(quat_multiply(rows, rows), [quat_multiply(r, r) for r in rows], atol=0)
    assert np.allclose(quat_multiply(quat_from_yaw(0.4), quat_from_yaw(0.3)), quat_from_yaw(0.7), atol=1e-12)
