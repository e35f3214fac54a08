"""OpenCV overlays on a rendered frame, placed by projecting world points through the camera.

Every function draws in place on a BGR uint8 image and returns it. Inputs are plain numpy
arrays in world metres — (N, 2) points lie on the ground plane z = 0, (N, 3) points are taken
as given — so a recorder can draw from logged data without the objects that produced it.
``camera`` is anything with ``project(points (N, 3)) -> (pixels (N, 2), in_front (N,))``, such
as ``testbed.recording.camera.Camera``; the render used the same matrices, so the marks sit on the
geometry. Lines are drawn with sub-pixel precision (OpenCV's ``shift``) and anti-aliased; parts
behind the camera are left out.

``draw_overlays`` draws any subset of the items, each switched off by passing None for its data
or False for its flag in ``OverlayStyle``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_SHIFT = 4  # OpenCV fixed-point bits: coordinates are drawn to 1/16 px
_SCALE = 1 << _SHIFT


def _as_xyz(points, z_m=0.0) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim == 1:
        points = points[None, :]
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points must have shape (N, 2) or (N, 3), got {points.shape}")
    if points.shape[1] == 2:
        points = np.c_[points, np.full(len(points), z_m)]
    return points


def _fixed(pixels: np.ndarray) -> np.ndarray:
    """Pixel coordinates → OpenCV's fixed-point integers for ``shift=_SHIFT``."""
    return np.round(pixels * _SCALE).astype(np.int64)


def _visible_runs(pixels: np.ndarray, in_front: np.ndarray) -> list[np.ndarray]:
    """Split a projected polyline into runs of consecutive points in front of the camera."""
    runs, start = [], None
    for i, ok in enumerate(np.append(in_front, False)):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            if i - start >= 2:
                runs.append(pixels[start:i])
            start = None
    return runs


def draw_polyline(image, camera, points, color, thickness=2, closed=False):
    """A world polyline (the reference path), cut where it passes behind the camera."""
    pixels, in_front = camera.project(_as_xyz(points))
    runs = _visible_runs(pixels, in_front)
    if runs:
        cv2.polylines(image, [_fixed(run).reshape(-1, 1, 2) for run in runs],
                      closed and len(runs) == 1 and in_front.all(), color, thickness,
                      cv2.LINE_AA, _SHIFT)
    return image


def draw_marker(image, camera, point, color, size_px=18, thickness=2,
                marker=cv2.MARKER_TILTED_CROSS):
    """One marker at a world point (the virtual leader)."""
    pixels, in_front = camera.project(_as_xyz(point))
    if in_front[0]:
        cv2.drawMarker(image, tuple(int(v) for v in np.round(pixels[0])), color, marker,
                       size_px, thickness, cv2.LINE_AA)
    return image


def draw_points(image, camera, points, color, radius_px=4, thickness=-1):
    """A dot at each world point (filled when ``thickness`` < 0)."""
    pixels, in_front = camera.project(_as_xyz(points))
    for pixel in _fixed(pixels[in_front]):
        cv2.circle(image, tuple(pixel.tolist()), radius_px * _SCALE, color, thickness,
                   cv2.LINE_AA, _SHIFT)
    return image


def draw_segments(image, camera, starts, ends, color, thickness=1):
    """A line from each ``starts[i]`` to ``ends[i]``; segments with an end behind the camera
    are skipped."""
    start_px, start_ok = camera.project(_as_xyz(starts))
    end_px, end_ok = camera.project(_as_xyz(ends))
    if len(start_px) != len(end_px):
        raise ValueError(f"{len(start_px)} segment starts but {len(end_px)} ends")
    ok = start_ok & end_ok
    for a, b in zip(_fixed(start_px[ok]), _fixed(end_px[ok])):
        cv2.line(image, tuple(a.tolist()), tuple(b.tolist()), color, thickness, cv2.LINE_AA,
                 _SHIFT)
    return image


def draw_tracking(image, camera, robot_points, reference_points, robot_color, reference_color,
                  line_color=None, radius_px=4):
    """Each robot, its reference point, and the line between them (the tracking error)."""
    draw_segments(image, camera, robot_points, reference_points, line_color or reference_color)
    draw_points(image, camera, reference_points, reference_color, radius_px, thickness=1)
    return draw_points(image, camera, robot_points, robot_color, radius_px)


def draw_edges(image, camera, points, edges, color, thickness=1):
    """Formation edges: a line for each index pair (i, j) in ``edges`` (E, 2) between
    ``points[i]`` and ``points[j]``."""
    points = _as_xyz(points)
    edges = np.asarray(edges, dtype=int).reshape(-1, 2)
    if edges.size and (edges.min() < 0 or edges.max() >= len(points)):
        raise ValueError(f"edge indices must lie in [0, {len(points)}), got {edges.tolist()}")
    return draw_segments(image, camera, points[edges[:, 0]], points[edges[:, 1]], color,
                         thickness)


def ground_circle(center_xy, radius_m, samples=72, z_m=0.0) -> np.ndarray:
    """(samples, 3) points of a circle of ``radius_m`` around ``center_xy`` on the plane z."""
    angles = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    cx, cy = np.asarray(center_xy, dtype=float)[:2]
    return np.column_stack([cx + radius_m * np.cos(angles), cy + radius_m * np.sin(angles),
                            np.full(samples, z_m)])


def draw_ground_circles(image, camera, centers_xy, radii_m, color, thickness=1, samples=72):
    """Circles of world radius ``radii_m`` (one per centre, or one for all) on the ground plane
    (obstacle activation circles). Each is a sampled world circle projected point by point, so
    perspective turns it into the ellipse it really is."""
    centers = np.asarray(centers_xy, dtype=float).reshape(-1, 2)
    radii = np.broadcast_to(np.asarray(radii_m, dtype=float), (len(centers),))
    for center, radius in zip(centers, radii):
        draw_polyline(image, camera, ground_circle(center, radius, samples), color, thickness,
                      closed=True)
    return image


def draw_text(image, text, origin_px=(10, 24), color=(255, 255, 255), scale=0.6, thickness=1):
    """A line of text at ``origin_px`` (baseline left, pixels) on a dark box, so it reads on
    any background. (An outline drawn thicker would not do: OpenCV's glyph advance grows with
    the stroke thickness, so the outline and the text drift apart.)"""
    x, y = (int(v) for v in origin_px)
    (width, height), baseline = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = 4
    top, bottom = max(y - height - pad, 0), min(y + baseline + pad, image.shape[0])
    left, right = max(x - pad, 0), min(x + width + pad, image.shape[1])
    image[top:bottom, left:right] = image[top:bottom, left:right] // 3
    cv2.putText(image, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, thickness,
                cv2.LINE_AA)
    return image


@dataclass(frozen=True)
class OverlayStyle:
    """Which items ``draw_overlays`` draws, and their BGR colours."""

    reference_path: bool = True
    virtual_leader: bool = True
    tracking: bool = True
    formation_edges: bool = True
    obstacle_circles: bool = True
    text: bool = True
    path_color: tuple = (255, 200, 0)
    leader_color: tuple = (0, 0, 255)
    robot_color: tuple = (0, 255, 0)
    reference_color: tuple = (255, 0, 255)
    edge_color: tuple = (255, 255, 255)
    circle_color: tuple = (0, 165, 255)
    text_color: tuple = (255, 255, 255)


def draw_overlays(image, camera, *, reference_path=None, virtual_leader=None, robot_xy=None,
                  reference_xy=None, formation_edges=None, obstacle_xy=None,
                  obstacle_radius_m=None, text=None, style=OverlayStyle()):
    """Draw one frame's overlays; an item is drawn when its data is given and its style flag
    is on. ``formation_edges`` are index pairs into ``reference_xy`` (the virtual vehicles,
    whose distances the formation constrains)."""
    if style.obstacle_circles and obstacle_xy is not None and obstacle_radius_m is not None:
        draw_ground_circles(image, camera, obstacle_xy, obstacle_radius_m, style.circle_color)
    if style.reference_path and reference_path is not None:
        draw_polyline(image, camera, reference_path, style.path_color)
    if style.formation_edges and formation_edges is not None and reference_xy is not None:
        draw_edges(image, camera, reference_xy, formation_edges, style.edge_color)
    if style.tracking and robot_xy is not None and reference_xy is not None:
        draw_tracking(image, camera, robot_xy, reference_xy, style.robot_color,
                      style.reference_color)
    if style.virtual_leader and virtual_leader is not None:
        draw_marker(image, camera, virtual_leader, style.leader_color)
    if style.text and text is not None:
        draw_text(image, text, color=style.text_color)
    return image
