"""The footprint the planner moves: the robots' discs at their formation slots and the payload's box.

A rigid formation with its payload is one body (the closed chain of robots and plate); in the
formation frame (x ahead along the path, y to the left, origin at the virtual leader) it is a
set of discs and at most one box. ``margin`` inflates every part: a pose is collision-free when
every part's signed distance to every obstacle is at least ``margin``.

Two checkers, on purpose independent: ``clearance`` (numpy, ``controllers.geometry``) is the
verifier of finished paths and of the tests; ``ShapelyChecker`` (shapely polygons, prepared) is
the planner's state-validity test. The planner's check adds a slack for the discretization of
its motion checks and for shapely's polygonal circles, so a path it accepts passes the verifier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.geometry import box_box_distance, box_corners, disc_box_distance, disc_disc_distance

QUAD_SEGMENTS = 16   # shapely segments per quarter circle


@dataclass(frozen=True)
class Footprint:
    """discs (n, 3): x, y, radius in the formation frame, m; boxes (b, 5): x, y, length_x,
    length_y, yaw rad in the formation frame; margin m."""

    discs: np.ndarray
    boxes: np.ndarray
    margin: float

    @property
    def reach_m(self) -> float:
        """Farthest point of the (uninflated) footprint from the frame origin, m."""
        far = [np.hypot(self.discs[:, 0], self.discs[:, 1]) + self.discs[:, 2]] if len(self.discs) else []
        if len(self.boxes):
            far.append(np.hypot(*box_corners(self.boxes).reshape(-1, 2).T))
        return float(np.max(np.concatenate(far))) if far else 0.0

    def placed(self, poses) -> tuple[np.ndarray, np.ndarray]:
        """World discs (N, n, 3) and boxes (N, b, 5) for formation poses (N, 3) x, y, heading rad."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])

        def move(xy):
            x, y = xy[..., 0], xy[..., 1]
            return np.stack([poses[:, None, 0] + c[:, None] * x - s[:, None] * y,
                             poses[:, None, 1] + s[:, None] * x + c[:, None] * y], axis=-1)

        discs = np.concatenate([move(self.discs[None, :, :2]), np.broadcast_to(self.discs[None, :, 2:3],
                                (len(poses), len(self.discs), 1))], axis=-1)
        boxes = np.concatenate([move(self.boxes[None, :, :2]),
                                np.broadcast_to(self.boxes[None, :, 2:4], (len(poses), len(self.boxes), 2)),
                                self.boxes[None, :, 4:5] + poses[:, None, 2:3]], axis=-1)
        return discs, boxes


def clearance(footprint: Footprint, poses, obstacle_discs, obstacle_boxes) -> np.ndarray:
    """(N,) least signed distance from any footprint part to any obstacle minus the margin, m,
    for formation poses (N, 3); ≥ 0 means the inflated footprint is collision-free there."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    ob_d = np.asarray(obstacle_discs, dtype=float).reshape(-1, 3)
    ob_b = np.asarray(obstacle_boxes, dtype=float).reshape(-1, 5)
    discs, boxes = footprint.placed(poses)
    n = len(poses)
    parts = []
    flat_d, flat_b = discs.reshape(-1, 3), boxes.reshape(-1, 5)
    if len(flat_d):
        if len(ob_d):
            parts.append(disc_disc_distance(flat_d, ob_d).reshape(n, -1))
        if len(ob_b):
            parts.append(disc_box_distance(flat_d, ob_b).reshape(n, -1))
    if len(flat_b):
        if len(ob_d):
            parts.append(disc_box_distance(ob_d, flat_b).T.reshape(n, -1))
        if len(ob_b):
            parts.append(box_box_distance(flat_b, ob_b).reshape(n, -1))
    if not parts:
        return np.full(n, np.inf)
    return np.concatenate(parts, axis=1).min(axis=1) - footprint.margin


def _box_polygon(b):
    from shapely import affinity
    from shapely.geometry import box as shapely_box

    x, y, lx, ly, yaw = (float(v) for v in b)
    return affinity.translate(affinity.rotate(shapely_box(-0.5 * lx, -0.5 * ly, 0.5 * lx, 0.5 * ly), yaw,
                                              use_radians=True, origin=(0, 0)), x, y)


CIRCUMSCRIBE = 1.0 / np.cos(np.pi / (4 * QUAD_SEGMENTS))   # radius factor: the polygon then contains the circle


def obstacles_geometry(obstacle_discs, obstacle_boxes):
    """One shapely geometry: every obstacle as a polygon, circles by polygons that contain them."""
    from shapely.geometry import Point
    from shapely.ops import unary_union

    shapes = [Point(x, y).buffer(r * CIRCUMSCRIBE, quad_segs=QUAD_SEGMENTS)
              for x, y, r in np.reshape(obstacle_discs, (-1, 3))]
    shapes += [_box_polygon(b) for b in np.reshape(obstacle_boxes, (-1, 5))]
    return unary_union(shapes)


class ShapelyChecker:
    """The planner's validity test: does the footprint, inflated by margin + slack, at a pose miss
    every obstacle? Circles are polygons that contain the true circles, so the test errs on the safe side."""

    def __init__(self, footprint: Footprint, obstacle_discs, obstacle_boxes, slack_m: float):
        from shapely import prepared
        from shapely.affinity import affine_transform
        from shapely.geometry import Point
        from shapely.ops import unary_union

        self._affine = affine_transform
        grow = footprint.margin + slack_m
        parts = [Point(x, y).buffer((r + grow) * CIRCUMSCRIBE, quad_segs=QUAD_SEGMENTS)
                 for x, y, r in footprint.discs]
        parts += [_box_polygon(b).buffer(grow * CIRCUMSCRIBE, quad_segs=QUAD_SEGMENTS) for b in footprint.boxes]
        self.body = unary_union(parts)
        world = obstacles_geometry(obstacle_discs, obstacle_boxes)
        self.empty = world.is_empty
        self.obstacles = prepared.prep(world)

    def free(self, x: float, y: float, heading_rad: float) -> bool:
        if self.empty:
            return True
        c, s = np.cos(heading_rad), np.sin(heading_rad)
        placed = self._affine(self.body, (c, -s, s, c, x, y))
        return not self.obstacles.intersects(placed)
