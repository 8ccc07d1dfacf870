"""The support polygon (convex hull of the floor contact points) and clamping a point into it.

The CoP of the contact forces cannot leave the support polygon; a dynamics-based ZMP
outside it is fictitious (FZMP, thesis 3.2.1) and means the foot is tipping.
"""

from __future__ import annotations

import math

import numpy as np


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points) -> np.ndarray:
    """Counter-clockwise hull vertices of 2-D points (an array, or a list of (x, y) floats;
    Andrew's monotone chain)."""
    if isinstance(points, np.ndarray):
        points = np.asarray(points, dtype=float).tolist()
    pts = sorted({(x, y) for x, y, *_ in points})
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
    px, py = point
    ox, oy = vertices[-1]
    for ax, ay in vertices:           # each edge (o -> a): the point on its left or on it
        if not (ax - ox) * (py - oy) - (ay - oy) * (px - ox) >= 0:     # NaN: outside
            return False
        ox, oy = ax, ay
    return True


def clamp_to_polygon(point: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """`point` if it lies inside the counter-clockwise convex `polygon`, else the nearest
    point of its boundary."""
    n = len(polygon)
    if n == 0:
        raise ValueError("support polygon has no vertices")
    if n == 1:
        return polygon[0].copy()
    point = np.asarray(point, dtype=float).tolist()
    vertices = polygon.tolist()
    if n >= 3 and inside_polygon(point, vertices):
        return np.array(point)
    return np.array(nearest_on_boundary(point, vertices))


def nearest_on_boundary(point, vertices) -> list[float]:
    """The point nearest to `point` on the closed polygon through `vertices` (two vertices: the
    segment between them), in Python floats: a few products per edge, where numpy's per-call
    overhead would cost ten times over."""
    px, py = point
    n = len(vertices)
    best, best_distance = None, math.inf
    for i in range(n if n >= 3 else 1):
        (ax, ay), (bx, by) = vertices[i], vertices[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        cx, cy = ax + t * ex, ay + t * ey
        dx, dy = px - cx, py - cy
        distance = dx * dx + dy * dy
        if distance < best_distance:
            best, best_distance = [cx, cy], distance
    return best
