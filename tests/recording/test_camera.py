"""Camera: matrices agree with PyBullet, projection lands on rendered geometry, follow smoothing."""

import math

import cv2
import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from testbed.recording import camera as camera_module
from testbed.recording import overlay
from testbed.recording.camera import Camera, FollowSmoother, Renderer

SPHERES = {  # world centre (m) → BGR colour of a small sphere
    (0.0, 0.0, 0.05): (0, 0, 255),
    (0.6, 0.3, 0.05): (0, 255, 0),
    (-0.5, 0.4, 0.25): (255, 0, 0),
    (0.3, -0.5, 0.15): (0, 255, 255),
}
SPHERE_RADIUS_M = 0.05


def _sphere_scene(choice):
    client = BulletClient(pybullet.DIRECT)
    try:
        renderer = Renderer(client, choice)  # before any body, as the EGL plugin needs
    except RuntimeError as error:  # a machine without libEGL
        client.disconnect()
        pytest.skip(str(error))
    ground = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[3, 3, 0.005],
                                      rgbaColor=[0.5, 0.5, 0.5, 1])
    client.createMultiBody(0, -1, ground, [0, 0, -0.005])
    for centre, bgr in SPHERES.items():
        rgba = [bgr[2] / 255, bgr[1] / 255, bgr[0] / 255, 1]
        shape = client.createVisualShape(pybullet.GEOM_SPHERE, radius=SPHERE_RADIUS_M,
                                         rgbaColor=rgba)
        client.createMultiBody(0, -1, shape, centre)
    return client, renderer


def _blob_centroid(image, bgr):
    """Centroid (column, row) of the saturated pixels of the hue of ``bgr``.

    Hue, not brightness: the shaded underside of a sphere is darker but keeps its hue.
    """
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(int)
    hue = int(cv2.cvtColor(np.uint8([[bgr]]), cv2.COLOR_BGR2HSV)[0, 0, 0])
    hue_error = np.abs((hsv[..., 0] - hue + 90) % 180 - 90)
    rows, cols = np.nonzero((hue_error < 10) & (hsv[..., 1] > 120) & (hsv[..., 2] > 40))
    assert len(rows) > 20, f"no blob of colour {bgr} in the image"
    return np.array([cols.mean(), rows.mean()])


@pytest.mark.parametrize("eye, target, up", [
    ((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ((-2.5, 0.3, 1.2), (0.4, -0.1, 0.2), (0.0, 0.0, 1.0)),
    ((0.5, 0.5, 4.0), (0.5, 0.5, 0.0), (0.0, 1.0, 0.0)),
])
def test_matrices_match_pybullet(eye, target, up):
    camera = Camera.fixed(eye, target, up=up, width_px=320, height_px=200, fov_deg=50,
                          near_m=0.1, far_m=20)
    np.testing.assert_allclose(camera.view_matrix, pybullet.computeViewMatrix(eye, target, up),
                               atol=1e-6)
    np.testing.assert_allclose(camera.projection_matrix,
                               pybullet.computeProjectionMatrixFOV(50, 320 / 200, 0.1, 20),
                               rtol=1e-6, atol=1e-6)


def test_straight_down_projection_follows_pinhole_geometry():
    height_m = 3.0
    camera = Camera.fixed((1.0, 2.0, height_m), (1.0, 2.0, 0.0), up=(0.0, 1.0, 0.0),
                          width_px=640, height_px=480, fov_deg=60)
    centre = np.array([(640 - 1) / 2, (480 - 1) / 2])
    focal_px = 240 / math.tan(math.radians(30))
    points = [(1.0, 2.0, 0.0), (1.5, 2.0, 0.0), (1.0, 1.7, 0.0), (1.2, 2.1, 1.0)]
    pixels, in_front = camera.project(points)
    assert in_front.all()
    np.testing.assert_allclose(pixels[0], centre, atol=1e-9)
    np.testing.assert_allclose(pixels[1], centre + [focal_px * 0.5 / height_m, 0], atol=1e-9)
    np.testing.assert_allclose(pixels[2], centre + [0, focal_px * 0.3 / height_m], atol=1e-9)
    np.testing.assert_allclose(pixels[3], centre + focal_px / 2.0 * np.array([0.2, -0.1]),
                               atol=1e-9)


def test_points_behind_the_camera_are_masked():
    camera = Camera.fixed((0, 0, 1), (1, 0, 1))
    pixels, in_front = camera.project([(2, 0, 1), (-2, 0, 1), (0, 5, 1)])
    assert in_front.tolist() == [True, False, False]
    assert np.isfinite(pixels[0]).all() and np.isnan(pixels[1:]).all()


@pytest.mark.parametrize("choice", ["tiny", "egl"])
def test_projected_sphere_centres_lie_on_rendered_blobs(choice):
    client, renderer = _sphere_scene(choice)
    try:
        assert renderer.kind == choice
        camera = Camera.fixed((1.6, -2.2, 2.0), (0.1, 0.0, 0.0), width_px=480, height_px=360,
                              fov_deg=45)
        image = renderer.render(camera)
        assert image.shape == (360, 480, 3) and image.dtype == np.uint8
        pixels, in_front = camera.project(list(SPHERES))
        assert in_front.all()
        for pixel, bgr in zip(pixels, SPHERES.values()):
            np.testing.assert_allclose(_blob_centroid(image, bgr), pixel, atol=2.0)
    finally:
        renderer.close()
        client.disconnect()


def test_egl_refuses_a_client_that_already_has_bodies_and_auto_falls_back():
    client = BulletClient(pybullet.DIRECT)
    try:
        client.createMultiBody(0, -1, client.createVisualShape(pybullet.GEOM_SPHERE, radius=0.1))
        with pytest.raises(RuntimeError, match="before loading bodies"):
            Renderer(client, "egl")
        renderer = Renderer(client, "auto")
        assert renderer.kind == "tiny" and "before loading bodies" in renderer.note
    finally:
        client.disconnect()


def test_auto_falls_back_to_tiny_when_the_plugin_does_not_load(monkeypatch):
    monkeypatch.setattr(camera_module, "egl_plugin_path", lambda: "/nonexistent/eglRenderer.so")
    client = BulletClient(pybullet.DIRECT)
    try:
        renderer = Renderer(client, "auto")
        assert renderer.kind == "tiny" and "loadPlugin" in renderer.note
        with pytest.raises(RuntimeError, match="EGL renderer unavailable"):
            Renderer(client, "egl")
    finally:
        client.disconnect()


def test_unknown_renderer_is_refused():
    with pytest.raises(ValueError, match="auto, tiny, egl"):
        Renderer(object(), "vulkan")


def test_top_view_fits_the_box_with_margin_on_the_binding_side():
    bbox = (-1.0, -0.5, 3.0, 1.5)  # 4 m × 2 m: wider than the 4:3 image, so x binds
    camera = Camera.top(bbox, margin=0.1, width_px=640, height_px=480)
    corners = [(x, y, 0.0) for x in (bbox[0], bbox[2]) for y in (bbox[1], bbox[3])]
    pixels, _ = camera.project(corners)
    assert (pixels[:, 0] > 0).all() and (pixels[:, 0] < 639).all()
    assert (pixels[:, 1] > 0).all() and (pixels[:, 1] < 479).all()
    grown = [(1.0 + s * 2.2, 0.5, 0.0) for s in (-1, 1)]  # x half-extent × (1 + margin)
    edge_pixels, _ = camera.project(grown)
    np.testing.assert_allclose(edge_pixels[:, 0], [-0.5, 639.5], atol=1e-6)
    left, right = pixels[:, 0].min(), pixels[:, 0].max()
    top, bottom = pixels[:, 1].min(), pixels[:, 1].max()
    assert right > left and bottom > top  # +x right and +y up in the image
    above, _ = camera.project([(1.0, 1.0, 0.0)])
    assert above[0, 1] < 239.5


def test_follow_camera_keeps_the_target_at_the_image_centre():
    camera = Camera.follow((1.0, 2.0, 0.1), distance_m=3.0, azimuth_deg=-90, elevation_deg=30)
    np.testing.assert_allclose(camera.eye, (1.0, 2.0 - 3.0 * math.cos(math.radians(30)),
                                            0.1 + 1.5), atol=1e-9)
    moved = camera.moved_to((4.0, -1.0, 0.1))
    pixels, _ = moved.project([moved.target])
    np.testing.assert_allclose(pixels[0], [319.5, 239.5], atol=1e-9)
    np.testing.assert_allclose(np.subtract(moved.eye, moved.target),
                               np.subtract(camera.eye, camera.target), atol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(fov_deg=180), "fov_deg"), (dict(near_m=0.0), "near_m"), (dict(width_px=0), "width_px"),
    (dict(up=(0, 0, 1), eye=(0, 0, 3)), "parallel"),
])
def test_bad_camera_fields_are_named(kwargs, field):
    args = dict(eye=(1, 1, 1), target=(0, 0, 0)) | kwargs
    with pytest.raises(ValueError, match=field):
        Camera.fixed(**args)


def test_follow_smoother_converges_to_a_stationary_target():
    tau, dt = 0.5, 0.05
    smoother = FollowSmoother(time_constant_s=tau)
    np.testing.assert_array_equal(smoother.update([0.0, 0.0, 0.0], dt_s=dt), [0.0, 0.0, 0.0])
    target = np.array([1.0, -2.0, 0.5])
    errors = [np.linalg.norm(target - smoother.update(target, dt_s=dt)) for _ in range(200)]
    # once the target is still, each frame leaves exactly exp(-dt/tau) of the error
    np.testing.assert_allclose(np.divide(errors[2:50], errors[1:49]), math.exp(-dt / tau),
                               rtol=1e-9)
    assert errors[0] < np.linalg.norm(target)  # no overshoot on the jump
    assert errors[-1] < 1e-6


@pytest.mark.parametrize("dt_s", [1 / 30, 1 / 7])
def test_follow_smoother_lags_a_moving_target_by_its_time_constant(dt_s):
    tau, velocity = 0.4, np.array([0.3, -0.2])
    smoother = FollowSmoother(time_constant_s=tau)
    times = np.arange(0.0, 6.0, dt_s)
    for t in times:
        value = smoother.update(velocity * t, dt_s=dt_s)
    np.testing.assert_allclose(value, velocity * (times[-1] - tau), atol=1e-6)


def test_ground_circle_overlay_has_the_projected_world_radius():
    height_m, radius_m, center = 4.0, 0.8, (0.7, -0.3)
    camera = Camera.fixed((0.0, 0.0, height_m), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    image = np.zeros((480, 640, 3), np.uint8)
    overlay.draw_ground_circles(image, camera, [center], radius_m, (255, 255, 255))
    rows, cols = np.nonzero(image[..., 0] > 128)
    centre_px, _ = camera.project([(*center, 0.0)])
    distance = np.hypot(cols - centre_px[0, 0], rows - centre_px[0, 1])
    expected_px = camera.focal_px * radius_m / height_m  # 83.1 px
    assert len(distance) > 400  # the whole circle, not a few samples
    assert np.median(distance) == pytest.approx(expected_px, abs=0.5)
    assert np.abs(distance - expected_px).max() < 1.5


def test_overlay_items_are_drawn_only_when_given_and_switched_on():
    camera = Camera.top((-2, -2, 2, 2))
    data = dict(reference_path=[(-1.5, -1.5), (0, 0), (1.5, 1.0)], virtual_leader=(0.2, 0.1),
                robot_xy=[(0.5, 0.0), (-0.5, 0.0), (0.0, 0.6)],
                reference_xy=[(0.6, 0.1), (-0.4, 0.1), (0.1, 0.7)],
                formation_edges=[(0, 1), (1, 2), (2, 0)], obstacle_xy=[(1.0, -1.0)],
                obstacle_radius_m=0.4, text="t = 1.00 s")
    everything = overlay.draw_overlays(np.zeros((480, 640, 3), np.uint8), camera, **data)
    nothing = overlay.draw_overlays(
        np.zeros((480, 640, 3), np.uint8), camera, **data,
        style=overlay.OverlayStyle(reference_path=False, virtual_leader=False, tracking=False,
                                   formation_edges=False, obstacle_circles=False, text=False))
    assert everything.any() and not nothing.any()
    leader_only = overlay.draw_overlays(np.zeros((480, 640, 3), np.uint8), camera,
                                        virtual_leader=data["virtual_leader"])
    leader_px, _ = camera.project([(0.2, 0.1, 0.0)])
    rows, cols = np.nonzero(leader_only.any(axis=2))
    np.testing.assert_allclose([cols.mean(), rows.mean()], leader_px[0], atol=1.0)


def test_polyline_is_cut_where_it_passes_behind_the_camera():
    camera = Camera.fixed((0.0, 0.0, 0.5), (1.0, 0.0, 0.5))
    image = np.zeros((480, 640, 3), np.uint8)
    path = [(3.0, -1.0, 0.0), (3.0, 1.0, 0.0), (-3.0, 1.0, 0.0), (-3.0, -1.0, 0.0)]
    overlay.draw_polyline(image, camera, path, (255, 255, 255), thickness=1)  # first leg only
    rows, cols = np.nonzero(image[..., 0])
    ends, _ = camera.project(path[:2])
    assert cols.min() >= ends[:, 0].min() - 2 and cols.max() <= ends[:, 0].max() + 2
    assert np.ptp(rows) <= 4  # one horizontal leg, nothing drawn from the points behind


def test_edges_with_bad_indices_are_refused():
    with pytest.raises(ValueError, match="edge indices"):
        overlay.draw_edges(np.zeros((10, 10, 3), np.uint8), Camera.top((0, 0, 1, 1)),
                           [(0, 0), (1, 1)], [(0, 2)], (255, 255, 255))
