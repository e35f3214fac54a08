"""Reference paths: arc-length parameterization, tangent continuity, degenerate input."""

import numpy as np
import pytest

import controllers as C


def paths():
    yield "line", C.straight([0, 0], [3, 4])
    yield "arc", C.arc([1, 1], 2.0, 0.3, -2.0)
    yield "circle", C.circle([0, 0], 1.5)
    yield "polyline", C.polyline([[0, 0], [4, 0], [4, 4], [0, 6], [1, 9]], 0.8)


@pytest.mark.parametrize("name,path", list(paths()), ids=[n for n, _ in paths()])
def test_derivative_is_unit_and_matches_finite_differences(name, path):
    s = np.linspace(1e-3, path.length - 1e-3, 997)
    h = 1e-6
    numeric = (path.position(s + h) - path.position(s - h)) / (2 * h)
    assert np.allclose(np.linalg.norm(path.derivative(s), axis=1), 1.0)
    assert np.allclose(path.derivative(s), numeric, atol=1e-6)
    heading = path.heading(s)
    assert np.allclose(np.column_stack([np.cos(heading), np.sin(heading)]), path.derivative(s))


@pytest.mark.parametrize("name,path", list(paths()), ids=[n for n, _ in paths()])
def test_position_and_heading_are_continuous(name, path):
    s = np.linspace(0, path.length, 20001)
    p = path.position(s)
    step = np.diff(s)[0]
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) <= step * (1 + 1e-9)
    assert np.max(np.abs(np.diff(path.heading(s)))) <= step * 2.0  # |κ| ≤ 1/0.8 here, no jumps


def test_line_arc_and_circle_lengths_and_ends():
    line = C.straight([0, 0], [3, 4])
    assert line.length == pytest.approx(5.0)
    assert np.allclose(line.position(line.length), [3, 4])
    arc = C.arc([0, 0], 2.0, 0.0, np.pi / 2)
    assert arc.length == pytest.approx(np.pi)
    assert np.allclose(arc.position(arc.length), [0, 2])
    assert np.allclose(np.linalg.norm(arc.position(np.linspace(0, arc.length, 50)), axis=1), 2.0)
    circle = C.circle([1, -1], 0.5)
    assert circle.length == pytest.approx(np.pi)
    assert np.allclose(circle.position(0), circle.position(circle.length))


def test_polyline_corners_are_arcs_tangent_to_both_legs():
    r = 0.8
    path = C.polyline([[0, 0], [4, 0], [4, 4]], r)
    # a 90° corner cuts r·tan(45°) = r off each leg and adds a quarter circle
    assert path.length == pytest.approx(4 - r + 4 - r + r * np.pi / 2)
    assert np.allclose(path.position(4 - r), [4 - r, 0])
    assert np.allclose(path.position(4 - r + r * np.pi / 2), [4, r])
    assert np.allclose(path.position(path.length), [4, 4])
    mid = path.position(4 - r + r * np.pi / 4)
    assert np.linalg.norm(mid - np.array([4 - r, r])) == pytest.approx(r)   # on the corner circle
    assert path.curvature(4 - r + 0.1) == pytest.approx(1 / r)


def test_positions_clamp_to_the_ends():
    path = C.straight([0, 0], [1, 0])
    assert np.allclose(path.position([-1.0, 5.0]), [[0, 0], [1, 0]])


@pytest.mark.parametrize("build,match", [
    (lambda: C.polyline([[0, 0]], 0.5), "at least 2 points"),
    (lambda: C.polyline([[0, 0], [1, 0], [1, 0], [2, 2]], 0.5), "points 1 and 2 are the same"),
    (lambda: C.polyline([[0, 0], [1, 0], [1, 1]], 0.0), "corner_radius must be > 0"),
    (lambda: C.polyline([[0, 0], [1, 0], [1, 1]], 5.0), "too large"),
    (lambda: C.polyline([[0, 0], [np.nan, 0]], 0.5), "finite"),
    (lambda: C.polyline([[0, 0], [1, 0], [0, 0]], 0.5), "turns back"),
    (lambda: C.straight([1, 1], [1, 1]), "same point"),
    (lambda: C.arc([0, 0], 0.0, 0.0, 1.0), "radius must be > 0"),
    (lambda: C.circle([0, 0], -1.0), "radius must be > 0"),
    (lambda: C.arc([0, 0], 1.0, 0.0, 0.0), "sweep"),
    (lambda: C.circle([np.inf, 0], 1.0), "finite"),
])
def test_degenerate_paths_raise_clear_errors(build, match):
    with pytest.raises(C.PathError, match=match):
        build()


def test_scalar_path_queries_equal_the_array_queries_bitwise():
    paths = [C.straight([0, 0], [3, 4]), C.arc([1, 1], 2.0, 0.3, -2.0), C.circle([0, 0], 1.5),
             C.polyline([[0, 0], [4, 0], [4, 4], [0, 6], [1, 9]], 0.8)]
    for path in paths:
        s_values = np.concatenate([np.linspace(-1.0, path.length + 1.0, 301), path._s])
        for name in ("position", "heading", "derivative", "curvature"):
            query = getattr(path, name)
            batch = query(s_values)
            for s, expected in zip(s_values, batch):
                got = query(float(s))
                assert np.shape(got) == np.shape(expected)
                assert np.array_equal(got, expected)
        assert np.array_equal(path.position(2), path.position(np.asarray(2.0)))
        # the coordinator's one-lookup frame is the four array queries at once
        for s, point, tangent, heading, curvature in zip(
                s_values, path.position(s_values), path.derivative(s_values), path.heading(s_values),
                path.curvature(s_values)):
            got = path.frame_at(float(s))
            assert np.array_equal(got[0], point) and np.array_equal(got[1], tangent)
            assert got[2] == heading and got[3] == curvature
