"""The support polygon (convex hull of the floor contact points) and clamping a point into it.

The CoP of the contact forces cannot leave the support polygon; a dynamics-based ZMP
outside it is fictitious (FZMP, thesis 3.2.1) and means the foot is tipping.
"""

from __future__ import annotations

import numpy as np


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull vertices of 2-D points (Andrew's monotone chain)."""
    pts = sorted({(x, y) for x, y, *_ in np.asarray(points, dtype=float).tolist()})
    if len(pts) < 3:
        return np.array(pts)
    lower: list = []
    upper: list = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def inside_polygon(point, vertices) -> bool:
    """`point` (x, y) lies inside or on the counter-clockwise convex polygon of >= 3 `vertices`
    (sequences of floats: Python floats, the same arithmetic as numpy's, much cheaper)."""
    n = len(vertices)
    return all(_cross(vertices[i], vertices[(i + 1) % n], point) >= 0 for i in range(n))


def clamp_to_polygon(point: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """`point` if it lies inside the counter-clockwise convex `polygon`, else the nearest
    point of its boundary."""
    point = np.asarray(point, dtype=float)
    n = len(polygon)
    if n == 0:
        raise ValueError("support polygon has no vertices")
    if n == 1:
        return polygon[0].copy()
    if n >= 3 and inside_polygon(point.tolist(), polygon.tolist()):
        return point.copy()
    best, best_distance = None, np.inf
    for i in range(n if n >= 3 else 1):
        a, b = polygon[i], polygon[(i + 1) % n]
        edge = b - a
        t = np.clip((point - a) @ edge / (edge @ edge), 0.0, 1.0)
        candidate = a + t * edge
        distance = float(np.sum((point - candidate) ** 2))
        if distance < best_distance:
            best, best_distance = candidate, distance
    return best
