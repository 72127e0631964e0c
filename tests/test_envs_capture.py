"""The capture-point analysis of the pushes: signed distances against a brute-force oracle, the LIP
jump in closed form, and the measured ξ of the simulated robot before and after a 200 N push."""

import numpy as np
import pytest

from adherent_lite.envs.capture import dcm_excursion, lip_dcm_jump, polygon_signed_distance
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
    with pytest.raises(ValueError, match="magnitudes"):
        dcm_excursion(ZeroPolicy(), magnitudes=[-1.0])
