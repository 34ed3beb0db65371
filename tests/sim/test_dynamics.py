"""Monicar's kinematic bicycle (lcil.sim.dynamics)."""

import numpy as np
import pytest

from lcil.sim.dynamics import MAX_SPEED, MIN_TURN_RADIUS, WHEELBASE, step, wrap_angle


def drive(state, action, steps):
    s = np.asarray([state], dtype=np.float64)
    a = np.asarray([action], dtype=np.float64)
    out = [s[0]]
    for _ in range(steps):
        s = step(s, a)
        out.append(s[0])
    return np.array(out)


def test_straight_line_down_the_screen():
    tr = drive([100.0, 200.0, 0.0, 5.0], [0.0, 0.0], 10)
    np.testing.assert_allclose(tr[:, 0], 100.0)
    np.testing.assert_allclose(tr[:, 1], 200.0 + 5.0 * np.arange(11))
    np.testing.assert_allclose(tr[:, 3], 5.0)


def test_heading_convention_plus_half_pi_points_right():
    tr = drive([0.0, 0.0, np.pi / 2, 3.0], [0.0, 0.0], 4)
    np.testing.assert_allclose(tr[-1, :2], [12.0, 0.0], atol=1e-9)


def test_acceleration_adds_max_acc_per_step():
    tr = drive([0.0, 0.0, 0.0, 0.0], [0.5, 0.0], 4)
    np.testing.assert_allclose(tr[:, 3], [0.0, 0.5, 1.0, 1.5, 2.0])
    # the new speed moves the car in the same step
    np.testing.assert_allclose(tr[1, 1], 0.5)


def fit_circle(xy):
    """Least-squares circle through points: (centre, radius)."""
    A = np.c_[2 * xy, np.ones(len(xy))]
    b = (xy**2).sum(axis=1)
    cx, cy, c = np.linalg.lstsq(A, b, rcond=None)[0]
    return np.array([cx, cy]), np.sqrt(c + cx**2 + cy**2)


@pytest.mark.parametrize("steer", [1.0, -1.0])
def test_turning_radius_at_full_lock_is_about_87_px(steer):
    v = 1.0
    steps = int(2 * np.pi * MIN_TURN_RADIUS / v) + 5  # a bit more than one full circle
    tr = drive([500.0, 500.0, 0.0, v], [0.0, steer], steps)
    centre, r = fit_circle(tr[:, :2])
    assert abs(r - 86.6) < 1.0, r
    assert abs(r - MIN_TURN_RADIUS) < 0.2
    assert pytest.approx(WHEELBASE / np.tan(np.pi / 6)) == MIN_TURN_RADIUS
    # Positive steering turns left: heading down the screen, the centre lies to +x
    # (counter-clockwise on the screen); negative steering turns the other way.
    assert np.sign(centre[0] - 500.0) == np.sign(steer)
    assert abs(centre[1] - 500.0) < 1.0


def test_actions_are_clipped_to_unit_box():
    s = np.array([[0.0, 0.0, 0.3, 5.0], [0.0, 0.0, 0.3, 5.0]])
    big = step(s, np.array([[7.0, 9.0], [-7.0, -9.0]]))
    unit = step(s, np.array([[1.0, 1.0], [-1.0, -1.0]]))
    np.testing.assert_array_equal(big, unit)


def test_speed_is_clipped_to_0_20():
    s = np.array([[0.0, 0.0, 0.0, 19.5], [0.0, 0.0, 0.0, 0.4]])
    out = step(s, np.array([[1.0, 0.0], [-1.0, 0.0]]))
    assert out[0, 3] == MAX_SPEED == 20.0
    assert out[1, 3] == 0.0
    np.testing.assert_allclose(out[1, :2], [0.0, 0.0])  # no reversing


def test_theta_wraps_to_minus_pi_pi():
    s = np.array([[0.0, 0.0, np.pi - 0.01, 10.0], [0.0, 0.0, -np.pi + 0.01, 10.0]])
    out = step(s, np.array([[0.0, 1.0], [0.0, -1.0]]))
    assert np.all(out[:, 2] >= -np.pi) and np.all(out[:, 2] < np.pi)
    assert out[0, 2] < 0 < out[1, 2]  # crossed ±π
    th = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.5]))
    np.testing.assert_allclose(th, [-np.pi, -np.pi, -np.pi, 0.5])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_action_raises_clear_error(bad):
    s = np.zeros((3, 4))
    a = np.zeros((3, 2))
    a[1, 0] = bad
    with pytest.raises(ValueError, match=r"NaN or inf.*car\(s\) \[1\]"):
        step(s, a)


def test_shape_errors():
    with pytest.raises(ValueError, match="states must have shape"):
        step(np.zeros(4), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="actions must have shape"):
        step(np.zeros((2, 4)), np.zeros((3, 2)))


def test_vectorised_equals_one_car_at_a_time_and_inputs_untouched():
    rng = np.random.default_rng(0)
    s = np.c_[rng.uniform(0, 1000, (64, 2)), rng.uniform(-np.pi, np.pi, 64), rng.uniform(0, 20, 64)]
    a = rng.uniform(-1.5, 1.5, (64, 2))
    s0, a0 = s.copy(), a.copy()
    batch = step(s, a)
    single = np.concatenate([step(s[i : i + 1], a[i : i + 1]) for i in range(64)])
    np.testing.assert_array_equal(batch, single)
    np.testing.assert_array_equal(s, s0)
    np.testing.assert_array_equal(a, a0)


def test_float32_in_float32_out():
    out = step(np.zeros((2, 4), np.float32), np.ones((2, 2), np.float32))
    assert out.dtype == np.float32
