"""The capture-point analysis of the pushes: signed distances against a brute-force oracle, the LIP
jump in closed form, N-step capturability against a stepped LIP integrated numerically, and the
measured ξ of the simulated robot before and after a 200 N push."""

import numpy as np
import pytest

from adherent_lite.envs.capture import (capturable_excursion, dcm_excursion, hip_swing_time, lip_dcm_jump,
                                        polygon_signed_distance)
from adherent_lite.envs.rewards import convex_hull_2d


def brute_force_distance(p, hull, n=20000):
    """Distance to the densely sampled boundary, signed by a point-in-polygon test."""
    a, b = hull, np.roll(hull, -1, axis=0)
    t = np.linspace(0, 1, n)[:, None, None]
    boundary = (a + t * (b - a)).reshape(-1, 2)
    d = np.min(np.linalg.norm(boundary - p, axis=1))
    edge = b - a
    inside = np.all(edge[:, 0] * (p[1] - a[:, 1]) - edge[:, 1] * (p[0] - a[:, 0]) >= 0)
    return -d if inside else d


def test_signed_distance_matches_a_dense_boundary():
    rng = np.random.default_rng(0)
    for _ in range(5):
        hull = convex_hull_2d(rng.normal(size=(8, 2)))
        for p in rng.normal(scale=1.5, size=(10, 2)):
            assert polygon_signed_distance(p, hull) == pytest.approx(brute_force_distance(p, hull), abs=2e-3)


def test_signed_distance_bad_input():
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    with pytest.raises(ValueError, match="counter-clockwise"):
        polygon_signed_distance([0.5, 0.5], square[::-1])
    with pytest.raises(ValueError, match="at least 3"):
        polygon_signed_distance([0.5, 0.5], square[:2])
    with pytest.raises(ValueError, match="point"):
        polygon_signed_distance([0.5, np.nan], square)
    with pytest.raises(ValueError, match="repeated"):
        polygon_signed_distance([0.5, 0.5], [[0, 0], [0, 0], [1, 0], [1, 1]])


def test_lip_jump_closed_form():
    assert lip_dcm_jump(200.0, 0.2, 33.0, 0.53) == pytest.approx(40.0 / 33.0 / np.sqrt(9.81 / 0.53))
    assert lip_dcm_jump(0.0, 0.2, 33.0, 0.53) == 0.0
    with pytest.raises(ValueError, match="mass"):
        lip_dcm_jump(200.0, 0.2, 0.0, 0.53)


def stepped_lip_captured(excursion, step_length, step_time, com_height, n_steps, toe=0.1, dt=1e-4):
    """Integrate the 1-D LIP x'' = ω² (x − z) (CoM x, ZMP z held at the stance sole's toe) from a DCM
    ``excursion`` beyond the toe, stepping ``step_length`` forward every ``step_time``; True when
    after a landing the DCM lies on the new sole (behind its toe)."""
    omega = np.sqrt(9.81 / com_height)
    ankle, x = 0.0, 0.0
    v = (toe + excursion - x) * omega                  # ξ = x + v / ω starts `excursion` past the toe
    for _ in range(n_steps):
        for _ in range(int(round(step_time / dt))):
            z = ankle + toe
            a = omega ** 2 * (x - z)
            x, v = x + v * dt + 0.5 * a * dt ** 2, v + a * dt
        ankle += step_length
        if x + v / omega <= ankle + toe:
            return True
    return False


@pytest.mark.parametrize("n_steps", [1, 2, 5, None])
def test_capturable_excursion_matches_a_stepped_lip(n_steps):
    l, T, z = 0.3, 0.3, 0.53
    e = capturable_excursion(l, T, z, n_steps=n_steps)
    steps = 60 if n_steps is None else n_steps
    assert stepped_lip_captured(0.995 * e, l, T, z, steps)
    assert not stepped_lip_captured(1.005 * e, l, T, z, steps)


def test_capturability_grows_with_steps_and_pace():
    l, z = 0.3, 0.53
    one, two, many = (capturable_excursion(l, 0.3, z, n_steps=n) for n in (1, 2, None))
    assert 0 < one < two < many == pytest.approx(capturable_excursion(l, 0.3, z, n_steps=200))
    assert capturable_excursion(l, 0.2, z) > many > capturable_excursion(l, 0.4, z)
    with pytest.raises(ValueError, match="step_time"):
        capturable_excursion(l, 0.0, z)
    with pytest.raises(ValueError, match="n_steps"):
        capturable_excursion(l, 0.3, z, n_steps=0)


def test_hip_swing_time():
    L = 0.437
    assert hip_swing_time(2 * L * np.sin(np.pi / 8), L) == pytest.approx(0.25)   # legs pi/4 apart at pi rad/s
    assert hip_swing_time(0.3, L, max_joint_velocity=2 * np.pi) == pytest.approx(hip_swing_time(0.3, L) / 2)
    with pytest.raises(ValueError, match="out of reach"):
        hip_swing_time(1.0, L)
    with pytest.raises(ValueError, match="leg_length"):
        hip_swing_time(0.3, np.nan)


def test_a_200_N_push_sends_the_capture_point_out_of_the_feet():
    """Zero action, forward pushes: at rest ξ is inside the soles; 200 N for 0.2 s puts it well
    outside when the push ends, near the LIP's prediction, and the robot falls; without a push it
    stays inside and the robot stands."""
    from adherent_lite.envs import ZeroPolicy

    r = dcm_excursion(ZeroPolicy(), magnitudes=[0.0, 200.0], directions=1, seed=1000, settle=0.5)
    assert r.excursion.shape == r.fell.shape == (2, 1)
    assert np.all(r.feet_depth < -0.03)                       # ξ several cm inside the soles
    assert r.excursion[0, 0] < -0.03 and not r.fell[0, 0]
    predicted = r.lip_jump[1] + r.feet_depth[1, 0]
    assert 0.1 < r.excursion[1, 0] and abs(r.excursion[1, 0] - predicted) < 0.1 and r.fell[1, 0]
    # in two processes: the same numbers, bit for bit
    again = dcm_excursion(ZeroPolicy(), magnitudes=[0.0, 200.0], directions=1, seed=1000, settle=0.5, workers=2)
    for name in ("excursion", "feet_depth", "fell", "lip_jump"):
        np.testing.assert_array_equal(getattr(again, name), getattr(r, name))
    with pytest.raises(ValueError, match="magnitudes"):
        dcm_excursion(ZeroPolicy(), magnitudes=[-1.0])
    with pytest.raises(TypeError, match="predict"):
        dcm_excursion(object(), magnitudes=[0.0])
