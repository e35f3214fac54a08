"""Distances from points to round and box obstacles, and between boxes (plain numpy, vectorized).

The tracker's avoidance term (eq. 1) needs, for each robot and obstacle, the distance d from
the robot to the obstacle's surface and the bearing to the obstacle's nearest point; for a
disc that point lies on the line to the centre, for a box it is the clamped point. The
planner's independent checker needs the same for its footprint (discs and a box) against walls.

Conventions: a disc is (x, y, radius) in m; a box is (x, y, length_x, length_y, yaw) with its
full side lengths in m and yaw in rad about +z (``length_x`` along the box's own x axis).
Signed distances are positive outside, negative inside (the depth to the nearest surface point).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Nearest(NamedTuple):
    """For N points and K obstacles: signed distance (N, K) m, nearest surface point (N, K, 2) m,
    and the unit outward normal (N, K, 2) there (the gradient of the signed distance in the point)."""

    distance: np.ndarray
    point: np.ndarray
    normal: np.ndarray


def _points(points) -> np.ndarray:
    return np.asarray(points, dtype=float).reshape(-1, 2)


def disc_distance(points, discs) -> Nearest:
    """Signed distance from each point to each disc's circle. A point at a centre gets normal +x."""
    p = _points(points)
    d = np.asarray(discs, dtype=float).reshape(-1, 3)
    rel = p[:, None, :] - d[None, :, :2]                   # (N, K, 2) centre → point
    centre = np.hypot(rel[..., 0], rel[..., 1])
    safe = np.where(centre > 0, centre, 1.0)
    normal = np.where((centre > 0)[..., None], rel / safe[..., None], np.array([1.0, 0.0]))
    radius = d[None, :, 2]
    return Nearest(centre - radius, d[None, :, :2] + radius[..., None] * normal, normal)


def box_axes(boxes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (K, 2), half extents (K, 2), rotations (K, 2, 2) box frame → world)."""
    b = np.asarray(boxes, dtype=float).reshape(-1, 5)
    c, s = np.cos(b[:, 4]), np.sin(b[:, 4])
    rotation = np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)
    return b[:, :2], 0.5 * b[:, 2:4], rotation


def box_distance(points, boxes) -> Nearest:
    """Signed distance from each point to each box's boundary, nearest boundary point and normal.

    In the box frame a point q outside is nearest to clamp(q, −h, h); a point inside is nearest
    to the face with the least depth h − |q| (ties go to the x faces).
    """
    p = _points(points)
    centre, half, rotation = box_axes(boxes)
    q = np.einsum("kji,nkj->nki", rotation, p[:, None, :] - centre[None])   # (N, K, 2) in box frames
    h = half[None]
    clamped = np.clip(q, -h, h)
    outside_vec = q - clamped
    outside_d = np.hypot(outside_vec[..., 0], outside_vec[..., 1])
    inside = outside_d == 0.0
    depth = h - np.abs(q)                                      # (N, K, 2) ≥ 0 inside
    use_x = depth[..., 0] <= depth[..., 1]
    sign = np.where(q >= 0, 1.0, -1.0)
    face = np.where(use_x[..., None], np.stack([sign[..., 0] * h[..., 0], q[..., 1]], axis=-1),
                    np.stack([q[..., 0], sign[..., 1] * h[..., 1]], axis=-1))
    face_normal = np.where(use_x[..., None], np.stack([sign[..., 0], np.zeros_like(q[..., 0])], axis=-1),
                           np.stack([np.zeros_like(q[..., 1]), sign[..., 1]], axis=-1))
    safe = np.where(inside, 1.0, outside_d)
    local_point = np.where(inside[..., None], face, clamped)
    local_normal = np.where(inside[..., None], face_normal, outside_vec / safe[..., None])
    distance = np.where(inside, -np.minimum(depth[..., 0], depth[..., 1]), outside_d)
    point = np.einsum("kij,nkj->nki", rotation, local_point) + centre[None]
    normal = np.einsum("kij,nkj->nki", rotation, local_normal)
    return Nearest(distance, point, normal)


def box_corners(boxes) -> np.ndarray:
    """(K, 4, 2) corners of each box, counter-clockwise."""
    centre, half, rotation = box_axes(boxes)
    unit = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    local = unit[None] * half[:, None, :]
    return np.einsum("kij,kcj->kci", rotation, local) + centre[:, None, :]


def box_box_distance(a, b) -> np.ndarray:
    """(Na, Nb) signed distance between boxes: the gap when apart, −(penetration depth) when overlapping.

    Two convex polygons apart are closest at a vertex of one and an edge of the other, so the gap
    is the least corner-to-box distance both ways. Overlapping, the least translation that
    separates them lies along one of their edge normals (separating axis theorem): the depth is
    the least overlap of the projections on the four axes.
    """
    corners_a, corners_b = box_corners(a), box_corners(b)
    na, nb = len(corners_a), len(corners_b)
    if not na or not nb:
        return np.zeros((na, nb))
    a_to_b = box_distance(corners_a.reshape(-1, 2), b).distance.reshape(na, 4, nb).min(axis=1)
    b_to_a = box_distance(corners_b.reshape(-1, 2), a).distance.reshape(nb, 4, na).min(axis=1).T
    gap = np.minimum(a_to_b, b_to_a)
    _, _, rot_a = box_axes(a)
    _, _, rot_b = box_axes(b)
    # the four axes of each pair: a's two edge normals and b's (columns of the rotations)
    axes = np.concatenate([np.broadcast_to(rot_a.transpose(0, 2, 1)[:, None], (na, nb, 2, 2)),
                           np.broadcast_to(rot_b.transpose(0, 2, 1)[None, :], (na, nb, 2, 2))], axis=2)
    proj_a = np.einsum("abxj,acj->abxc", axes, corners_a)        # (na, nb, 4 axes, 4 corners)
    proj_b = np.einsum("abxj,bcj->abxc", axes, corners_b)
    overlap = np.minimum(proj_a.max(-1), proj_b.max(-1)) - np.maximum(proj_a.min(-1), proj_b.min(-1))
    depth = overlap.min(axis=-1)
    return np.where(depth > 0, -depth, np.maximum(gap, 0.0))


def disc_box_distance(discs, boxes) -> np.ndarray:
    """(Nd, Nb) signed distance between discs and boxes (the centre's distance minus the radius)."""
    d = np.asarray(discs, dtype=float).reshape(-1, 3)
    return box_distance(d[:, :2], boxes).distance - d[:, 2:3]


def disc_disc_distance(a, b) -> np.ndarray:
    """(Na, Nb) signed distance between discs (centre distance minus both radii)."""
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    return disc_distance(a[:, :2], b).distance - a[:, 2:3]
