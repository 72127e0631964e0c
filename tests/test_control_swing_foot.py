"""Swing-foot planner (thesis Eqs. 6.1.4–6.1.6): targets, zero end velocities, apex, SO(3) interpolation."""

import math

import numpy as np
import pytest
from scipy.linalg import expm, logm

from adherent_lite.control import Footstep, contact_schedule, plan_swing_feet, time_law
from adherent_lite.rigid import hat, vee


def turning_plan():
    return [Footstep("left", (0.0, 0.08), 0.0, 0.0, 1.6),
            Footstep("right", (0.0, -0.08), 0.0, 0.0, 0.6),
            Footstep("right", (0.15, -0.1), -0.5, 1.3, 2.9),
            Footstep("left", (0.25, 0.05), 0.9, 2.4, math.inf),
            Footstep("right", (0.3, -0.12), 3.0, 3.8, math.inf)]  # yaw change wraps around ±π


def rot_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def swings(plan):
    sched = contact_schedule(plan)
    for foot in ("left", "right"):
        idx = sched.foot_contacts(foot)
        for a, b in zip(idx, idx[1:]):
            yield foot, plan[a], plan[b]


def test_feet_reach_targets_with_zero_velocity():
    plan = turning_plan()
    for foot, a, b in swings(plan):
        ft = plan_swing_feet(plan, [a.t_off, b.t_on])[foot]
        assert np.allclose(ft.position[0], [*a.position, 0.0]) and np.allclose(ft.position[1], [*b.position, 0.0])
        assert np.allclose(ft.velocity, 0.0, atol=1e-12) and np.allclose(ft.yaw_rate, 0.0, atol=1e-12)
        assert np.allclose(ft.rotation[0], rot_z(a.yaw)) and np.allclose(ft.rotation[1], rot_z(b.yaw))


def test_apex_height_time_and_vertical_rest():
    plan = turning_plan()
    for foot, a, b in swings(plan):
        T = b.t_on - a.t_off
        t = np.linspace(a.t_off, b.t_on, 2001)
        ft = plan_swing_feet(plan, t, height=0.03, apex_ratio=0.35)[foot]
        k = np.argmax(ft.position[:, 2])
        assert ft.position[k, 2] == pytest.approx(0.03, abs=1e-9)
        assert t[k] == pytest.approx(a.t_off + 0.35 * T, abs=T / 1000)
        apex = plan_swing_feet(plan, [a.t_off + 0.35 * T], height=0.03, apex_ratio=0.35)[foot]
        assert apex.velocity[0, 2] == pytest.approx(0.0, abs=1e-12)
        assert np.all(ft.position[:, 2] >= -1e-12)
        assert not ft.in_contact[1:-1].any()


def test_velocity_is_the_derivative_of_position_and_c1():
    plan = turning_plan()
    t = np.linspace(0.0, 4.5, 45001)
    dt = t[1] - t[0]
    for ft in plan_swing_feet(plan, t).values():
        num = (ft.position[2:] - ft.position[:-2]) / (2 * dt)
        assert np.max(np.abs(num - ft.velocity[1:-1])) < 1e-4
        num_acc = (ft.velocity[2:] - ft.velocity[:-2]) / (2 * dt)
        jump = np.abs(np.diff(ft.acceleration, axis=0)).max(axis=1)
        smooth = np.maximum(jump[:-1], jump[1:]) < 1e-2  # skip the samples next to a piece junction
        assert smooth.mean() > 0.99
        assert np.max(np.abs(num_acc - ft.acceleration[1:-1])[smooth]) < 1e-6
        assert np.max(np.abs(np.diff(ft.position, axis=0))) < 1e-4  # no jumps


def test_orientation_follows_eq_6_1_5_with_corrected_time_law():
    plan = turning_plan()
    for foot, a, b in swings(plan):
        R0, RN = rot_z(a.yaw), rot_z(b.yaw)
        log = np.real(logm(RN @ R0.T))
        T = b.t_on - a.t_off
        t = np.linspace(a.t_off, b.t_on, 11)
        ft = plan_swing_feet(plan, t)[foot]
        s, s_dot = time_law(t - a.t_off, T)
        for k in range(len(t)):
            assert np.allclose(ft.rotation[k], expm(s[k] * log) @ R0, atol=1e-9)  # Eq. (6.1.5)
            assert np.allclose(ft.angular_velocity[k], s_dot[k] * vee(log), atol=1e-9)


def test_angular_velocity_matches_rotation_derivative():
    plan = turning_plan()
    t = np.linspace(2.9, 3.8, 901)  # the wrapped right-foot turn
    ft = plan_swing_feet(plan, t)["right"]
    R = ft.rotation
    dt = t[1] - t[0]
    for k in range(1, len(t) - 1, 50):
        Rdot = (R[k + 1] - R[k - 1]) / (2 * dt)
        assert np.allclose(vee(0.5 * (Rdot @ R[k].T - (Rdot @ R[k].T).T)), ft.angular_velocity[k], atol=1e-4)
    assert abs(ft.yaw[-1] - ft.yaw[0]) < np.pi  # shortest way round
    assert np.allclose(hat(ft.angular_velocity[0]), 0.0)


def test_time_law_erratum():
    s, s_dot = time_law([0.0, 2.0], 2.0)
    assert s.tolist() == [0.0, 1.0] and np.allclose(s_dot, 0.0)
    printed = lambda tau, T: 3 * tau**2 / T**2 - 3 * tau**3 / T**3  # noqa: E731 -- Eq. (6.1.6) as printed
    assert printed(2.0, 2.0) == 0.0  # it would bring the foot back to its initial orientation
    with pytest.raises(ValueError, match="duration"):
        time_law(0.5, 0.0)


def test_contact_flags_and_stationary_feet():
    plan = turning_plan()
    t = np.linspace(0.0, 4.5, 451)
    feet = plan_swing_feet(plan, t)
    for foot, ft in feet.items():
        expected = np.zeros(len(t), bool)
        for s in plan:
            if s.foot == foot:
                expected |= s.active(t)
        assert np.array_equal(ft.in_contact, expected)
        assert np.allclose(ft.velocity[ft.in_contact], 0.0) and np.allclose(ft.position[ft.in_contact, 2], 0.0)


@pytest.mark.parametrize("kwargs, match", [(dict(height=-0.01), "height"), (dict(height=np.nan), "height"),
                                           (dict(apex_ratio=0.0), "apex_ratio"), (dict(apex_ratio=1.2), "apex_ratio")])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        plan_swing_feet(turning_plan(), [0.0, 1.0], **kwargs)


def test_bad_times():
    with pytest.raises(ValueError, match="1D"):
        plan_swing_feet(turning_plan(), [[0.0, 1.0]])
    with pytest.raises(ValueError, match="finite"):
        plan_swing_feet(turning_plan(), [0.0, np.nan])
