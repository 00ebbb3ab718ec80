"""The nearest of a set of points to each of some queries (Euclidean), as scipy's ``cKDTree.query`` gives them: from
the matrix of squared distances, in blocks, where points x queries are few (the searches of a 2000-sample scan, 1e5-1e6
pairs a group, ~1 ms); by the k-d tree beyond, whose import (scipy.spatial) is 0.1 s of a warm command."""

from __future__ import annotations

import numpy as np

BY_DISTANCES = 1 << 22  # points x queries up to which the distances are computed outright (~15 ms at the limit)
BLOCK = 1 << 20  # entries of the distance matrix computed at a time


def nearest(points: np.ndarray, queries: np.ndarray, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(distances, indices) of the ``k`` nearest ``points`` (n, d) to each of ``queries`` (m, d), nearest first:
    shapes (m,) for k = 1, else (m, k); as ``scipy.spatial.cKDTree(points).query(queries, k)`` (ties between equally
    distant points may be broken otherwise)."""
    points, queries = np.asarray(points, dtype=float), np.asarray(queries, dtype=float)
    if points.shape[0] * queries.shape[0] > BY_DISTANCES or k > points.shape[0]:
        from scipy.spatial import cKDTree

        return cKDTree(points).query(queries, k=k)
    squared = np.einsum("ij,ij->i", points, points)
    rows = max(1, BLOCK // max(points.shape[0], 1))
    distances, indices = [], []
    for start in range(0, queries.shape[0], rows):
        q = queries[start:start + rows]
        d2 = q @ points.T  # |q - p|^2 less |q|^2, which orders no row's points: added to the k found only
        d2 *= -2.0
        d2 += squared
        if k == 1:
            near = np.argmin(d2, axis=1)[:, None]
        elif k < points.shape[0]:
            near = np.argpartition(d2, k - 1, axis=1)[:, :k]
        else:
            near = np.tile(np.arange(k), (q.shape[0], 1))
        near_d2 = np.maximum(np.take_along_axis(d2, near, axis=1) + np.einsum("ij,ij->i", q, q)[:, None], 0.0)
        order = np.argsort(near_d2, axis=1, kind="stable")
        indices.append(np.take_along_axis(near, order, axis=1))
        distances.append(np.sqrt(np.take_along_axis(near_d2, order, axis=1)))
    distance, index = np.concatenate(distances), np.concatenate(indices)
    return (distance[:, 0], index[:, 0]) if k == 1 else (distance, index)
