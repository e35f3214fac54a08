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

One module (a little over 500 lines): many short drawing functions sharing the projection
helpers (``_as_xyz``, ``_visible_runs``) and the colour constants; the frame renderer
(``testbed.recording.frames``) composes them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

_SHIFT = 4  # OpenCV fixed-point bits: coordinates are drawn to 1/16 px
_SCALE = 1 << _SHIFT


@functools.lru_cache(maxsize=4096)
def _text_size(text, font, scale, thickness):
    """``cv2.getTextSize``, remembered: a frame measures the same legend and label texts again."""
    return cv2.getTextSize(text, font, scale, thickness)


def _as_xyz(points, z_m=0.0) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim == 1:
        points = points[None, :]
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points must have shape (N, 2) or (N, 3), got {points.shape}")
    if points.shape[1] == 2:
        xyz = np.full((len(points), 3), float(z_m))
        xyz[:, :2] = points
        return xyz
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
    """Each robot, its reference point, and the line between them (the tracking error).
    ``robot_color`` is one colour, or a list of one per robot."""
    draw_segments(image, camera, robot_points, reference_points, line_color or reference_color)
    draw_points(image, camera, reference_points, reference_color, radius_px, thickness=1)
    if isinstance(robot_color, list):
        pixels, in_front = camera.project(_as_xyz(robot_points))
        for pixel, ok, colour in zip(_fixed(np.nan_to_num(pixels)), in_front, robot_color):
            if ok:
                cv2.circle(image, tuple(pixel.tolist()), radius_px * _SCALE, colour, -1, cv2.LINE_AA, _SHIFT)
        return image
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


def text_box(text, origin_px, scale=0.6, thickness=1) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1): the dark box ``draw_text`` puts behind ``text`` (before the frame clips it)."""
    x, y = (int(v) for v in origin_px)
    (width, height), baseline = _text_size(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    return x - 4, y - height - 4, x + width + 4, y + baseline + 4


def draw_text(image, text, origin_px=(10, 24), color=(255, 255, 255), scale=0.6, thickness=1):
    """A line of text at ``origin_px`` (baseline left, pixels) on a dark box, so it reads on
    any background. (An outline drawn thicker would not do: OpenCV's glyph advance grows with
    the stroke thickness, so the outline and the text drift apart.)"""
    x, y = (int(v) for v in origin_px)
    (width, height), baseline = _text_size(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = 4
    top, bottom = max(y - height - pad, 0), min(y + baseline + pad, image.shape[0])
    left, right = max(x - pad, 0), min(x + width + pad, image.shape[1])
    image[top:bottom, left:right] = image[top:bottom, left:right] // 3
    cv2.putText(image, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, thickness,
                cv2.LINE_AA)
    return image


STATUS_SEPARATOR = "   "
FAULT_BGR = (60, 110, 255)     # the status line's fault and safety parts: orange-red, read first
STATUS_MIN_SCALE = 0.3


def _text_width(text, scale) -> int:
    return _text_size(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0]


def status_layout(parts, width_px, scale=0.5, origin_px=(8, 20)) -> list[tuple[str, tuple[int, int], float, tuple]]:
    """Where ``draw_status`` puts each line of a status: the parts (a string, or (string, BGR
    colour)) packed left to right on as many lines as the frame's ``width_px`` needs, a part
    never split across lines unless it is wider than the frame on its own (then at spaces, and
    the font shrunk down to ``STATUS_MIN_SCALE`` first). Returns (text, baseline-left origin,
    scale, colour) for every run of parts drawn; each run fits in [origin x, width_px − 4)."""
    x0, y0 = (int(v) for v in origin_px)
    room = max(width_px - x0 - 4, 1)   # draw_text's box reaches 4 px right of the text
    parts = [(p, (255, 255, 255)) if isinstance(p, str) else (str(p[0]), tuple(p[1])) for p in parts if p]
    widest = max((_text_width(text, scale) for text, _ in parts), default=0)
    if widest > room:
        scale = max(STATUS_MIN_SCALE, scale * room / widest)
    pieces = []   # parts wider than the frame even at the smallest scale: split at spaces
    for text, colour in parts:
        words, current = text.split(" "), ""
        for word in words:
            trial = f"{current} {word}" if current else word
            if current and _text_width(trial, scale) > room:
                pieces.append((current, colour))
                current = word
            else:
                current = trial
        pieces.append((current, colour))
    (_, height), baseline = _text_size("Ay", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    line_h = height + baseline + 8
    runs, x, line = [], x0, 0
    gap = _text_width(STATUS_SEPARATOR, scale)
    for text, colour in pieces:
        width = _text_width(text, scale)
        if x > x0 and x + gap + width > x0 + room:
            x, line = x0, line + 1
        elif x > x0:
            x += gap
        runs.append((text, (x, y0 + line * line_h), scale, colour))
        x += width
    return runs


def draw_status(image, parts, scale=0.5, origin_px=(8, 20), width_px=None) -> int:
    """The status line (``status_layout`` for ``width_px``, default the image's width), wrapped
    so no part is cut at the frame's edge, each line on a dark box; returns the row just below
    it (where overlays in the top corners may start)."""
    runs = status_layout(parts, image.shape[1] if width_px is None else width_px, scale, origin_px)
    bottom = 0
    for line_y in sorted({origin[1] for _, origin, _, _ in runs}):
        on_line = [r for r in runs if r[1][1] == line_y]
        text_scale = on_line[0][2]
        (_, height), baseline = _text_size("Ay", cv2.FONT_HERSHEY_SIMPLEX, text_scale, 1)
        left, right = max(on_line[0][1][0] - 4, 0), min(on_line[-1][1][0] + _text_width(on_line[-1][0], text_scale) + 4,
                                                        image.shape[1])
        top, low = max(line_y - height - 4, 0), min(line_y + baseline + 4, image.shape[0])
        image[top:low, left:right] = image[top:low, left:right] // 3
        for text, origin, text_scale, colour in on_line:
            cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, text_scale, colour, 1, cv2.LINE_AA)
        bottom = max(bottom, low)
    return bottom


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
    goal_color: tuple = (60, 200, 60)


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


def draw_goal_region(image, camera, center_xy, radius_m, color, alpha=0.35):
    """The payload's goal region: a disc of ``radius_m`` on the ground, filled translucent, with
    a solid rim."""
    pixels, in_front = camera.project(ground_circle(center_xy, radius_m, 72))
    if not in_front.all():
        return image
    polygon = _fixed(pixels).reshape(-1, 1, 2)
    # blended in the disc's bounding box only: outside the fill, blending a pixel with itself keeps it
    height, width = image.shape[:2]
    x0, y0 = (max(int(v), 0) for v in np.floor(pixels.min(axis=0)) - 2)
    x1, y1 = min(int(np.ceil(pixels[:, 0].max())) + 3, width), min(int(np.ceil(pixels[:, 1].max())) + 3, height)
    if x1 > x0 and y1 > y0:
        roi = image[y0:y1, x0:x1]
        fill = roi.copy()
        cv2.fillPoly(fill, [polygon - np.array([x0, y0]) * _SCALE], color, cv2.LINE_AA, _SHIFT)
        cv2.addWeighted(fill, alpha, roi, 1.0 - alpha, 0.0, dst=roi)
    cv2.polylines(image, [polygon], True, color, 2, cv2.LINE_AA, _SHIFT)
    return image


def _rotation(quaternion) -> np.ndarray:
    x, y, z, w = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


PAYLOAD_BGR = (90, 160, 215)
_BOX_EDGES = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4), (0, 4), (1, 5), (2, 6), (3, 7)]


def draw_payload(image, camera, pose, size_m, keep=None, color=PAYLOAD_BGR, alpha=0.3):
    """A box (pose (7,) position and quaternion x, y, z, w; full extents ``size_m``) drawn
    translucent — its silhouette filled with ``alpha`` — with its top edges solid and the others
    thin, so what is under it shows through. ``keep``: a (H, W) bool mask of pixels left as they
    are (bodies in front of the box). Returns the (H, W) bool mask of the silhouette."""
    half = 0.5 * np.asarray(size_m, dtype=float)
    signs = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)], dtype=float)
    corners = np.asarray(pose[:3], dtype=float) + (signs * half) @ _rotation(pose[3:]).T
    pixels, in_front = camera.project(corners)
    mask = np.zeros(image.shape[:2], np.uint8)
    if not in_front.all():
        return mask.astype(bool)
    hull = cv2.convexHull(_fixed(pixels).astype(np.int32).reshape(-1, 1, 2))
    cv2.fillConvexPoly(mask, hull, 1, cv2.LINE_8, _SHIFT)
    silhouette = mask.view(bool)
    if keep is not None:
        silhouette &= ~keep
    # tint within the hull's bounding box only (boolean fancy indexing over the frame cost more
    # than the rest of the frame's overlays), a pixel wider each side than the filled pixels can
    # reach: the tint is copied only where the mask is set (a scan of the mask cost as much)
    low, high = hull.reshape(-1, 2).min(axis=0) // _SCALE - 1, hull.reshape(-1, 2).max(axis=0) // _SCALE + 2
    x, y = max(int(low[0]), 0), max(int(low[1]), 0)
    w, h = min(int(high[0]), image.shape[1]) - x, min(int(high[1]), image.shape[0]) - y
    if w > 0 and h > 0:
        roi, inside = image[y:y + h, x:x + w], mask[y:y + h, x:x + w]
        tinted = cv2.addWeighted(roi, 1.0 - alpha, np.full_like(roi, color), alpha, 0.0)
        cv2.copyTo(tinted, inside, roi)
    top = corners[:, 2] > np.asarray(pose[2])
    fixed = _fixed(pixels)
    for a, b in _BOX_EDGES:
        solid = top[a] and top[b]
        cv2.line(image, tuple(fixed[a].tolist()), tuple(fixed[b].tolist()),
                 tuple(int(0.6 * c) for c in color) if solid else color, 2 if solid else 1, cv2.LINE_AA, _SHIFT)
    return silhouette


# robot colours, BGR: the first six the earlier ones, the rest chosen greedily for the largest
# smallest CIELAB distance to the others and to the ground, grid, sky, plate, obstacle and overlay
# colours (tests/recording/test_robot_marks.py holds the distances)
ROBOT_BGR = ((200, 110, 30), (40, 40, 210), (60, 160, 40), (160, 50, 160), (20, 140, 230), (170, 160, 20),
             (255, 0, 0), (0, 225, 195), (180, 150, 255), (0, 75, 90), (60, 30, 120), (135, 0, 255),
             (210, 60, 0), (195, 240, 0), (135, 210, 195), (0, 240, 0))


def relative_luminance(bgr) -> float:
    """WCAG 2 relative luminance of an sRGB colour given as BGR 0–255."""
    channels = np.asarray(bgr, dtype=float)[::-1] / 255.0
    linear = np.where(channels <= 0.03928, channels / 12.92, ((channels + 0.055) / 1.055) ** 2.4)
    return float(linear @ [0.2126, 0.7152, 0.0722])


def contrast_ratio(a_bgr, b_bgr) -> float:
    """WCAG 2 contrast ratio (1–21) of two colours."""
    la, lb = sorted((relative_luminance(a_bgr), relative_luminance(b_bgr)), reverse=True)
    return (la + 0.05) / (lb + 0.05)


def label_text_bgr(fill_bgr) -> tuple[int, int, int]:
    """Black or white, whichever reads better on ``fill_bgr``."""
    return _label_text_bgr(tuple(int(c) for c in fill_bgr))


@functools.lru_cache(maxsize=256)
def _label_text_bgr(fill_bgr: tuple) -> tuple[int, int, int]:   # the same few colours every frame
    black, white = (0, 0, 0), (255, 255, 255)
    return black if contrast_ratio(black, fill_bgr) >= contrast_ratio(white, fill_bgr) else white


@functools.lru_cache(maxsize=16)
def _rim(radius_m: float) -> np.ndarray:
    """(12, 2) points on a circle of ``radius_m`` about the origin (``robot_boxes``'s rim)."""
    angles = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    rim = np.column_stack([np.cos(angles), np.sin(angles)]) * radius_m
    rim.flags.writeable = False
    return rim


def robot_boxes(camera, robot_xy, radius_m, height_m=0.0) -> np.ndarray:
    """(N, 4) pixel boxes (x0, y0, x1, y1) around each robot's cylinder (rim from the ground to
    ``height_m``); NaN rows for robots behind the camera."""
    rim = _rim(float(radius_m))
    xy = np.asarray(robot_xy, dtype=float).reshape(-1, 2)
    points = (xy[:, None, :] + rim[None]).reshape(-1, 2)
    ring = np.zeros((2 * len(points), 3))   # the rim on the ground, then at height_m
    ring[:len(points), :2] = ring[len(points):, :2] = points
    ring[len(points):, 2] = height_m
    pixels, in_front = camera.project(ring)
    pixels = pixels.reshape(2, len(xy), len(rim), 2).transpose(1, 0, 2, 3).reshape(len(xy), -1, 2)
    ok = in_front.reshape(2, len(xy), len(rim)).all(axis=(0, 2))
    boxes = np.full((len(xy), 4), np.nan)
    boxes[ok] = np.concatenate([pixels[ok].min(axis=1), pixels[ok].max(axis=1)], axis=1)
    return boxes


def _overlap(boxes, others) -> np.ndarray:
    """(K,) the area of each of ``boxes`` (K, 4) covered by ``others`` (N, 4), summed over them."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    if not len(others):
        return np.zeros(len(boxes))
    others = np.asarray(others, dtype=float)
    w = np.minimum(boxes[:, None, 2], others[None, :, 2]) - np.maximum(boxes[:, None, 0], others[None, :, 0])
    h = np.minimum(boxes[:, None, 3], others[None, :, 3]) - np.maximum(boxes[:, None, 1], others[None, :, 1])
    return np.nansum(np.maximum(w, 0.0) * np.maximum(h, 0.0), axis=1)


def heading_boxes(camera, robot_pose, radius_m, height_m=0.0) -> np.ndarray:
    """(N, 4) pixel boxes around each robot's heading mark (``draw_headings``'s stroke, its
    outline included); NaN rows where an end is behind the camera."""
    pose = np.asarray(robot_pose, dtype=float).reshape(-1, 3)
    centre, ahead = heading_ends(pose, radius_m, height_m)
    (a, a_ok), (b, b_ok) = camera.project(centre), camera.project(ahead)
    boxes = np.concatenate([np.minimum(a, b) - 2.0, np.maximum(a, b) + 2.0], axis=1)
    boxes[~(a_ok & b_ok)] = np.nan
    return boxes


def robot_label_boxes(camera, robot_xy, radius_m, scale=0.5, height_m=0.0, frame_shape=(480, 640),
                      heading_rad=None) -> list:
    """Where each robot's index label goes: (text, baseline-left origin, box (x0, y0, x1, y1))
    beside its silhouette — right of it, else left, above, below or at a corner, the first
    place that covers no robot, no heading mark (with ``heading_rad``, (N,)) and no label placed
    before and lies in the frame (else the one covering least) — or None for a robot behind the
    camera."""
    boxes = robot_boxes(camera, robot_xy, radius_m, height_m)
    finite = boxes[np.isfinite(boxes).all(axis=1)]
    if heading_rad is not None:
        pose = np.column_stack([np.asarray(robot_xy, dtype=float).reshape(-1, 2), np.asarray(heading_rad, dtype=float)])
        marks = heading_boxes(camera, pose, radius_m, height_m)
        finite = np.vstack([finite, marks[np.isfinite(marks).all(axis=1)]])
    height, width = frame_shape[:2]
    placed, out = [], []
    pad, gap = 3, 3
    for i, b in enumerate(boxes):
        if not np.isfinite(b).all():
            out.append(None)
            continue
        text = str(i)
        (w, h), baseline = _text_size(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        bw, bh = w + 2 * pad, h + baseline + 2 * pad
        cx, cy = 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])
        candidates = np.array([(b[2] + gap, cy - bh / 2), (b[0] - gap - bw, cy - bh / 2),
                               (cx - bw / 2, b[1] - gap - bh), (cx - bw / 2, b[3] + gap), (b[2] + gap, b[1] - bh),
                               (b[0] - gap - bw, b[1] - bh), (b[2] + gap, b[3]), (b[0] - gap - bw, b[3])])
        others = np.vstack([finite, *placed]) if placed else finite
        x, y = candidates.T
        covered = _overlap(np.stack([x, y, x + bw, y + bh], axis=1), others)
        outside = (x < 0) | (y < 0) | (x + bw > width) | (y + bh > height)
        free = np.flatnonzero((covered == 0.0) & ~outside)
        # the first free place, else the one in the frame covering least (the first of equals)
        best = candidates[free[0] if len(free) else np.lexsort((covered, outside))[0]]
        x, y = int(round(best[0])), int(round(best[1]))
        box = (x, y, x + bw, y + bh)
        placed.append(box)
        out.append((text, (x + pad, y + pad + h), box))
    return out


def draw_robot_ids(image, camera, robot_xy, radius_m, colors, scale=0.5, height_m=0.0, heading_rad=None):
    """Each robot's index beside it (``robot_label_boxes``; clear of the heading marks too with
    ``heading_rad``), on a box filled with the robot's colour, in black or white, whichever
    contrasts more."""
    labels = robot_label_boxes(camera, robot_xy, radius_m, scale, height_m, image.shape, heading_rad)
    for label, colour in zip(labels, colors):
        if label is None:
            continue
        text, origin, (x0, y0, x1, y1) = label
        cv2.rectangle(image, (x0, y0), (x1 - 1, y1 - 1), colour, -1)
        cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, label_text_bgr(colour), 1, cv2.LINE_AA)
    return image


HEADING_BGR = (120, 255, 255)   # light yellow


def heading_ends(robot_pose, radius_m, height_m=0.0) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) each robot's centre on its top (at ``height_m``) and (N, 3) 1.6 radii ahead of it
    along its heading: the heading mark's ends."""
    pose = np.asarray(robot_pose, dtype=float).reshape(-1, 3)
    centre = np.full((len(pose), 3), float(height_m))
    centre[:, :2] = pose[:, :2]
    step = np.zeros((len(pose), 3))
    step[:, 0], step[:, 1] = 1.6 * radius_m * np.cos(pose[:, 2]), 1.6 * radius_m * np.sin(pose[:, 2])
    ahead = centre + step
    return centre, ahead


def draw_headings(image, camera, robot_pose, radius_m, height_m=0.0, color=HEADING_BGR):
    """Each robot's heading: a line on its top (at ``height_m``) from its centre to 1.6 radii
    ahead, light on a dark outline so it reads on any chassis colour."""
    centre, ahead = heading_ends(robot_pose, radius_m, height_m)
    draw_segments(image, camera, centre, ahead, (20, 20, 20), thickness=4)
    return draw_segments(image, camera, centre, ahead, color, thickness=2)


LEGEND_CORNERS = ("bottom-left", "bottom-right", "top-right", "top-left")


def legend_box(image_shape, items, scale=0.5, corner="bottom-left", top_margin=34):
    """(x0, y0, width, height) in pixels of the legend ``draw_legend`` draws in ``corner``
    (the top corners start below a status line ``top_margin`` px high)."""
    line_h = int(round(22 * scale / 0.5))
    widths = [_text_size(item[1], cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] for item in items]
    box_w, box_h = max(widths) + 3 * line_h, line_h * len(items) + line_h // 2
    # a scale bar's row is as wide as its bar plus its label
    box_w = max(box_w, max((item[3] + 2 * line_h + 60 for item in items if item[0] == "bar"), default=0))
    height, width = image_shape[:2]
    x0 = 6 if corner.endswith("left") else width - box_w - 6
    y0 = height - box_h - 6 if corner.startswith("bottom") else top_margin
    return x0, y0, box_w, box_h


def draw_legend(image, items, scale=0.5, corner="bottom-left", top_margin=34):
    """A key to the overlays: ``items`` are (symbol, label, colour) with symbol one of
    "leader", "ring", "dot", "disc", "line", "grid", or ("bar", label, colour, length_px) a
    scale bar; drawn in a dark box in ``corner`` (one of ``LEGEND_CORNERS``; the top corners
    start ``top_margin`` px down, below the status line)."""
    if not items:
        return image
    line_h = int(round(22 * scale / 0.5))
    x0, y0, box_w, box_h = legend_box(image.shape, items, scale, corner, top_margin)
    region = image[max(y0, 0):y0 + box_h, x0:x0 + box_w]
    region[:] = region // 3
    for k, (symbol, label, color, *more) in enumerate(items):
        cy = y0 + line_h // 2 + k * line_h + line_h // 4
        cx = x0 + line_h
        r = max(3, line_h // 4)
        if symbol == "bar":
            left, right = x0 + line_h // 2, x0 + line_h // 2 + int(more[0])
            cv2.line(image, (left, cy), (right, cy), color, 3)
            for x in (left, right):
                cv2.line(image, (x, cy - 5), (x, cy + 3), color, 2)
            cv2.putText(image, label, (right + 8, cy + line_h // 4), cv2.FONT_HERSHEY_SIMPLEX, scale,
                        (255, 255, 255), 1, cv2.LINE_AA)
            continue
        if symbol == "leader":
            cv2.drawMarker(image, (cx, cy), color, cv2.MARKER_TILTED_CROSS, 2 * r + 4, 2, cv2.LINE_AA)
        elif symbol == "ring":
            cv2.circle(image, (cx, cy), r, color, 1, cv2.LINE_AA)
        elif symbol == "dot":
            cv2.circle(image, (cx, cy), r, color, -1, cv2.LINE_AA)
        elif symbol == "disc":
            cv2.circle(image, (cx, cy), r + 1, color, -1, cv2.LINE_AA)
        elif symbol == "grid":
            for d in (-r, 0, r):
                cv2.line(image, (cx + d, cy - r), (cx + d, cy + r), color, 1, cv2.LINE_AA)
                cv2.line(image, (cx - r, cy + d), (cx + r, cy + d), color, 1, cv2.LINE_AA)
        else:
            cv2.line(image, (cx - r - 4, cy), (cx + r + 4, cy), color, 2, cv2.LINE_AA)
        cv2.putText(image, label, (cx + 2 * r + 8, cy + line_h // 4), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return image


def scale_bar(camera, width_px) -> tuple[float, int] | None:
    """A round length (0.5, 1, 2, 5 m ...) about a fifth of the image wide and its length in
    pixels, measured on the ground at the image centre (exact for a camera looking straight
    down); None if the centre is not in view."""
    centre = np.asarray(camera.target, dtype=float)
    pixels, ok = camera.project(np.array([centre, centre + [1.0, 0.0, 0.0]]))
    if not ok.all():
        return None
    px_per_m = float(np.hypot(*(pixels[1] - pixels[0])))
    if px_per_m <= 0:
        return None
    want = width_px / 5.0 / px_per_m
    length = min((c * 10.0 ** e for e in range(-2, 4) for c in (1, 2, 5)), key=lambda v: abs(np.log(v / want)))
    return length, int(round(length * px_per_m))
