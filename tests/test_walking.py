"""ADHERENT walking (thesis §6.2, §6.4.3): extractors, scaling, joystick plans, bad input, short walks
(nominal plan and MANN), the walking-height ramp, the robustness grid and the meshcat animation."""

import numpy as np
import pytest

from adherent_lite.control import contact_schedule, straight_walk
from adherent_lite.walking import (JoystickScript, PosturalExtractor, extract_footsteps, generator_nominal,
                                   nominal_footsteps, robustness_grid, scale_footsteps, simulate_walking,
                                   walking_animation)


def soles(x_left, x_right, width=0.14):
    """Sole poses (N, 4, 4) at planar positions x_left, x_right (N,)."""
    out = {}
    for foot, x, y in (("left", x_left, width / 2), ("right", x_right, -width / 2)):
        H = np.tile(np.eye(4), (len(x), 1, 1))
        H[:, 0, 3], H[:, 1, 3] = x, y
        out[foot] = H
    return out


def tiny_result(n=4):
    """A hand-made WalkingResult of ``n`` control steps: iCub standing, two initial contacts and one step."""
    from adherent_lite.control import Footstep
    from adherent_lite.robots import icub
    from adherent_lite.walking import WalkingResult

    robot = icub()
    H = np.eye(4)
    H[:3, :3] = np.diag([-1.0, -1.0, 1.0])
    H[2, 3] = 0.6
    poses = np.tile(H, (n, 1, 1))
    poses[:, 0, 3] = np.linspace(0.0, 0.03, n)
    z = np.zeros((n, 2))
    steps = [Footstep("left", (0.0, 0.07), 0.0, 0.0, 0.01), Footstep("left", (0.1, 0.07), 0.2, 0.02, np.inf),
             Footstep("right", (0.0, -0.07), 0.0, 0.0, np.inf)]
    s = np.tile(robot.neutral_joints(), (n, 1))
    return WalkingResult(fell=False, t=0.01 * np.arange(n), com=np.zeros((n, 3)), com_desired=np.zeros((n, 3)), dcm=z,
                         dcm_desired=z, zmp=z, zmp_desired=z, base_positions=poses[:, :3, 3], base_poses=poses,
                         footsteps=steps, joint_positions=s, postural=s, control_step_time=np.zeros(n), source="test",
                         covered=1.0, standing_height=0.6)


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
    (lambda: robustness_grid(["forward"], [0.5], [0.6], footsteps="human"), ValueError, "footsteps"),
    (lambda: robustness_grid(["up"], [0.5], [0.6]), ValueError, "directions"),
    (lambda: robustness_grid(["forward"], [1.5], [0.6]), ValueError, "speed_scales"),
    (lambda: generator_nominal("up"), ValueError, "direction"),
    (lambda: walking_animation("forward"), TypeError, "WalkingResult"),
    (lambda: walking_animation(tiny_result(), stride=0), ValueError, "stride"),
    (lambda: walking_animation(tiny_result(), stride=5), ValueError, "at least 2 samples"),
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


def test_mann_forward_walk_succeeds():
    """ADHERENT's default path: MANN footsteps and postural, six+ forward steps at c_v = 0.5, c_f = 0.6."""
    from adherent_lite.robots import icub

    script = JoystickScript([(0.0, (0, 0), (1, 0)), (1.0, (1, 0), (1, 0))])
    res = simulate_walking(script, duration=13.0, speed_scale=0.5, step_scale=0.6)
    assert res.source == "MANN"
    assert res.success, res.failure
    assert res.n_steps >= 6
    assert res.error("dcm").max() < 0.08 and res.error("com").max() < 0.02
    assert res.base_poses.shape == (len(res.t), 4, 4) and np.allclose(res.base_poses[:, :3, 3], res.base_positions)
    shoulder = icub().joint_index("l_shoulder_pitch")
    assert np.ptp(res.postural[:, shoulder]) > np.radians(2.0)  # the MANN's arm swing is the reference


def walking_controller(gains):
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.robots import icub
    from adherent_lite.walking import WalkingController

    robot = icub()
    t = np.arange(0.0, 3.0, 0.01)
    return WalkingController(Kinematics.from_robot(robot), straight_walk(2), t, 0.01, 0.5, np.array([0.0, 0.0, 0.5]),
                             robot.joint_indices("controlled"), robot.lower_limits, robot.upper_limits, gains=gains)


def test_walking_height_ramp_lowers_the_com_smoothly():
    """com_height(k): the standing height at t = 0, com_lowering lower after lowering_time, rate zero at both ends."""
    from adherent_lite.walking import Gains

    gains = Gains()
    ctrl = walking_controller(gains)
    k_end = int(round(gains.lowering_time / 0.01))
    z0, v0 = ctrl.com_height(0)
    z1, v1 = ctrl.com_height(k_end)
    assert z0 == 0.5 and v0 == 0.0
    assert np.isclose(z1, 0.5 - gains.com_lowering) and abs(v1) < 1e-12
    assert np.isclose(ctrl.com_height(len(ctrl.t) - 1)[0], 0.5 - gains.com_lowering)
    z, v = np.array([ctrl.com_height(k) for k in range(k_end + 1)]).T
    assert np.all(np.diff(z) <= 0) and np.isclose(v.min(), -1.5 * gains.com_lowering / gains.lowering_time)
    assert np.allclose(np.diff(z) / 0.01, 0.5 * (v[1:] + v[:-1]), atol=1e-4)  # the rate is the height's derivative
    assert np.isclose(ctrl.plan.omega, np.sqrt(9.81 / (0.5 - gains.com_lowering)), rtol=1e-3)  # the LIP's lowered height


@pytest.mark.parametrize("bad", [dict(com_lowering=-0.01), dict(com_lowering=0.5), dict(lowering_time=0.0)])
def test_bad_walking_height_gains_raise(bad):
    from adherent_lite.walking import Gains

    with pytest.raises(ValueError, match="com_lowering"):
        walking_controller(Gains(**bad))


def test_mann_grid_cell_and_table_6_2():
    """One MANN cell of the grid: sized by our generator's nominal step, reported in the Table 6.2 analogue."""
    from adherent_lite.walking import table_6_2

    f, v, first = generator_nominal("forward")
    assert 0.2 < f < 0.8 and 0.2 < v < 1.5 and 1.0 < first < 4.0  # the fine-tuned MANN leaves rest slowly (3.3 s)
    (cell,) = robustness_grid(["forward"], [0.5], [0.6], n_steps=3, progress=False)
    assert cell.footsteps == "mann" and (cell.nominal_step_size, cell.nominal_speed) == (f, v)
    assert cell.success, cell.failure
    assert cell.n_steps >= 3
    assert np.isclose(cell.step_size, 0.6 * f, rtol=0.15) and np.isclose(cell.speed, 0.5 * 0.6 * v, rtol=0.15)  # Eqs. 6.4.1-2
    row = table_6_2([cell])["forward"]
    assert (row["nominal_f"], row["nominal_v"], row["c_v"], row["c_f"]) == (f, v, 0.5, 0.6)


def test_table_6_2_reports_the_source_nominal_and_the_fastest_success():
    from adherent_lite.walking import NOMINAL, table_6_2
    from adherent_lite.walking.robustness import GridCell, table_6_2_markdown

    cells = [GridCell("side", 0.5, 0.6, True, 0.105, 0.072, 6, "", *NOMINAL["side"], "nominal"),
             GridCell("side", 1.0, 0.6, True, 0.105, 0.144, 6, "", *NOMINAL["side"], "nominal"),
             GridCell("side", 1.0, 1.0, False, 0.175, 0.24, 2, "fell", *NOMINAL["side"], "nominal"),
             GridCell("backward", 1.0, 0.2, False, 0.04, 0.035, 1, "fell", 0.4, 0.5, "mann")]
    table = table_6_2(cells)
    assert table["side"] == {"nominal_f": 0.175, "nominal_v": 0.24, "f_bar": 0.105, "v_bar": 0.144, "c_v": 1.0, "c_f": 0.6}
    assert table["backward"]["nominal_f"] == 0.4 and table["backward"]["v_bar"] is None
    md = table_6_2_markdown(table)
    assert "| nominal f [cm], thesis | 28.0 | 19.5 | 17.5 |" in md and "| nominal f [cm], ours | — | 40.0 | 17.5 |" in md
    assert "| (c_v, c_f) of v̄, ours | — | — | (1.0, 0.6) |" in md


def test_walking_animation_draws_robot_and_footsteps():
    import base64
    import re

    from adherent_lite.robots import icub
    from adherent_lite.walking.animation import footprint_pose

    res = tiny_result(n=6)
    scene = walking_animation(res, stride=2, mesh_cell=0.05)
    payload = b"".join(base64.b64decode(m) for m in re.findall(r"base64,([A-Za-z0-9+/=]+)", scene.to_html()))
    assert b"/meshcat/robot/" in payload and b"animations" in payload
    assert payload.count(b"/meshcat/footsteps/") >= 2 * 3  # each footstep: its box and its pose
    # the box covers the sole rectangle of its footstep (0.16 x 0.072 m)
    step, rect = res.footsteps[1], icub().sole_rectangle("left")
    assert np.allclose([rect.length, rect.width], [0.16, 0.072])  # the model's sole box, x from -0.054 to 0.106
    half = 0.5 * np.array([rect.length, rect.width])
    box = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half  # the order of FootRectangle.corners
    H = footprint_pose(step, rect)
    c, s = np.cos(step.yaw), np.sin(step.yaw)
    sole = np.array(step.xy) + rect.corners()[:, :2] @ np.array([[c, s], [-s, c]])
    assert np.allclose(H[:2, 3] + box @ H[:2, :2].T, sole)
