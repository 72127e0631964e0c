"""MANN evaluation (thesis §5.5): joint RMSE vs persistence, footsteps, footstep displacement."""

import numpy as np
import pytest

from adherent_lite.mann.evaluation import (Footsteps, footstep_displacement, footsteps, generate, joint_rmse,
                                          rollout_error)
from adherent_lite.mann.features import LAYOUT


def test_joint_rmse_by_hand():
    rng = np.random.default_rng(0)
    Y, X = rng.normal(size=(50, 101)), rng.normal(size=(50, 137))
    Y_hat = Y.copy()
    Y_hat[:, LAYOUT.y["s"]] += np.radians(2.0)
    Y_hat[:, LAYOUT.y["yaw_rate"]] += 100.0  # other outputs do not count
    X[:, LAYOUT.x["s_prev"]] = Y[:, LAYOUT.y["s"]]
    X[:25, LAYOUT.x["s_prev"]] += np.radians(1.0)
    X[25:, LAYOUT.x["s_prev"]] -= np.radians(1.0)
    r = joint_rmse(Y_hat, Y, X)
    assert r.mann_deg == pytest.approx(2.0) and r.persistence_deg == pytest.approx(1.0)
    assert r.per_joint_mann_deg.shape == (32,) and np.allclose(r.per_joint_persistence_deg, 1.0)
    with pytest.raises(ValueError, match=r"Y_hat must have shape \(50, 101\)"):
        joint_rmse(Y_hat[:10], Y, X)
    with pytest.raises(ValueError, match=r"X must have shape \(50, 137\)"):
        joint_rmse(Y_hat, Y, X[:, :100])


def test_footstep_displacement_by_hand():
    steps = Footsteps(times=np.arange(5.0), feet=np.array(["right", "left", "right", "left", "right"]),
                      positions=np.array([[0.05, 0.0], [-0.05, 0.2], [0.08, 0.4], [-0.05, 0.6], [0.02, 0.8]]),
                      yaws=np.zeros(5))
    # walking left (+y): distances along x from each foot's first footstep: right 0.03, 0.03; left 0.0
    assert footstep_displacement(steps, (0.0, 2.0)) == pytest.approx(0.02)
    with pytest.raises(ValueError, match="direction must be a non-zero"):
        footstep_displacement(steps, (0.0, 0.0))
    with pytest.raises(ValueError, match="at least two footsteps"):
        footstep_displacement(Footsteps(np.zeros(2), np.array(["left", "right"]), np.zeros((2, 2)), np.zeros(2)),
                              (1.0, 0.0))


def test_footsteps_of_a_retargeted_walk_follow_the_support_foot():
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    clip = generate_clip("forward", duration=6.0, seed=0)
    traj = retarget(clip.motion, icub(), progress=False)
    steps = footsteps(traj)
    assert steps.feet[0] == traj.support_foot[0] and np.all(steps.feet[1:] != steps.feet[:-1])
    assert len(steps.times) >= 6
    # support chattering between the two planted feet in a double support is not a new footstep
    from dataclasses import replace
    feet = traj.support_foot.copy()
    k = int(np.searchsorted(traj.t, steps.times[3]))  # the frame the 4th footstep lands
    feet[k:k + 6] = np.where(np.arange(6) % 2, feet[k], feet[k - 1])
    chattering = footsteps(replace(traj, support_foot=feet))
    assert np.allclose(chattering.positions, steps.positions) and chattering.feet.tolist() == steps.feet.tolist()
    assert len(footsteps(replace(traj, support_foot=feet), merge_distance=0.0).times) > len(steps.times)
    # each footstep is where that sole is: the left ones left of the right ones (walking along the pelvis heading)
    heading = traj.base_positions[-1, :2] - traj.base_positions[0, :2]
    normal = np.array([-heading[1], heading[0]]) / np.linalg.norm(heading)
    side = (steps.positions - traj.base_positions[0, :2]) @ normal
    assert side[steps.feet == "left"].mean() > side[steps.feet == "right"].mean() + 0.04


def test_step_advance_of_a_retargeted_walk_is_invariant_to_a_planar_motion():
    """A forward walk steps forward and alternates sides; rotating and translating the whole
    trajectory in the ground plane leaves every step's (along, across) unchanged."""
    from dataclasses import replace

    from adherent_lite.mann.evaluation import step_advance
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    traj = retarget(generate_clip("forward", duration=6.0, seed=0).motion, icub(), progress=False)
    a = step_advance(footsteps(traj))
    assert len(a["along"]) >= 5 and np.all(a["along"][1:] > 0.05)       # forward steps
    assert np.all(np.sign(a["across"]) == np.where(a["feet"] == "left", 1, -1))
    c, s = np.cos(0.7), np.sin(0.7)
    M = np.eye(4)
    M[:2, :2], M[:2, 3] = [[c, -s], [s, c]], [1.5, -2.0]
    moved = step_advance(footsteps(replace(traj, base_poses=M @ traj.base_poses)))
    for key in ("along", "across"):
        assert np.allclose(moved[key], a[key], atol=1e-9)
    with pytest.raises(ValueError, match="no facing yaws"):
        step_advance(replace(footsteps(traj), facing=None))


def test_generate_follows_the_script():
    from test_mann_generator import constant_model, standing_output

    gen = generate(constant_model(standing_output()), [(0.0, (0.0, 0.0), (1.0, 0.0)), (0.05, (1.0, 0.0), (1.0, 0.0))],
                   duration=0.1)
    assert len(gen.states) == 7
    assert gen.trajectory().metadata["motion_direction"][1:].tolist() == [[0.0, 0.0]] * 2 + [[1.0, 0.0]] * 4
    with pytest.raises(ValueError, match="script must be a non-empty list"):
        generate(constant_model(standing_output()), [(0.5, (1.0, 0.0), (1.0, 0.0))])


def test_rollout_error_of_a_constant_model_by_hand():
    from test_mann_generator import constant_model, standing_output

    from adherent_lite.mann.features import feature_frames
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    traj = retarget(generate_clip("forward", duration=4.0, seed=1).motion, icub(), progress=False)
    y = standing_output()
    res = rollout_error(constant_model(y), traj, seconds=1.5)
    f0 = feature_frames(traj.n_frames)[0]
    ref = traj.joint_positions[f0 + 1:f0 + 91]
    expected = np.degrees(np.sqrt(np.mean((ref - y[LAYOUT.y["s"]]) ** 2)))
    assert res["joint_rmse_deg"] == pytest.approx(expected)
    assert res["rmse_per_second_deg"].shape == (1,) and len(res["generator"].states) == 91
    states = res["generator"].states  # after the first step's jump to the constant posture it stands still
    assert np.allclose(states[1].base_pose, states[-1].base_pose)


def test_direction_tests_of_a_robot_that_never_steps():
    from test_mann_generator import constant_model, standing_output

    from adherent_lite.mann.evaluation import direction_tests

    res = direction_tests(constant_model(standing_output()), duration=0.2)
    assert set(res) == {"forward", "backward", "left", "right"}
    assert all(np.isnan(r["displacement_m"]) and abs(r["travelled_m"]) < 1e-9 for r in res.values())


def test_stop_metrics_of_a_known_deceleration():
    """A base walking at 0.5 m/s, released at 3 s, decelerating linearly to rest at 4 s, standing to 6 s:
    the settle time is where the 0.25 s mean speed drops below 2 cm/s (computed here from the
    closed-form speed), the drift is the braking distance 0.25 m."""
    from types import SimpleNamespace

    from adherent_lite.mann.stopping import SETTLED_SPEED, stop_metrics
    from adherent_lite.robots import icub

    robot = icub()
    t = np.arange(361) / 60
    x = np.where(t < 3, 0.5 * t, np.where(t < 4, 1.5 + 0.5 * (t - 3) - 0.25 * (t - 3) ** 2, 1.75))
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 0, 3] = x
    stopped = t > 4.5
    traj = SimpleNamespace(t=t, base_positions=poses[:, :3, 3], base_poses=poses, support_foot=["left"] * len(t),
                           joint_positions=np.zeros((len(t), robot.n_joints)), metadata={"stopped": stopped})
    r = stop_metrics(traj, 3.0, robot)
    # mean speed over [tau - 0.25, tau]: 0.5 (4.125 - tau) while tau <= 4 (braking throughout), then
    # (4.25 - tau)^2 (the window's braking part); below 2 cm/s from tau_s on, which is past 4 s
    tau_s = 4.25 - np.sqrt(SETTLED_SPEED)
    assert 0.5 * (4.125 - 4.0) > SETTLED_SPEED
    assert r["settle_s"] == pytest.approx(tau_s - 3.0, abs=1.5 / 60)
    assert r["drift_m"] == pytest.approx(0.25) and r["final_speed"] == pytest.approx(0.0)
    assert r["walked_m"] == pytest.approx(1.0) and r["steps_after"] == 0 and r["stopped_fraction"] == 1.0
    never = SimpleNamespace(**{**vars(traj), "base_positions": np.c_[0.5 * t, np.zeros((len(t), 2))]})
    assert np.isnan(stop_metrics(never, 3.0, robot)["settle_s"])
    with pytest.raises(ValueError, match="at least 1 s before the end"):
        stop_metrics(traj, 5.5, robot)


def test_input_swap_with_a_model_of_known_dependence():
    """A stand-in model whose joint velocities copy the input's and whose future path copies the
    desired future: swapping the joint state moves only the speed, swapping the future only the path."""
    from adherent_lite.mann.stopping import SWAP_GROUPS, input_swap
    from adherent_lite.mann.features import CURRENT

    class Copy:
        input_size, output_size = 137, 101

        def predict(self, X):
            Y = np.zeros((len(X), 101))
            Y[:, LAYOUT.y["s_dot"]] = X[:, LAYOUT.x["s_dot_prev"]]
            P = LAYOUT.points(X[:, LAYOUT.x["P"]])[:, CURRENT + 1:]
            Y[:, LAYOUT.y["P"]] = LAYOUT.flatten(P)
            return Y

    rng = np.random.default_rng(0)
    base, donor = np.zeros((10, 137)), np.zeros((10, 137))
    donor[:, LAYOUT.x["s_dot_prev"]] = rng.normal(size=(10, 32))
    P = np.zeros((10, 12, 2))
    P[:, CURRENT + 1:, 0] = np.linspace(0.1, 0.6, 6)
    donor[:, LAYOUT.x["P"]] = LAYOUT.flatten(P)
    r = input_swap(Copy(), base, donor)
    speed = np.linalg.norm(donor[:, LAYOUT.x["s_dot_prev"]], axis=1).mean()
    assert set(r) == {"base", "donor", *SWAP_GROUPS}
    assert r["base"] == (0.0, 0.0) and r["donor"] == pytest.approx((speed, 0.6))
    assert r["joint state"] == pytest.approx((speed, 0.0)) and r["future path"] == pytest.approx((0.0, 0.6))
    assert r["past path"] == (0.0, 0.0)
    with pytest.raises(ValueError, match="X_donor must have shape"):
        input_swap(Copy(), base, donor[:5])


def test_recorded_stops_of_a_constant_model():
    """A network whose output is one constant frame (joint speed ‖ṡ‖ = c) gives c in both runs, its
    generator stands still after the first step, and the recording's own joint speed at the end of
    its stops is near zero (the synthetic people stand still)."""
    from test_mann_generator import constant_model, standing_output

    from adherent_lite.mann.model import MANN
    from adherent_lite.mann.stopping import recorded_stops
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    traj = retarget(generate_clip("forward", duration=30.0, seed=3).motion, icub(), progress=False)
    y = standing_output()
    y[LAYOUT.y["s_dot"]] = 0.0
    y[LAYOUT.y["s_dot"].start] = 0.3
    stops = recorded_stops(constant_model(y), traj, max_stops=2)
    assert 1 <= len(stops) <= 2
    for r in stops:
        assert r["seconds"] >= 2.5 and r["recorded"] < 0.05
        assert r["recorded path"] == pytest.approx(0.3) and r["generator"] == pytest.approx(0.3)
        assert r["generator_base_speed"] < 1e-9
    with pytest.raises(ValueError, match="upright"):
        recorded_stops(MANN(input_size=161, output_size=113, n_experts=2, hidden=(8, 8), gating_hidden=(4, 4)), traj)
