"""Joystick processing (thesis §5.4.2, Eq. 5.4.3) against hand-computed points and weights."""

import math

import numpy as np
import pytest

from adherent_lite.mann import joystick
from adherent_lite.mann.joystick import (TAU_D, TAU_P, TAU_V, bezier_by_arc_length, bezier_control_points, blend,
                                         blending_weights, desired_trajectory, facing_angle, quadratic_bezier)


def test_bezier_points_by_hand():
    # P0 = 0, P1 = (0.4, 0), P2 = (0.4, 0.35): B(1/2) = 0.5 P1 + 0.25 P2
    assert np.allclose(quadratic_bezier((0, 0), (0.4, 0), (0.4, 0.35), [0.5]), [[0.3, 0.0875]])


def test_forward_path_by_hand():
    # P0 = 0, P1 = (0.4, 0) (0.416 clipped to the 0.4 m semi-axis), P2 = (0.4, 0): a straight segment,
    # so equal arc length means equal steps of 0.4/6 m and a constant 0.4 m/s
    u = desired_trajectory((1.0, 0.0), (1.0, 0.0))
    assert np.allclose(u.positions, np.column_stack([0.4 * np.arange(1, 7) / 6, np.zeros(6)]), atol=1e-9)
    assert np.allclose(u.directions, [[1, 0]] * 6)
    assert np.allclose(u.velocities, [[0.4, 0.0]] * 6, atol=1e-8)  # V by differentiation over 1/6 s
    assert not u.stop


def test_curved_path_is_sampled_at_equal_arc_length():
    p = bezier_control_points((0.6, 0.8))
    dense = quadratic_bezier(*p, np.linspace(0, 1, 100001))
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    u = desired_trajectory((0.6, 0.8), (1.0, 0.0))
    for j, point in enumerate(u.positions, 1):
        k = np.argmin(np.linalg.norm(dense - point, axis=1))
        assert abs(s[k] - j / 6 * s[-1]) < 1e-4  # at j/6 of the length
    assert np.allclose(u.positions[-1], p[2])


def test_side_and_backward_end_points_lie_on_the_semi_ellipses():
    p0, p1, p2 = bezier_control_points((0.0, 1.0))  # left
    assert np.allclose(p2, [0, 0.35]) and np.allclose(p1, [0.016, 0])
    assert np.allclose(desired_trajectory((-1.0, 0.0), (1, 0)).positions[-1], [-0.25, 0])
    assert np.allclose(bezier_control_points((-1.0, 0.0))[1], [-0.25, 0])
    for angle in np.linspace(-math.pi, math.pi, 13):
        end = desired_trajectory((math.cos(angle), math.sin(angle)), (1, 0)).positions[-1]
        a = 0.4 if end[0] >= 0 else 0.25
        assert (end[0] / a) ** 2 + (end[1] / 0.35) ** 2 == pytest.approx(1.0)
    assert np.allclose(desired_trajectory((0.0, -1.0), (1, 0), axes=(0.4, 0.25, 0.2)).positions[-1], [0, -0.2])
    half = desired_trajectory((0.5, 0.0), (1, 0)).positions[-1]
    assert np.allclose(half, [0.2, 0])  # a partial tilt ends inside the shape


def test_facing_directions_progress_to_the_limited_angle():
    u = desired_trajectory((1.0, 0.0), (0.0, 1.0))  # asks 90 deg left while walking forward: limited to 45
    assert u.facing_angle == pytest.approx(math.pi / 4)
    angles = np.arctan2(u.directions[:, 1], u.directions[:, 0])
    assert np.allclose(angles, math.pi / 4 * np.arange(1, 7) / 6)
    assert np.allclose(np.linalg.norm(u.directions, axis=1), 1)
    assert facing_angle((0.0, 1.0), (1.0, -1.0)) == pytest.approx(-math.pi / 9)   # sideways
    assert facing_angle((-1.0, 0.0), (1.0, 0.2)) == pytest.approx(math.atan2(0.2, 1))  # within pi/9
    assert facing_angle((-1.0, 0.0), (1.0, 1.0)) == pytest.approx(math.pi / 9)   # backward
    assert facing_angle((0.0, 0.0), (0.0, 1.0)) == 0.0  # stop: no turning on the spot
    assert facing_angle((1.0, 0.0), (0.0, 0.0)) == 0.0


def test_stop_request():
    u = desired_trajectory((0.0, 0.0), (0.0, 1.0))
    assert u.stop and np.allclose(u.positions, 0) and np.allclose(u.velocities, 0)
    assert np.allclose(u.directions, [[1, 0]] * 6)


def test_blending_weights_and_values_by_hand():
    assert (TAU_P, TAU_D, TAU_V) == (1.5, 1.3, 1.3)
    w = blending_weights(6, 1.5)
    assert np.allclose(w, [0, 0.2 ** 1.5, 0.4 ** 1.5, 0.6 ** 1.5, 0.8 ** 1.5, 1])
    assert np.allclose(w[1:5], [0.0894427, 0.2529822, 0.4647580, 0.7155418], atol=1e-7)
    a = np.zeros((6, 2))
    b = np.ones((6, 2))
    out = blend(a, b, 1.5)
    assert np.allclose(out[:, 0], w) and np.allclose(out[0], 0) and np.allclose(out[-1], 1)
    a2 = np.arange(12.0).reshape(6, 2)
    assert np.allclose(blend(a2, -a2, 1.3)[2], a2[2] * (1 - 0.4 ** 1.3) - a2[2] * 0.4 ** 1.3)


def test_bad_input():
    with pytest.raises(ValueError, match="motion_direction must be finite"):
        desired_trajectory((np.nan, 0.0), (1.0, 0.0))
    with pytest.raises(ValueError, match="facing_direction must be finite"):
        desired_trajectory((1.0, 0.0), (1.0, np.inf))
    with pytest.raises(ValueError, match="motion_direction must have norm <= 1"):
        desired_trajectory((1.0, 0.5), (1.0, 0.0))
    with pytest.raises(ValueError, match=r"motion_direction must have shape \(2,\)"):
        desired_trajectory((1.0, 0.0, 0.0), (1.0, 0.0))
    with pytest.raises(ValueError, match="desired must have shape"):
        blend(np.zeros((6, 2)), np.zeros((5, 2)), 1.5)
    with pytest.raises(ValueError, match="predicted must be a finite"):
        blend(np.full((6, 2), np.nan), np.zeros((6, 2)), 1.5)
    with pytest.raises(ValueError, match="axes must be positive"):
        desired_trajectory((1.0, 0.0), (1.0, 0.0), axes=(0.4, 0.0, 0.35))
    with pytest.raises(ValueError, match="tau must be a positive"):
        blend(np.zeros((6, 2)), np.zeros((6, 2)), 0.0)


def test_arc_length_sampling_equals_the_plain_computation():
    """bezier_by_arc_length (cached factors, one coordinate at a time, zero terms left out) gives the
    numbers of the plain computation on the dense curve, bit for bit."""
    rng = np.random.default_rng(0)
    j = np.arange(1, 7) / 6
    cases = [rng.normal(size=(3, 2)) * 0.3 for _ in range(200)] + [np.tile([0.1, 0.2], (3, 1)), np.zeros((3, 2))]
    for k, (p0, p1, p2) in enumerate(cases):
        if k % 2 and k < 200:
            p0, p1 = np.zeros(2), np.array([p1[0], 0.0])  # the desired path's shape
        t = np.linspace(0.0, 1.0, 513)
        dense = quadratic_bezier(p0, p1, p2, t)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
        plain = quadratic_bezier(p0, p1, p2, np.interp(j * s[-1], s, t))
        if s[-1] == 0.0:  # a point: the curve's first point, repeated
            plain = np.repeat(dense[:1], len(j), axis=0)
        assert np.array_equal(bezier_by_arc_length(p0, p1, p2, j), plain)


def test_stick_readings_invert_the_end_point():
    """The desired path of each reading ends at the given end point (inside the ellipse), facing the
    given way; outside the ellipse the reading is scaled onto it; near the origin it is a stop."""
    axes = (0.4, 0.25, 0.2)
    ends = np.array([[0.3, 0.05], [-0.1, 0.12], [0.02, -0.15], [0.0, 0.0]])
    dirs = np.array([[1.0, 0.1], [1.0, 0.0], [2.0, -0.2], [1.0, 0.0]])
    m, f = joystick.stick_readings(ends, dirs, axes=axes, still=0.0)
    for k in range(3):
        u = joystick.desired_trajectory(m[k], f[k], axes=axes)
        np.testing.assert_allclose(u.positions[-1], ends[k], atol=1e-12)
        assert u.directions[-1] @ f[k] == pytest.approx(1.0)
    np.testing.assert_allclose(np.hypot(*f.T), 1.0)
    assert m[3].tolist() == [0.0, 0.0]
    m, _ = joystick.stick_readings([[0.8, 0.0], [0.0, 0.5], [0.03, 0.0]], [[1.0, 0.0]] * 3, axes=axes)
    assert m.tolist() == [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]    # onto the ellipse; 3 cm < still: a stop
    with pytest.raises(ValueError, match="end_positions"):
        joystick.stick_readings([0.1, 0.2], [1.0, 0.0])
    with pytest.raises(ValueError, match="end_directions"):
        joystick.stick_readings([[0.1, 0.2]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="finite"):
        joystick.stick_readings([[np.nan, 0.2]], [[1.0, 0.0]])
