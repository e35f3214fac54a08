"""The planner's shapely checker errs on the safe side: its circles are polygons that contain the true
circles (the obstacles' and the footprint's inflated rims, ``CIRCUMSCRIBE`` for ``QUAD_SEGMENTS``), so
a footprint that overlaps an obstacle by a fraction of a millimetre is never called free, in any
direction, while one a centimetre clear is; and the numpy clearance agrees on both."""

import math

import numpy as np

from testbed.planning.footprint import Footprint, ShapelyChecker, clearance, obstacles_geometry

NO_DISCS = np.zeros((0, 3))
NO_BOXES = np.zeros((0, 5))
DIRECTIONS = np.linspace(0.0, 2 * math.pi, 721)[:-1]


def _ring(centre, distance):
    return np.column_stack([centre[0] + distance * np.cos(DIRECTIONS), centre[1] + distance * np.sin(DIRECTIONS),
                            np.zeros(len(DIRECTIONS))])


def test_a_disc_overlapping_a_round_obstacle_by_half_a_millimetre_is_never_free():
    """Obstacle radius 1 m, footprint disc 0.1 m: a polygon inscribed in either circle (or with fewer
    sides than the factor is for) would miss an overlap of 0.5 mm between its vertices."""
    footprint = Footprint(np.array([[0.0, 0.0, 0.1]]), NO_BOXES, 0.0)
    obstacle = np.array([[2.0, -1.0, 1.0]])
    checker = ShapelyChecker(footprint, obstacle, NO_BOXES, 0.0)
    overlapping, clear = _ring(obstacle[0], 1.1 - 0.0005), _ring(obstacle[0], 1.1 + 0.01)
    assert not any(checker.free(*pose) for pose in overlapping)
    assert all(checker.free(*pose) for pose in clear)
    assert (clearance(footprint, overlapping, obstacle, NO_BOXES) < 0).all()
    assert (clearance(footprint, clear, obstacle, NO_BOXES) > 0).all()


def test_a_box_footprints_rounded_margin_is_never_cut_inside():
    """A box footprint inflated by a 0.5 m margin has rounded corners of 0.5 m: a post overlapping that
    rim by 0.5 mm off a corner is in collision in every direction round the corner."""
    footprint = Footprint(NO_DISCS, np.array([[0.0, 0.0, 1.0, 0.6, 0.0]]), 0.5)
    checker = ShapelyChecker(footprint, np.array([[0.0, 0.0, 0.01]]), NO_BOXES, 0.0)
    corner = np.array([0.5, 0.3])
    angles = np.linspace(0.0, 0.5 * math.pi, 181)     # round the corner at (0.5, 0.3)
    for a in angles:
        post = corner + (0.51 - 0.0005) * np.array([math.cos(a), math.sin(a)])
        assert not checker.free(-post[0], -post[1], 0.0)   # the footprint moved so that the post is there
        post = corner + (0.51 + 0.01) * np.array([math.cos(a), math.sin(a)])
        assert checker.free(-post[0], -post[1], 0.0)


def test_every_obstacle_is_in_the_geometry_and_an_empty_world_is_free_everywhere():
    geometry = obstacles_geometry([1.0, 2.0, 0.5], [[5.0, 0.0, 1.0, 2.0, 0.0]])    # a flat disc, and a box
    assert math.isclose(geometry.area, math.pi * 0.25 + 2.0, rel_tol=2e-3)
    small = Footprint(np.array([[0.0, 0.0, 0.05]]), NO_BOXES, 0.0)
    both = ShapelyChecker(small, np.array([[1.0, 2.0, 0.5]]), np.array([[5.0, 0.0, 1.0, 2.0, 0.0]]), 0.0)
    assert not both.free(1.0, 2.0, 0.0) and not both.free(5.0, 0.0, 0.0) and both.free(3.0, 1.0, 0.0)
    empty = ShapelyChecker(small, NO_DISCS, NO_BOXES, 0.0)
    assert empty.free(0.0, 0.0, 0.0) and empty.free(-7.0, 3.0, 1.0)
