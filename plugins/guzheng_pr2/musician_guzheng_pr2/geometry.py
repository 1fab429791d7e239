"""Geometry exploration (IV-D, IV-E, IV-G): RANSAC string lines, Halton positions, string choice.

The robot's string model of a note is a segment on the RANSAC line through the projected,
validated onsets of that note (1 cm inlier threshold, refined by a least-squares fit of the
inliers). The two kinesthetic points fix its ends (IV-G: "these initial demonstrations determine
the length"): they are projected onto the fitted line.
"""

from __future__ import annotations

import numpy as np


def point_line_distance(points: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Euclidean distances of ``points`` to the line ``origin + t direction`` (unit direction)."""
    d = np.asarray(points, float) - origin
    return np.linalg.norm(d - np.outer(d @ direction, direction), axis=1)


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares 3-D line: centroid and principal direction."""
    points = np.asarray(points, float)
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid)
    return centroid, vt[0]


def ransac_line(points: np.ndarray, threshold_m: float, rng: np.random.Generator,
                iterations: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """RANSAC line through ``points``: ``(origin, unit direction, inlier mask)`` or None (< 2 points)."""
    points = np.asarray(points, float)
    n = len(points)
    if n < 2:
        return None
    best = None
    best_count = -1
    for _ in range(min(iterations, n * (n - 1) // 2 if n < 12 else iterations)):
        i, j = rng.choice(n, 2, replace=False)
        d = points[j] - points[i]
        norm = np.linalg.norm(d)
        if norm < 1e-4:
            continue
        inliers = point_line_distance(points, points[i], d / norm) < threshold_m
        count = int(inliers.sum())
        if count > best_count:
            best, best_count = inliers, count
    if best is None or best_count < 2:
        return None
    origin, direction = fit_line(points[best])
    inliers = point_line_distance(points, origin, direction) < threshold_m
    if inliers.sum() >= 2:
        origin, direction = fit_line(points[inliers])
    return origin, direction, inliers


def string_segment(points: np.ndarray, head_m: np.ndarray, bridge_m: np.ndarray, threshold_m: float,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The string model: the kinesthetic ``head``/``bridge`` projected onto the RANSAC line of the
    note's projected onsets; with fewer than 4 onsets, the kinesthetic segment moved by the mean
    offset of the onsets from it."""
    points = np.asarray(points, float).reshape(-1, 3)
    u = (bridge_m - head_m) / np.linalg.norm(bridge_m - head_m)
    if len(points) == 0:
        return head_m.copy(), bridge_m.copy()
    if len(points) < 4:
        d = points - head_m
        offset = (d - np.outer(d @ u, u)).mean(axis=0)
        return head_m + offset, bridge_m + offset
    fit = ransac_line(points, threshold_m, rng)
    if fit is None:
        return head_m.copy(), bridge_m.copy()
    origin, direction, _ = fit
    if np.dot(direction, u) < 0:
        direction = -direction
    head = origin + np.dot(head_m - origin, direction) * direction
    bridge = origin + np.dot(bridge_m - origin, direction) * direction
    return head, bridge


def halton(index: int, base: int = 2) -> float:
    """The ``index``-th element (from 1) of the van der Corput sequence in ``base``."""
    f, r, i = 1.0, 0.0, int(index)
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def string_distribution(positions_m: np.ndarray, current_m: np.ndarray, evidence: np.ndarray,
                        distance_scale_m: float) -> np.ndarray:
    """IV-G's shaped distribution over strings: nearby strings and strings with little evidence
    (valid onsets) are preferred."""
    dist = np.linalg.norm(np.asarray(positions_m) - np.asarray(current_m), axis=1)
    weight = np.exp(-dist / distance_scale_m) / (1.0 + np.asarray(evidence, float)) ** 2
    return weight / weight.sum()
