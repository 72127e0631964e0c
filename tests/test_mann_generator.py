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
    gen.step((1.0, 0.0), (1.0, 0.0))  # a held stick skips the joystick processing: bad readings still fail
    with pytest.raises(ValueError, match="motion_direction must be finite"):
        gen.step(np.array([np.nan, 0.0]), (1.0, 0.0))
    with pytest.raises(ValueError, match="motion_direction must have norm <= 1"):
        gen.step([1.0, 0.5], (1.0, 0.0))
    with pytest.raises(ValueError, match=r"motion_direction must have shape \(2,\)"):
        gen.step(np.array([[1.0, 0.0]]), (1.0, 0.0))
    with pytest.raises(ValueError, match="facing_direction must be finite"):
        gen.step((1.0, 0.0), np.array([1.0, np.inf]))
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


# -- the optimized loop against a plain one -------------------------------------------------------------------


class ReferenceGenerator:
    """The generator loop written plainly, as it was before the speed work (no reuse of arrays, every
    frame lookup separate): the oracle of the optimized :class:`TrajectoryGenerator`'s loop, which
    must give the same numbers. The network runs through the same ``SamplePredictor`` (tested
    against ``MANN.predict`` on its own below): an autoregressive rollout amplifies float32 rounding
    differences, so the loops are compared with one network."""

    def __init__(self, model, stop_threshold=0.05):
        from adherent_lite.mann.crouch import THESIS_HEAD_TARGETS, HeadTargets
        from adherent_lite.mann.features import HEAD_LAYOUT, WINDOW_OFFSETS, facing_directions
        from adherent_lite.retarget.base import FeasibleBase
        from adherent_lite.robots import icub

        from adherent_lite.mann.model import SamplePredictor

        self.model, self.robot, self.tau = model.eval(), icub(), stop_threshold
        self.predict = SamplePredictor(model)
        self.layout = HEAD_LAYOUT if model.input_size == HEAD_LAYOUT.input_size else LAYOUT
        md = getattr(model, "metadata", {})
        self.axes = tuple(md.get("joystick_axes", joystick.AXES))
        self.targets = HeadTargets(**md["head_targets"]) if md.get("head_targets") else THESIS_HEAD_TARGETS
        s0 = np.asarray(md["initial_joints"]) if md.get("initial_joints") is not None \
            else model.y_mean[self.layout.y["s"]].numpy().astype(float)
        self.base = FeasibleBase(self.robot)
        self.kin = self.base.kinematics.kinematics
        self.facing_directions = facing_directions
        upright = np.diag([-1.0, -1.0, 1.0])
        self.base.kinematics.relative_vertices(upright, s0)
        self.yaw = -float(np.arctan2(*self.facing(upright)[::-1]))
        R = self.rz(self.yaw) @ upright
        position = self.base.start(R, s0, (0.0, 0.0))
        self.facing_now = self.facing(R)
        n = -WINDOW_OFFSETS[0] + 2
        self.past = np.arange(0, 51, 10) + 1
        self.xy = np.zeros((n, 2))
        self.dirs = np.tile(self.facing_now, (n, 1))
        self.heads = np.tile(self.head_feature(R, position), (n, 1))
        self.future = [np.zeros((6, 2)), np.tile([1.0, 0.0], (6, 1)), np.zeros((6, 2)), self.heads[-6:].copy()]
        self.joints = (s0, np.zeros_like(s0))
        self.y_prev = None
        self.poses, self.stops = [self.pose(R, position)], [False]

    @staticmethod
    def rz(yaw):
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @staticmethod
    def pose(R, p):
        H = np.eye(4)
        H[:3, :3], H[:3, 3] = R, p
        return H

    def facing(self, R):
        return self.facing_directions(R, R @ self.kin.frame_pose("chest")[:3, :3])

    def head_feature(self, R, position):
        head = position + R @ self.kin.frame_pose("head")[:3, 3]
        return np.array([R[:, 0] @ (head - position), head[2]])

    def step(self, motion, facing, crouch=False, desired=None):
        from adherent_lite.mann.crouch import head_window

        L, dt = self.layout, 1 / 60
        u = desired or joystick.desired_trajectory(motion, facing, axes=self.axes)
        c, s = self.facing_now
        R2 = np.array([[c, -s], [s, c]])
        P, D, V = np.empty((12, 2)), np.empty((12, 2)), np.empty((12, 2))
        P[:6] = (self.xy[self.past] - self.xy[-1]) @ R2
        D[:6] = self.dirs[self.past] @ R2
        k = self.past[:-1]
        V[:5] = (self.xy[k + 1] - self.xy[k - 1]) @ R2 / (2 * dt)
        V[5] = (self.xy[-1] - self.xy[-2]) @ R2 / dt
        P[6:] = joystick.blend(self.future[0], u.positions, joystick.TAU_P)
        d = joystick.blend(self.future[1], u.directions, joystick.TAU_D)
        D[6:] = d / np.linalg.norm(d, axis=1, keepdims=True)
        V[6:] = joystick.blend(self.future[2], u.velocities, joystick.TAU_V)
        x = np.zeros(L.input_size)
        x[L.x["P"]], x[L.x["D"]], x[L.x["V"]] = L.flatten(P), L.flatten(D), L.flatten(V)
        x[L.x["l"]] = np.linalg.norm(np.diff(P[5:], axis=0), axis=1).sum()
        x[L.x["s_prev"]], x[L.x["s_dot_prev"]] = self.joints
        if L.head:
            x[L.x["H"]] = L.flatten(head_window(self.heads[self.past], self.future[3], crouch, self.targets))
        y = self.predict(x)[0]
        stopped = self.y_prev is not None and np.linalg.norm(y - self.y_prev) < self.tau  # Eq. (5.4.2)'s units
        self.y_prev = y
        s_new = np.clip(y[L.y["s"]], self.robot.lower_limits, self.robot.upper_limits)
        if not stopped:
            self.yaw += float(y[L.y["yaw_rate"]][0]) * dt
        R = self.rz(self.yaw) @ np.diag([-1.0, -1.0, 1.0])
        position = self.base.step(R, s_new)
        self.facing_now = self.facing(R)
        self.xy = np.vstack([self.xy[1:], position[:2]])
        self.dirs = np.vstack([self.dirs[1:], self.facing_now])
        self.heads = np.vstack([self.heads[1:], self.head_feature(R, position)])
        self.future = [L.points(y[L.y[b]]) for b in ("P", "D", "V")] + [L.points(y[L.y["H"]]) if L.head else None]
        self.joints = (s_new, y[L.y["s_dot"]])
        self.poses.append(self.pose(R, position))
        self.stops.append(stopped)
        return x, y


def _joystick_script(n):
    """Moving sticks (tuples and arrays), held ones, stops, a recorded-path step, the crouch button."""
    out = []
    for k in range(n):
        if k < 100:
            m, f = (np.cos(k / 20), np.sin(k / 20)), (1.0, 0.4 * np.sin(k / 15))
            if k % 3 == 0:
                m, f = np.array(m), np.array(f)
        else:
            m, f = [((0.0, 0.0), (1.0, 0.0)), ((1.0, 0.0), (1.0, 0.0)), ((0.0, -1.0), (1.0, 0.0))][(k // 30) % 3]
        recorded = joystick.desired_trajectory((0.5, 0.2), (1, 0.1)) if k % 37 == 5 else None
        out.append((m, f, (k // 40) % 2 == 1, recorded))
    return out


def _head_model(seed=0):
    """A full-size crouching MANN (161 -> 113), random weights of a fixed seed, with the shipped upright
    model's z-score statistics for the blocks they share (the head block: about the Table 6.4 values)."""
    from adherent_lite.mann.features import HEAD_LAYOUT
    from adherent_lite.mann.model import load_pretrained_mann

    shipped = load_pretrained_mann()
    torch.manual_seed(seed)
    net = MANN(input_size=HEAD_LAYOUT.input_size, output_size=HEAD_LAYOUT.output_size)
    stats = []
    for name, blocks, n_head in (("x", HEAD_LAYOUT.x, 12), ("y", HEAD_LAYOUT.y, 6)):
        head = blocks["H"]
        for kind, head_value in (("mean", np.repeat([-0.06, 0.86], n_head)), ("std", np.full(2 * n_head, 0.05))):
            v = np.empty(head.stop + getattr(shipped, f"{name}_{kind}").numel())
            v[head], v[head.stop:] = head_value, getattr(shipped, f"{name}_{kind}").numpy()
            stats.append(v)
    net.set_normalization(*stats)
    with torch.no_grad():  # livelier than the default initialization: the robot moves and the stop matters
        for layer in net.layers:
            layer.weight.mul_(2.0)
    return net.eval()


@pytest.mark.parametrize("which", ["shipped upright", "crouching, seed 0"])
def test_200_steps_equal_the_plain_reference_loop(which):
    from adherent_lite.mann.model import load_pretrained_mann

    model = load_pretrained_mann() if which == "shipped upright" else _head_model()
    gen, ref = TrajectoryGenerator(model, stop_threshold=0.2), ReferenceGenerator(model, stop_threshold=0.2)
    for m, f, crouch, desired in _joystick_script(200):
        crouch = crouch and gen.crouching
        gen.step(m, f, desired=desired, crouch=crouch)
        x, y = ref.step(m, f, crouch=crouch, desired=desired)
        assert np.allclose(gen.last_input, x, rtol=0, atol=1e-9)
    traj = gen.trajectory()
    assert np.allclose(traj.base_poses, np.array(ref.poses), rtol=0, atol=1e-9)
    assert np.allclose(traj.joint_positions[-1], ref.joints[0], rtol=0, atol=1e-9)
    assert np.allclose(traj.joint_velocities[-1], ref.joints[1], rtol=0, atol=1e-9)
    assert traj.metadata["stopped"].tolist() == ref.stops
    assert 0 < sum(ref.stops) < 200  # the threshold makes the detection matter, not always or never


def test_sample_predictor_equals_predict_to_float32_rounding():
    from adherent_lite.mann.model import SamplePredictor, load_pretrained_mann

    torch.manual_seed(1)
    models = [load_pretrained_mann(), _head_model(), MANN(**SMALL),
              MANN(input_size=20, output_size=7, n_experts=3, hidden=(24, 8, 16), gating_hidden=(5,),
                   gating_indices=(0, 3, 5))]
    rng = np.random.default_rng(0)
    for model in models:
        model.eval()
        predict = SamplePredictor(model)
        for x in rng.normal(size=(40, model.input_size)) * 2 + model.x_mean.numpy():
            y, theta, y_z = predict(x)
            y_ref, theta_ref = model.predict(x, return_blending=True)
            assert y.dtype == theta.dtype == np.float64 and y_z.dtype == np.float32
            z_ref = (y_ref - model.y_mean.numpy()) / model.y_std.numpy()  # compared where all outputs weigh alike
            assert np.abs(y_z - z_ref).max() <= 1e-5 * (1 + np.abs(z_ref).max())
            assert np.allclose(theta, theta_ref, rtol=0, atol=5e-6)  # softmax of float32 logits (|logit| up to ~20 here)
            assert np.array_equal(y_z * model.y_std.numpy() + model.y_mean.numpy(), y.astype(np.float32))
    with pytest.raises(TypeError, match="model must be a MANN"):
        SamplePredictor(torch.nn.Linear(3, 3))


def test_stop_detection_with_the_shipped_model():
    """Stand 1 s, walk 4 s, stop 4 s, stick released facing left 3 s (a stop request), stop 3 s: the stop
    (||y_i - y_{i-1}|| < 0.05 in the units of Eq. 5.4.2) fires while the robot stands at the start and,
    the shipped model being fine-tuned to stop (mann.rollout), again in the later stop phases; never
    while the base moves faster than 0.25 m/s (it does fire in the first half second of walking, while
    the robot has hardly started); where it fires the yaw does not move."""
    from adherent_lite.mann.model import load_pretrained_mann

    script = [("stand", 1, (0.0, 0.0), (1.0, 0.0)), ("walk", 4, (1.0, 0.0), (1.0, 0.0)),
              ("stop", 4, (0.0, 0.0), (1.0, 0.0)), ("stop", 3, (0.0, 0.0), (0.0, 1.0)),
              ("stop", 3, (0.0, 0.0), (1.0, 0.0))]
    gen = TrajectoryGenerator(load_pretrained_mann())
    phases = []
    for name, seconds, motion, facing in script:
        for _ in range(60 * seconds):
            gen.step(motion, facing)
            phases.append(name)
    traj = gen.trajectory()
    phases, stopped = np.array(phases), traj.metadata["stopped"][1:]
    assert stopped[phases == "stand"].sum() >= 5 and stopped[phases == "stop"].sum() >= 30
    xy = traj.base_positions[:, :2]
    speed = np.hypot(*(xy[11:] - xy[1:-10]).T) * 6  # over the 1/6 s from each generated frame on
    assert not stopped[:len(speed)][speed > 0.25].any()
    yaw = np.arctan2(-traj.base_poses[:, 1, 0], -traj.base_poses[:, 0, 0])
    assert np.all(np.diff(yaw)[stopped] == 0)


def test_from_recording_rebuilds_the_features_of_that_frame():
    """Started from frame k of a retargeted clip and given the clip's own future, the first input the
    generator builds is the features' row for frame k: the past and future path (P, D, V) to the
    current velocity (a backward difference in the generator, central in the features), the path
    length, and the joint state s_k, which the features hold in the row of frame k + 1."""
    from adherent_lite.mann.features import CURRENT, build_features, feature_frames
    from adherent_lite.mann.model import load_pretrained_mann
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    traj = retarget(generate_clip("mixed", 12.0, seed=3).motion, icub(), progress=False)
    X, _ = build_features(traj)
    frames = feature_frames(traj.n_frames)
    model = load_pretrained_mann()
    for k in (frames[0] + 1, frames[0] + 200, frames[-2]):
        gen = TrajectoryGenerator.from_recording(model, traj, k)
        row = X[k - frames[0]]
        P, D, V = (LAYOUT.points(row[LAYOUT.x[b]])[CURRENT + 1:] for b in ("P", "D", "V"))
        gen.step(desired=joystick.DesiredTrajectory(P, D, V, 0.0, False))
        x = gen.last_input
        skip = [LAYOUT.x["V"].start + CURRENT, LAYOUT.x["V"].start + 12 + CURRENT]  # current velocity, x and y
        path = [i for i in range(LAYOUT.x["P"].start, LAYOUT.x["l"].stop) if i not in skip]
        np.testing.assert_allclose(x[path], row[path], atol=1e-9)
        nxt = X[k - frames[0] + 1]
        for b in ("s_prev", "s_dot_prev"):
            np.testing.assert_allclose(x[LAYOUT.x[b]], nxt[LAYOUT.x[b]], atol=1e-12)
        assert np.allclose(gen.states[0].base_pose[:2, 3], traj.base_poses[k, :2, 3])
    with pytest.raises(ValueError, match="frame must have a full feature window"):
        TrajectoryGenerator.from_recording(model, traj, frames[0])
    # with the head block: the generated past head features are the recording's too
    from adherent_lite.mann.features import HEAD_LAYOUT

    Xh, _ = build_features(traj, head=True)
    k = frames[0] + 100
    gen = TrajectoryGenerator.from_recording(_head_model(), traj, k)
    gen.step((0.0, 0.0), (1.0, 0.0))
    H = HEAD_LAYOUT.points(gen.last_input[HEAD_LAYOUT.x["H"]])[:CURRENT + 1]
    np.testing.assert_allclose(H, HEAD_LAYOUT.points(Xh[k - frames[0], HEAD_LAYOUT.x["H"]])[:CURRENT + 1], atol=1e-9)


def test_prepare_then_advance_is_a_step_and_restart_checks_its_input():
    """step = prepare + the network + advance (a network outside the generator, e.g. one being
    trained, gets the same input and gives the same frame); advance needs a prepared input;
    restart rejects a frame without the recorded past it needs and a features row of another size."""
    from adherent_lite.mann.features import build_features
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget
    from adherent_lite.robots import icub

    net = MANN(**SMALL)
    a, b = TrajectoryGenerator(net), TrajectoryGenerator(net)
    for _ in range(5):
        state = a.step((1.0, 0.0), (1.0, 0.0))
        x = b.prepare((1.0, 0.0), (1.0, 0.0))
        np.testing.assert_allclose(x, a.last_input, atol=1e-5)  # the two networks agree to float32 rounding
        other = b.advance(net.predict(x))
        np.testing.assert_allclose(other.base_pose, state.base_pose, atol=1e-5)
    with pytest.raises(RuntimeError, match="prepare"):
        b.advance(net.predict(x))
    traj = retarget(generate_clip("forward", 4.0, seed=0).motion, icub(), progress=False)
    X, _ = build_features(traj)
    with pytest.raises(ValueError, match="frame must leave 51"):
        b.restart(traj, 20, X[0])
    with pytest.raises(ValueError, match="features_row"):
        b.restart(traj, 60, X[0, :100])
