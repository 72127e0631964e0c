"""TrajectoryGenerator (thesis §5.4): autoregressive input vs build_features, stop detection, feasible base."""

import numpy as np
import pytest
import torch

from adherent_lite.mann import joystick
from adherent_lite.mann.features import LAYOUT, build_features, feature_frames
from adherent_lite.mann.generator import TrajectoryGenerator
from adherent_lite.mann.model import MANN
from adherent_lite.retarget.trajectory import RetargetedTrajectory

SMALL = dict(hidden=(16, 16), gating_hidden=(4, 4))


def standing_output(yaw_rate=0.0):
    from adherent_lite.retarget.wbgr import robot_reference_joints
    from adherent_lite.robots import icub

    y = np.zeros(101)
    y[LAYOUT.y["D"]] = LAYOUT.flatten(np.tile([1.0, 0.0], (6, 1)))
    s = robot_reference_joints(icub()).copy()
    s[icub().joint_indices(["l_knee", "r_knee"])] = -0.3
    y[LAYOUT.y["s"]] = np.clip(s, icub().lower_limits, icub().upper_limits)
    y[LAYOUT.y["yaw_rate"]] = yaw_rate
    return y


def constant_model(y):
    """A MANN whose output is y whatever the input: zero weights, the output mean y."""
    net = MANN(**SMALL)
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
    net.set_normalization(np.zeros(137), np.ones(137), y, np.ones(101))
    return net


def test_constant_output_stops_and_stands_still():
    y = standing_output(yaw_rate=0.6)
    gen = TrajectoryGenerator(constant_model(y))
    first = gen.states[0]
    assert np.allclose(first.facing_direction, [1, 0]) and np.allclose(first.base_pose[:2, 3], 0)
    states = [gen.step((1.0, 0.0), (1.0, 0.0)) for _ in range(5)]
    assert [s.stopped for s in states] == [False, True, True, True, True]  # identical consecutive outputs
    yaw = [np.arctan2(-s.base_pose[1, 0], -s.base_pose[0, 0]) for s in states]
    assert np.allclose(np.diff(yaw), 0)  # the stop zeroes the yaw rate after the first step
    assert np.isclose(yaw[0] - np.arctan2(-first.base_pose[1, 0], -first.base_pose[0, 0]), 0.6 / 60)
    for s in states:
        assert np.allclose(s.joint_positions, y[LAYOUT.y["s"]]) and np.allclose(s.blending.sum(), 1)
        assert s.blending.shape == (4,) and s.support_foot in ("left", "right")
        assert np.allclose(s.base_pose[:3, :3].T @ s.base_pose[:3, :3], np.eye(3))
        assert np.isclose(s.base_pose[2, 2], 1.0)  # roll and pitch are zero
    assert np.allclose(states[-1].base_pose, states[1].base_pose)
    assert [round(s.time * 60) for s in states] == [1, 2, 3, 4, 5]
    traj = gen.trajectory()
    assert isinstance(traj, RetargetedTrajectory) and traj.n_frames == 6
    assert np.allclose(np.diff(traj.t), 1 / 60) and traj.metadata["blending"].shape == (6, 4)
    assert traj.metadata["motion_direction"][1].tolist() == [1.0, 0.0]


def test_input_blends_the_previous_prediction_with_the_joystick():
    y = standing_output()
    gen = TrajectoryGenerator(constant_model(y))
    gen.step((0.0, 0.0), (1.0, 0.0))
    gen.step((0.0, 1.0), (1.0, 0.0))
    x = gen.last_input
    P = LAYOUT.points(x[LAYOUT.x["P"]])
    u = joystick.desired_trajectory((0.0, 1.0), (1.0, 0.0))
    assert np.allclose(P[6:], joystick.blend(np.zeros((6, 2)), u.positions, 1.5))
    V = LAYOUT.points(x[LAYOUT.x["V"]])
    assert np.allclose(V[6:], joystick.blend(np.zeros((6, 2)), u.velocities, 1.3))
    assert np.allclose(P[:6], P[5], atol=1e-9)  # the past: standing at the current point
    assert np.isclose(x[LAYOUT.x["l"]][0], np.linalg.norm(np.diff(P[5:], axis=0), axis=1).sum())
    assert np.allclose(x[LAYOUT.x["s_prev"]], y[LAYOUT.y["s"]])


def test_past_window_matches_build_features_of_the_generated_trajectory():
    torch.manual_seed(0)
    net = MANN(**SMALL)
    y = standing_output()
    std = np.full(101, 0.02)
    std[LAYOUT.y["yaw_rate"]] = 1.0  # a turning, fidgeting robot: a good test of the local frames
    net.set_normalization(np.zeros(137), np.ones(137), y, std)
    gen = TrajectoryGenerator(net, stop_threshold=0.0)
    inputs = []
    for k in range(175):
        gen.step((np.cos(k / 9), np.sin(k / 9)), (1.0, 0.3))
        inputs.append(gen.last_input)
    X, _ = build_features(gen.trajectory())
    frames = feature_frames(gen.trajectory().n_frames)
    # step i (making frame i) builds its input around frame i-1 (as the original implementation does)
    for j in (60, 90, frames[-1]):
        x_gen, x_ref = inputs[j], X[np.searchsorted(frames, j)]
        for block, n in (("P", 6), ("D", 6), ("V", 5)):  # the newest velocity has no next frame yet
            past = lambda v: LAYOUT.points(v[LAYOUT.x[block]])[:n]
            assert np.allclose(past(x_gen), past(x_ref), atol=1e-9), block
    assert np.ptp(np.unwrap(np.arctan2(*np.array([s.facing_direction for s in gen.states]).T[::-1]))) > 0.05


def test_bad_input():
    gen = TrajectoryGenerator(constant_model(standing_output()))
    with pytest.raises(ValueError, match="motion_direction must be finite"):
        gen.step((np.nan, 0.0), (1.0, 0.0))
    with pytest.raises(ValueError, match="motion_direction must have norm <= 1"):
        gen.step((1.0, 1.0), (1.0, 0.0))
    with pytest.raises(ValueError, match="facing_direction must be finite"):
        gen.step((1.0, 0.0), (np.nan, 0.0))
    with pytest.raises(TypeError, match="model must be a MANN"):
        TrajectoryGenerator(torch.nn.Linear(137, 101))
    with pytest.raises(ValueError, match="model must map 137 inputs to 101 outputs"):
        TrajectoryGenerator(MANN(input_size=10, **SMALL))
    with pytest.raises(ValueError, match=r"initial_joints must have shape \(32,\)"):
        TrajectoryGenerator(constant_model(standing_output()), initial_joints=np.zeros(31))


def test_predicted_joints_are_clipped_to_the_limits():
    from adherent_lite.robots import icub

    y = standing_output()
    y[LAYOUT.y["s"]][3] = -3.0  # a left knee far beyond its limit
    gen = TrajectoryGenerator(constant_model(y))
    s = gen.step((0.0, 0.0), (1.0, 0.0))
    assert s.joint_positions[3] == icub().lower_limits[3]
    assert np.allclose(np.delete(s.joint_positions, 3), np.delete(y[LAYOUT.y["s"]], 3))


def test_joystick_axes_default_to_the_models_own():
    from adherent_lite.mann.joystick import AXES

    net = constant_model(standing_output())
    assert TrajectoryGenerator(net).joystick_axes == AXES
    net.metadata = {"joystick_axes": [0.4, 0.25, 0.2]}
    assert TrajectoryGenerator(net).joystick_axes == (0.4, 0.25, 0.2)
    assert TrajectoryGenerator(net, joystick_axes=AXES).joystick_axes == AXES
    gen = TrajectoryGenerator(net)
    gen.step((0.0, 1.0), (1.0, 0.0))
    assert np.allclose(LAYOUT.points(gen.last_input[LAYOUT.x["P"]])[-1], [0.0, 0.2])  # the blend's last point is u's
