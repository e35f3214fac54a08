"""``testbed.envs.observe``: the learning environments' observation rows, action scaling and reward
terms, on hand-made states (no world, no run): each column where the module docstring puts it,
in the robot's body frame and scaled as it says."""

import numpy as np
import pytest

from testbed.envs.observe import (
    DEFAULT_REWARD,
    PER_STEP_TERMS,
    Layout,
    command_from_action,
    layout,
    observe,
    reward_terms,
    reward_weights,
    total_reward,
)


def state(phi=(0.0, 0.0, 0.0), payload=False):
    """A batch of one: three robots, hand-placed; robot 0 at the origin."""
    pose = np.array([[[0.0, 0.0, phi[0]], [1.0, 0.0, phi[1]], [0.0, 3.0, phi[2]]]])
    out = dict(pose=pose,
               velocity=np.array([[[0.1, 0.0], [0.0, 0.2], [0.3, 0.3]]]),
               v=np.array([[0.1, 0.2, 0.4]]), omega=np.array([[0.5, -1.0, 0.0]]),
               ref_position=np.array([[[2.0, 0.0], [1.0, 1.0], [0.0, 2.0]]]),
               ref_velocity=np.array([[[0.05, 0.0], [0.0, 0.0], [0.0, 0.1]]]),
               leader=np.array([[0.0, -1.0]]), leader_velocity=np.array([[0.2, 0.1]]),
               path_heading=np.array([0.25]),
               obstacles=np.array([[5.0, 0.0, 0.5], [0.0, -2.0, 0.2]]),
               robot_radius=0.15, max_speed=0.5, max_turn_rate=2.0)
    if payload:
        yaw = 0.7
        out["payload_pose"] = np.array([[0.5, 0.5, 0.12, 0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]])
    return out


def test_the_layout_size_and_its_clamps():
    assert layout(5, 4, False).size == 12 + 4 * 3 + 3 * 2
    assert layout(2, 0, True) == Layout(2, 1, 0, True) and layout(2, 0, True).size == 12 + 4 + 5
    assert layout(10, 9, False, neighbours=5, obstacles=4).size == 12 + 20 + 12
    assert layout(1, 1, False).neighbours == 0


def test_each_column_of_a_robot_facing_along_x_is_where_the_docstring_puts_it():
    s = state()
    spec = layout(3, 2, False, neighbours=2, obstacles=2)
    obs = observe(spec, **s)
    assert obs.shape == (1, 3, spec.size) and obs.dtype == np.float32
    row = obs[0, 0].astype(float)
    np.testing.assert_allclose(row[0:2], [2.0, 0.0], atol=1e-7)                  # reference 2 m ahead
    np.testing.assert_allclose(row[2:4], [np.cos(-0.25), np.sin(-0.25)], atol=1e-7)
    np.testing.assert_allclose(row[4:6], [0.05, 0.0], atol=1e-7)                 # ẋ_i − ẋ_id
    np.testing.assert_allclose(row[6:8], [0.1 / 0.5, 0.5 / 2.0], atol=1e-7)      # v / v_max, ω / ω_max
    np.testing.assert_allclose(row[8:10], [0.0, -1.0], atol=1e-7)                # the leader
    np.testing.assert_allclose(row[10:12], [0.2, 0.1], atol=1e-7)                # its velocity
    np.testing.assert_allclose(row[12:16], [1.0, 0.0, -0.1, 0.2], atol=1e-7)     # nearest: robot 1 (1 m)
    np.testing.assert_allclose(row[16:20], [0.0, 3.0, 0.2, 0.3], atol=1e-7)      # then robot 2 (3 m)
    # obstacles by rim-to-surface gap: (0, −2) r 0.2 first (1.65 m), then (5, 0) r 0.5 (4.35 m)
    np.testing.assert_allclose(row[20:23], [0.0, -2.0, 2.0 - 0.15 - 0.2], atol=1e-7)
    np.testing.assert_allclose(row[23:26], [5.0, 0.0, 5.0 - 0.15 - 0.5], atol=1e-7)


def test_vectors_are_turned_into_the_robots_body_frame():
    """Robot 0 facing +y: a reference 2 m along +x is 2 m to its right, (0, −2)."""
    obs = observe(layout(3, 2, False), **state(phi=(np.pi / 2, 0.0, 0.0)))[0, 0].astype(float)
    np.testing.assert_allclose(obs[0:2], [0.0, -2.0], atol=1e-6)
    np.testing.assert_allclose(obs[4:6], [0.0, -0.05], atol=1e-6)
    np.testing.assert_allclose(obs[8:10], [-1.0, 0.0], atol=1e-6)                # the leader (0, −1): behind
    np.testing.assert_allclose(obs[10:12], [0.1, -0.2], atol=1e-6)
    np.testing.assert_allclose(obs[12:14], [0.0, -1.0], atol=1e-6)               # robot 1 on its right
    np.testing.assert_allclose(obs[2:4], [np.cos(np.pi / 2 - 0.25), np.sin(np.pi / 2 - 0.25)], atol=1e-6)


def test_the_rows_do_not_change_when_the_whole_scene_is_turned_and_moved():
    rng = np.random.default_rng(3)
    m, k = 5, 3
    pose = np.concatenate([rng.uniform(-3, 3, (1, m, 2)), rng.uniform(-np.pi, np.pi, (1, m, 1))], axis=2)
    s = dict(pose=pose, velocity=rng.normal(size=(1, m, 2)), v=rng.normal(size=(1, m)), omega=rng.normal(size=(1, m)),
             ref_position=rng.normal(size=(1, m, 2)), ref_velocity=rng.normal(size=(1, m, 2)),
             leader=rng.normal(size=(1, 2)), leader_velocity=rng.normal(size=(1, 2)), path_heading=np.array([0.3]),
             obstacles=np.column_stack([rng.uniform(-5, 5, (k, 2)), rng.uniform(0.1, 0.5, k)]),
             robot_radius=0.15, max_speed=0.5, max_turn_rate=2.0)
    a, shift = 1.1, np.array([4.0, -2.0])
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = dict(s)
    moved["pose"] = np.concatenate([s["pose"][..., :2] @ R.T + shift, s["pose"][..., 2:] + a], axis=2)
    for key in ("velocity", "ref_velocity", "leader_velocity"):
        moved[key] = s[key] @ R.T
    moved["ref_position"] = s["ref_position"] @ R.T + shift
    moved["leader"] = s["leader"] @ R.T + shift
    moved["path_heading"] = s["path_heading"] + a
    moved["obstacles"] = np.column_stack([s["obstacles"][:, :2] @ R.T + shift, s["obstacles"][:, 2]])
    spec = layout(m, k, False, neighbours=3, obstacles=2)
    np.testing.assert_allclose(observe(spec, **moved), observe(spec, **s), atol=2e-5)


def test_the_payload_columns_are_its_offset_in_the_body_frame_its_height_and_its_yaw_against_the_heading():
    s = state(phi=(0.2, 0.0, 0.0), payload=True)
    spec = layout(3, 2, True, neighbours=2, obstacles=2)
    row = observe(spec, **s)[0, 0].astype(float)
    c, sn = np.cos(0.2), np.sin(0.2)
    np.testing.assert_allclose(row[-5:-3], [c * 0.5 + sn * 0.5, -sn * 0.5 + c * 0.5], atol=1e-6)
    assert row[-3] == pytest.approx(0.12, abs=1e-7)
    np.testing.assert_allclose(row[-2:], [np.cos(0.7 - 0.2), np.sin(0.7 - 0.2)], atol=1e-6)


def test_actions_are_clipped_and_scaled_by_the_limits():
    v, w = command_from_action(np.array([[0.5, -1.0], [3.0, 0.25]]), None, None, 0.4, 2.0, residual=False)
    np.testing.assert_allclose(v, [0.2, 0.4])
    np.testing.assert_allclose(w, [-2.0, 0.5])


def test_a_residual_action_adds_to_the_base_command_saturated_and_zero_leaves_it_bit_for_bit():
    base_v, base_w = np.array([-0.0, 0.3]), np.array([1.0, 1.9])
    v, w = command_from_action(np.zeros((2, 2)), base_v, base_w, 0.4, 2.0, residual=True)
    assert np.signbit(v[0]) and v[1] == 0.3 and w.tolist() == [1.0, 1.9]
    v, w = command_from_action(np.array([[0.25, 0.0], [0.5, 0.5]]), base_v, base_w, 0.4, 2.0, residual=True)
    assert v[0] == pytest.approx(0.1) and w[0] == 1.0
    # robot 1: 0.3 + 0.2 = 0.5 > 0.4 and 1.9 + 1.0 = 2.9 > 2.0: one factor, 2.0 / 2.9, keeps ω / v
    assert w[1] == pytest.approx(2.0) and v[1] == pytest.approx(0.5 * 2.0 / 2.9)


def test_per_step_terms_are_integrated_over_dt_and_events_count_once():
    terms = reward_terms(rho=np.array([[0.1, 0.3]]), shape_error=np.array([0.2]), progress=np.array([0.01]),
                         payload_error=np.array([0.5]), clearance=np.array([-0.04]), separation=np.array([0.02]),
                         safety=np.array([0.3]), success=np.array([True]), dropped=np.array([False]), dt=0.1)
    assert set(terms) == set(DEFAULT_REWARD) and set(PER_STEP_TERMS) <= set(terms)
    expected = {"tracking_error": 0.02, "shape_error": 0.02, "payload_error": 0.05, "clearance": 0.004,
                "separation": 0.002, "safety": 0.03, "progress": 0.01, "success": 1.0, "dropped": 0.0, "diverged": 0.0}
    for name, value in expected.items():
        assert terms[name][0] == pytest.approx(value), name
    clear = reward_terms(rho=np.zeros((1, 2)), shape_error=np.zeros(1), progress=np.zeros(1), payload_error=np.zeros(1),
                         clearance=np.array([0.3]), separation=np.zeros(1), safety=np.zeros(1),
                         success=np.zeros(1), dropped=np.ones(1), dt=0.1)
    assert clear["clearance"][0] == 0.0 and clear["dropped"][0] == 1.0    # outside every obstacle: no penalty


def test_the_total_is_the_weighted_sum_and_weights_can_be_changed_by_name():
    terms = {name: np.array([1.0 + k]) for k, name in enumerate(DEFAULT_REWARD)}
    weights = reward_weights({"payload_error": -2.0, "progress": 0})
    assert weights["payload_error"] == -2.0 and weights["progress"] == 0.0 and weights["success"] == 10.0
    expected = sum(w * terms[n][0] for n, w in weights.items())
    assert total_reward(terms, weights)[0] == pytest.approx(expected)
    assert reward_weights(None) == DEFAULT_REWARD and reward_weights(None) is not DEFAULT_REWARD
    with pytest.raises(ValueError, match="unknown term 'speed'; terms: tracking_error, shape_error"):
        reward_weights({"speed": 1.0})


def _quaternion(yaw, pitch, roll):
    """(x, y, z, w) of R_z(yaw) R_y(pitch) R_x(roll): its ZYX yaw is ``yaw``."""
    def mul(a, b):
        ax, ay, az, aw = a
        bx, by, bz, bw = b
        return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)
    qz = (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))
    qy = (0.0, np.sin(pitch / 2), 0.0, np.cos(pitch / 2))
    qx = (np.sin(roll / 2), 0.0, 0.0, np.cos(roll / 2))
    return mul(mul(qz, qy), qx)


def test_a_tilted_payload_reads_its_yaw_and_every_robot_sees_it_from_where_it_is():
    s = state(phi=(0.2, -0.4, 1.0), payload=True)
    s["payload_pose"] = np.array([[0.5, -1.5, 0.12, *_quaternion(0.7, 0.3, -0.25)]])
    rows = observe(layout(3, 2, True, neighbours=2, obstacles=2), **s)[0].astype(float)
    for i, (x, y, phi) in enumerate(s["pose"][0]):
        c, sn = np.cos(phi), np.sin(phi)
        dx, dy = 0.5 - x, -1.5 - y
        np.testing.assert_allclose(rows[i, -5:-3], [c * dx + sn * dy, -sn * dx + c * dy], atol=1e-6)
        np.testing.assert_allclose(rows[i, -2:], [np.cos(0.7 - phi), np.sin(0.7 - phi)], atol=1e-6)


def test_neighbours_at_the_same_distance_come_in_index_order():
    """17 robots (more than numpy's insertion-sort cut-off): 4 at 1 m from robot 0, 12 at 5 m."""
    near = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    far = [(3, 4), (4, 3), (-3, 4), (-4, 3), (3, -4), (4, -3), (-3, -4), (-4, -3), (5, 0), (0, 5), (-5, 0), (0, -5)]
    xy = np.array([(0, 0), *far[:6], *near, *far[6:]], dtype=float)
    m = len(xy)
    pose = np.concatenate([xy, np.zeros((m, 1))], axis=1)[None]
    s = dict(pose=pose, velocity=np.zeros((1, m, 2)), v=np.zeros((1, m)), omega=np.zeros((1, m)),
             ref_position=np.zeros((1, m, 2)), ref_velocity=np.zeros((1, m, 2)), leader=np.zeros((1, 2)),
             leader_velocity=np.zeros((1, 2)), path_heading=np.zeros(1),
             obstacles=np.array([[0.0, 2.0, 0.5], [3.0, 0.0, 0.5], [0.0, -2.0, 0.5]] * 6), robot_radius=0.15,
             max_speed=0.5, max_turn_rate=2.0)
    row = observe(layout(m, 18, False, neighbours=8, obstacles=18), **s)[0, 0].astype(float)
    neighbours = row[12:12 + 4 * 8].reshape(8, 4)[:, :2]
    np.testing.assert_array_equal(neighbours[:4], near)               # the 1 m ones, in index order
    np.testing.assert_array_equal(neighbours[4:], far[:4])            # then the 5 m ones, in index order
    obstacles = row[12 + 32:].reshape(18, 3)[:, :2]
    np.testing.assert_array_equal(obstacles, [[0.0, 2.0], [0.0, -2.0]] * 6 + [[3.0, 0.0]] * 6)   # ties by index


def test_negative_actions_are_clipped_too_and_a_zero_turn_keeps_the_base_bit_for_bit():
    v, w = command_from_action(np.array([[-3.0, -1.5]]), None, None, 0.4, 2.0, residual=False)
    assert v.tolist() == [-0.4] and w.tolist() == [-2.0]
    v, w = command_from_action(np.array([[0.5, 0.0], [0.0, 1.0]]), np.array([0.1, 0.0]), np.array([-0.0, 0.5]),
                               0.4, 2.0, residual=True)
    assert np.signbit(w[0]) and w[0] == 0.0 and v[0] == pytest.approx(0.3)
    assert w[1] == pytest.approx(2.0) and v[1] == 0.0              # 0.5 + 2.0 saturated to 2.0


def test_the_terms_are_float_arrays_whatever_the_inputs_and_a_weight_of_one_counts():
    terms = reward_terms(rho=np.array([[1, 3]]), shape_error=np.array([2]), progress=np.array([1]),
                         payload_error=np.array([0]), clearance=np.array([-1]), separation=np.array([0]),
                         safety=np.array([0]), success=np.array([True]), dropped=np.array([False]), dt=1)
    assert all(value.dtype == float for value in terms.values())
    weights = reward_weights({name: 0.0 for name in DEFAULT_REWARD} | {"progress": 1.0, "success": 2.0})
    assert total_reward(terms, weights)[0] == pytest.approx(1.0 + 2.0)
