"""Tests of `tamp.geometry` (tamp/geometry.py)."""

import numpy as np
import pytest

from support.perception import heading_error


def test_a_box_seen_on_two_sides_gets_its_own_footprint():
    """Points on two sides of a turned 8.1 x 6.8 cm box (an L, as a camera below its top sees it): the rectangle on the
    L's hull's long side has the same area as the box's own, and the fit picks the box's."""
    from tamp.geometry import footprint_rect

    yaw, a, b = 0.61, 0.081, 0.068
    u, w = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    corner = np.array([0.6, -0.1]) - 0.5 * a * u - 0.5 * b * w
    t = np.linspace(0.0, 1.0, 40)[:, None]
    pts = np.concatenate([corner + t * a * u, corner + t * b * w]) + np.random.default_rng(0).normal(0, 0.0005, (80, 2))
    angle, su, sw, centre = footprint_rect(pts)
    assert heading_error(angle, yaw) < np.deg2rad(3)
    assert sorted([su, sw]) == pytest.approx([b, a], abs=0.003)
    assert np.linalg.norm(centre - np.array([0.6, -0.1])) < 0.003
    full = corner + np.random.default_rng(1).uniform(0, 1, (200, 1)) * a * u + np.random.default_rng(2).uniform(0, 1, (200, 1)) * b * w
    angle, su, sw, centre = footprint_rect(full)  # a top face seen whole: the minimum-area rectangle
    assert heading_error(angle, yaw) < np.deg2rad(3) and su * sw == pytest.approx(a * b, rel=0.1)



def test_push_outside_moves_points_out_to_the_clearance_along_the_ray_from_the_centroid():
    from tamp.geometry import inside_depth, push_outside

    square = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    pts = np.array([[0.12, 0.05], [0.05, -0.005], [0.4, 0.4]])  # near the right edge, just below the bottom one, far out
    out = push_outside(pts, square, 0.03)
    assert out[0] == pytest.approx([0.13, 0.05]) and out[1] == pytest.approx([0.05, -0.03])
    assert out[2] == pytest.approx([0.4, 0.4])  # already clear: unchanged
    assert (inside_depth(out, square) <= -0.03 + 1e-12).all()
