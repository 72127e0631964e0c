"""ADHERENT walking (thesis §6.2, §6.4.3): extractors, scaling, joystick plans, bad input, a short walk."""

import numpy as np
import pytest

from adherent_lite.control import contact_schedule, straight_walk
from adherent_lite.walking import (JoystickScript, PosturalExtractor, extract_footsteps, nominal_footsteps,
                                   scale_footsteps, simulate_walking)


def soles(x_left, x_right, width=0.14):
    """Sole poses (N, 4, 4) at planar positions x_left, x_right (N,)."""
    out = {}
    for foot, x, y in (("left", x_left, width / 2), ("right", x_right, -width / 2)):
        H = np.tile(np.eye(4), (len(x), 1, 1))
        H[:, 0, 3], H[:, 1, 3] = x, y
        out[foot] = H
    return out


def test_footstep_extractor_one_step_per_support_change_and_merge_rule():
    t = np.arange(0, 3.0, 1 / 60)
    support = np.where((t // 0.5) % 2 == 0, "left", "right")  # switches every 0.5 s
    x_left = 0.2 * np.floor((t + 0.5) / 1.0)  # each foot moves 20 cm when it becomes the support
    x_right = 0.2 * np.floor(t / 1.0) + 0.1
    x_right[t >= 2.5] = x_right[t < 2.5][-1] + 0.005  # the last right "step" is 5 mm: merged
    steps = extract_footsteps(t, support, soles(x_left, x_right), ds_duration=0.2, initial_ds=1.0)
    contact_schedule(steps)  # a valid plan
    switches = np.flatnonzero(support[1:] != support[:-1]) + 1
    assert len(steps) == 2 + len(switches) - 1  # one footstep per switch, minus the merged one
    for s in steps[1:]:
        if s.t_on > 0:
            i = np.argmin(np.abs(t + 1.0 - (s.t_on + 0.1)))  # lands ds/2 before the switch
            assert support[i] == s.foot
            assert np.isclose(s.position[0], (x_left if s.foot == "left" else x_right)[i])


def test_postural_extractor_interpolates_smoothly():
    t = np.arange(0, 2.0, 1 / 60)
    joints = np.c_[np.sin(2 * t), np.cos(3 * t)]
    ext = PosturalExtractor(t, joints)
    tc = np.arange(0.1, 1.9, 0.01)
    s, s_dot = ext.at(tc)
    assert np.abs(s - np.c_[np.sin(2 * tc), np.cos(3 * tc)]).max() < 1e-5
    assert np.abs(s_dot - np.c_[2 * np.cos(2 * tc), -3 * np.sin(3 * tc)]).max() < 1e-3
    s_end, v_end = ext.at(5.0)
    assert np.allclose(s_end, joints[-1]) and np.allclose(v_end, 0.0)


@pytest.mark.parametrize("c_v, c_f", [(0.5, 0.6), (0.25, 1.0), (1.0, 0.2)])
def test_scaling_eqs_6_4_1_and_6_4_2(c_v, c_f):
    steps = straight_walk(4, step_length=0.2)
    scaled = scale_footsteps(steps, c_v, c_f)

    def length_and_speed(plan):
        right = sorted((s for s in plan if s.foot == "right"), key=lambda s: s.t_on)
        f = right[1].position[0] - right[0].position[0]
        return f, f / (right[1].t_on - right[0].t_off + (right[0].t_off - min(s.t_off for s in plan)))

    (f, _), (f_bar, _) = length_and_speed(steps), length_and_speed(scaled)
    assert np.isclose(f_bar, c_f * f)  # Eq. (6.4.1)
    durations = [s.t_off - s.t_on for s in steps if np.isfinite(s.t_off)]
    scaled_durations = [s.t_off - s.t_on for s in scaled if np.isfinite(s.t_off)]
    assert np.allclose(np.sort(scaled_durations), np.sort(durations) / c_v)  # so v̄ = c_v c_f v (Eq. 6.4.2)


def test_nominal_joystick_plan_follows_directions():
    for direction in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        script = JoystickScript([(0.0, (0, 0), (1, 0)), (1.0, direction, (1, 0)), (8.0, (0, 0), (1, 0))])
        steps = nominal_footsteps(script, 10.0)
        schedule = contact_schedule(steps)
        assert len(schedule.single_supports) >= 5
        moved = np.mean([s.xy for s in steps if s.t_off == np.inf], axis=0)
        assert np.dot(moved, direction) > 0.5 and abs(direction[0] * moved[1] - direction[1] * moved[0]) < 0.01


@pytest.mark.parametrize("call, error, match", [
    (lambda: JoystickScript("forward"), ValueError, "entries"),
    (lambda: JoystickScript([(0.0, (1, 0))]), ValueError, r"entries\[0\]"),
    (lambda: JoystickScript([(0.0, (np.nan, 0), (1, 0))]), ValueError, "motion_direction"),
    (lambda: scale_footsteps([], 0.5, 0.6), ValueError, "steps"),
    (lambda: scale_footsteps(straight_walk(2), -0.5, 0.6), ValueError, "speed_scale"),
    (lambda: scale_footsteps(straight_walk(2), 0.5, 1.5), ValueError, "step_scale"),
    (lambda: simulate_walking("forward", 1.0), TypeError, "script_or_trajectory"),
    (lambda: simulate_walking(JoystickScript([(0.0, (1, 0), (1, 0))]), 1.0, postural="mann2"), ValueError, "postural"),
    (lambda: simulate_walking(JoystickScript([(0.0, (1, 0), (1, 0))]), 1.0, footsteps="human"), ValueError, "footsteps"),
    (lambda: PosturalExtractor([0.0, 1.0], [[0.0], [np.nan]]), ValueError, "joints"),
])
def test_bad_input_names_the_argument(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_short_forward_walk_succeeds():
    """Six+ steps forward at c_v = 0.5, c_f = 0.6 on the nominal plan with the fixed postural (the default-mode walk)."""
    script = JoystickScript([(0.0, (0, 0), (1, 0)), (1.0, (1, 0), (1, 0))])
    res = simulate_walking(script, duration=9.0, speed_scale=0.5, step_scale=0.6, postural="fixed", footsteps="nominal")
    assert res.source == "nominal joystick plan"
    assert res.success, res.failure
    assert res.n_steps >= 6
    assert res.error("dcm").max() < 0.08 and res.error("com").max() < 0.02
    assert res.com.shape == (len(res.t), 3) and res.zmp.shape == (len(res.t), 2)
    assert res.joint_positions.shape == res.postural.shape == (len(res.t), 32)


def test_plan_step_and_speed_of_a_scaled_plan():
    """f̄ = c_f f and v̄ = c_v c_f v (Eqs. 6.4.1-6.4.2) measured on the planned footsteps."""
    from adherent_lite.walking import NOMINAL, plan_step_and_speed

    script = JoystickScript([(0.0, (0, 0), (1, 0)), (1.0, (1, 0), (1, 0)), (12.0, (0, 0), (1, 0))])
    f, v = plan_step_and_speed(scale_footsteps(nominal_footsteps(script, 6.0, time_scale=0.5), 0.5, 0.6))
    assert np.isclose(f, 0.6 * NOMINAL["forward"][0]) and np.isclose(v, 0.5 * 0.6 * NOMINAL["forward"][1])


def test_mann_source_plumbing():
    """A (tiny, untrained) MANN turns a script into a 60 Hz trajectory that the extractors read."""
    from adherent_lite.mann.model import MANN
    from adherent_lite.walking.joystick import mann_trajectory

    script = JoystickScript([(0.0, (1, 0), (1, 0))])
    traj = mann_trajectory(script, 0.5, model=MANN(hidden=(8, 8), gating_hidden=(4, 4)), time_scale=0.5)
    assert traj.joint_positions.shape[1] == 32 and len(traj.t) >= 29
    ext = PosturalExtractor(traj.t, traj.joint_positions)
    assert np.allclose(ext.at(traj.t[3])[0], traj.joint_positions[3])
