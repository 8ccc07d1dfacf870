"""Convex hull and clamping into it, by hand."""

import numpy as np
import pytest

from fmus.torque_model.support_polygon import clamp_to_polygon, convex_hull, inside_polygon

SQUARE = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [1, 0.5], [0.5, 0.2]])   # two interior points


def test_hull_drops_interior_points_and_runs_counter_clockwise():
    hull = convex_hull(SQUARE)
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 1), (2, 0), (2, 1)]
    area = 0.5 * sum(hull[i - 1, 0] * hull[i, 1] - hull[i, 0] * hull[i - 1, 1] for i in range(len(hull)))
    assert area == pytest.approx(2.0)          # positive: counter-clockwise


@pytest.mark.parametrize("point,expected", [((1.0, 0.5), (1.0, 0.5)), ((3.0, 0.5), (2.0, 0.5)),
                                            ((1.0, -2.0), (1.0, 0.0)), ((3.0, 3.0), (2.0, 1.0)),
                                            ((-0.5, 0.7), (0.0, 0.7)), ((2.0, 1.0), (2.0, 1.0))])
def test_clamp_keeps_inside_points_and_projects_outside_ones_onto_the_nearest_edge(point, expected):
    np.testing.assert_allclose(clamp_to_polygon(np.array(point), convex_hull(SQUARE)), expected, atol=1e-15)


def test_clamp_to_a_triangle_projects_perpendicular_to_the_slanted_edge():
    triangle = convex_hull(np.array([[0, 0], [2, 0], [0, 2]]))
    np.testing.assert_allclose(clamp_to_polygon(np.array([2.0, 2.0]), triangle), [1.0, 1.0], atol=1e-15)


def test_empty_polygon_is_refused():
    with pytest.raises(ValueError, match="no vertices"):
        clamp_to_polygon(np.zeros(2), np.zeros((0, 2)))


def test_clamp_matches_a_numpy_projection_onto_each_edge():
    # nearest boundary point by brute force: every edge's projection in numpy, the nearest kept
    rng = np.random.default_rng(11)
    for _ in range(300):
        hull = convex_hull(rng.normal(size=(8, 2)))
        point = rng.normal(size=2) * 2.0
        candidates = []
        for a, b in zip(hull, np.roll(hull, -1, axis=0)):
            t = np.clip((point - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
            candidates.append(a + t * (b - a))
        inside = all((b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0]) >= 0
                     for a, b in zip(hull, np.roll(hull, -1, axis=0)))
        expected = point if inside else min(candidates, key=lambda c: float(np.sum((point - c) ** 2)))
        np.testing.assert_allclose(clamp_to_polygon(point, hull), expected, rtol=0, atol=1e-15)


def test_a_segment_clamps_onto_itself_and_nan_lies_outside():
    segment = np.array([[0.0, 0.0], [2.0, 0.0]])
    np.testing.assert_array_equal(clamp_to_polygon(np.array([3.0, 1.0]), segment), [2.0, 0.0])
    np.testing.assert_array_equal(clamp_to_polygon(np.array([1.0, -1.0]), segment), [1.0, 0.0])
    assert not inside_polygon((float("nan"), 0.5), convex_hull(SQUARE).tolist())


def test_the_hull_of_a_list_of_points_is_the_hull_of_their_array():
    points = np.random.default_rng(2).normal(size=(12, 2))
    np.testing.assert_array_equal(convex_hull([tuple(p) for p in points.tolist()]), convex_hull(points))
