"""Unit quaternions (w, x, y, z), the rotation of every capture format, and rotation matrices."""

import numpy as np


def quaternion_to_matrix(quaternion: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) unit quaternions, w first. Column j is the
    Gaussian's j-th axis in the world (the one ``scale[:, j]`` applies along)."""
    w, x, y, z = np.asarray(quaternion, np.float64).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w first, w >= 0) of (N, 3, 3) rotation matrices.

    Each is taken from the largest of 1 + trace and 1 ± the diagonal terms (Shepperd's
    choice), so no branch divides by a small number."""
    m = np.asarray(matrix, np.float64)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    # 4·w², 4·x², 4·y², 4·z² up to rounding; the largest picks the stable formula.
    squares = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                        1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=1)
    pick = np.argmax(squares, axis=1)
    root = np.sqrt(np.maximum(squares[np.arange(len(m)), pick], 1e-300))  # 2·|largest|
    # Each row: the four components times 4·(largest component), by the picked formula.
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s21, s02, s10 = m[:, 2, 1] + m[:, 1, 2], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 0] + m[:, 0, 1]
    candidates = np.stack([
        np.stack([root * root, d21, d02, d10], 1),
        np.stack([d21, root * root, s10, s02], 1),
        np.stack([d02, s10, root * root, s21], 1),
        np.stack([d10, s02, s21, root * root], 1),
    ], axis=1)
    q = candidates[np.arange(len(m)), pick] / (2 * root)[:, None]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)
