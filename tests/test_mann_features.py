"""Tests of adherent_lite.mann.features (thesis Eqs. 5.4.1–5.4.2)."""

from dataclasses import replace

import numpy as np
import pytest

from adherent_lite.mann import features as F
from adherent_lite.mann.features import (HEAD_LAYOUT, LAYOUT, WINDOW_OFFSETS, WINDOW_TIMES, build_features,
                                         feature_frames, feature_layout)
from adherent_lite.retarget.trajectory import RetargetedTrajectory
from adherent_lite.rigid import axis_rotation

R_ICUB_FORWARD = np.diag([-1.0, -1.0, 1.0])  # root_link's -x along world +x, z up


@pytest.fixture(scope="module")
def robot():
    from adherent_lite.robots import icub

    return icub()


def planar_trajectory(positions_xy, yaw, fps=F.FPS, s=None):
    """A trajectory whose base follows ``positions_xy`` with heading ``yaw`` (joints at zero: chest ∥ base)."""
    N = len(yaw)
    H = np.tile(np.eye(4), (N, 1, 1))
    H[:, :3, :3] = np.array([axis_rotation("z", a) for a in yaw]) @ R_ICUB_FORWARD
    H[:, :2, 3] = positions_xy
    H[:, 2, 3] = 0.6
    S = np.zeros((N, 32)) if s is None else s
    t = np.arange(N) / fps
    return RetargetedTrajectory(t=t, base_poses=H, joint_positions=S, joint_velocities=np.gradient(S, t, axis=0),
                                support_foot=np.array(["left"] * N), support_vertex=np.zeros(N, int),
                                contact_points=np.zeros((N, 3)), orientation_errors=np.zeros((N, 12)))


@pytest.fixture(scope="module")
def clips(robot):
    """A short synthetic mixed clip retargeted, and its mirror (thesis §5.2.1) retargeted."""
    from adherent_lite.mocap import mirror_motion
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget

    motion = generate_clip("mixed", duration=4.0, seed=3).motion
    return retarget(motion, robot, progress=False), retarget(mirror_motion(motion), robot, progress=False)


def blocks(X, Y):
    """Window blocks as (n, k, 2) points, plus the other blocks, keyed like LAYOUT."""
    out = {f"x{b}": LAYOUT.points(X[:, LAYOUT.x[b]]) for b in "PDV"}
    out.update({f"y{b}": LAYOUT.points(Y[:, LAYOUT.y[b]]) for b in "PDV"})
    out.update({f"x{b}": X[:, LAYOUT.x[b]] for b in ("l", "s_prev", "s_dot_prev")})
    out.update({f"y{b}": Y[:, LAYOUT.y[b]] for b in ("s", "s_dot", "yaw_rate")})
    return out


def test_layout_sizes_and_names():
    assert (LAYOUT.input_size, LAYOUT.output_size) == (137, 101)
    for blocks_ in (LAYOUT.x, LAYOUT.y):
        slices = list(blocks_.values())
        assert slices[0].start == 0 and all(a.stop == b.start for a, b in zip(slices, slices[1:]))
    layout = feature_layout()
    assert len(layout.input_names) == 137 and len(set(layout.input_names)) == 137
    assert len(layout.output_names) == 101 and layout.output_names[-1] == "yaw_rate"
    assert layout.input_names[LAYOUT.x["s_prev"]][0] == "s_prev[l_hip_pitch]"
    np.testing.assert_allclose(WINDOW_TIMES, (np.arange(12) - 5) / 6)
    assert feature_frames(200).tolist() == list(range(50, 139))
    pts = np.arange(24.0).reshape(12, 2)
    np.testing.assert_array_equal(LAYOUT.points(LAYOUT.flatten(pts)), pts)
    assert LAYOUT.flatten(pts)[:3].tolist() == [0.0, 2.0, 4.0]  # vec by rows: all x first


def test_straight_constant_speed_walk_closed_form():
    v, heading, alpha = 0.4, 0.7, np.radians(30)  # walk at 30 deg left of the facing direction
    N = 200
    t = np.arange(N) / F.FPS
    xy = 1.5 + v * t[:, None] * np.array([np.cos(heading + alpha), np.sin(heading + alpha)])
    X, Y = build_features(planar_trajectory(xy, np.full(N, heading)))
    b = blocks(X, Y)
    direction = np.array([np.cos(alpha), np.sin(alpha)])
    np.testing.assert_allclose(b["xP"], np.broadcast_to(v * WINDOW_TIMES[:, None] * direction, b["xP"].shape),
                               atol=1e-12)
    np.testing.assert_allclose(b["xD"], np.broadcast_to([1.0, 0.0], b["xD"].shape), atol=1e-12)
    np.testing.assert_allclose(b["xV"], np.broadcast_to(v * direction, b["xV"].shape), atol=1e-12)
    np.testing.assert_allclose(b["xl"], v * 1.0, atol=1e-12)
    np.testing.assert_allclose(b["yP"], b["xP"][:, 6:], atol=1e-12)
    np.testing.assert_allclose(b["yyaw_rate"], 0.0, atol=1e-12)


def test_circular_walk_closed_form():
    """Facing the tangent of a circle of radius rho at yaw rate w: P, D, V, l and ḃ in closed form."""
    rho, w, N = 1.2, 0.5, 240
    t = np.arange(N) / F.FPS
    yaw = w * t
    xy = rho * np.stack([np.sin(yaw), 1 - np.cos(yaw)], axis=1)
    X, Y = build_features(planar_trajectory(xy, yaw))
    b = blocks(X, Y)
    a = w * WINDOW_TIMES
    np.testing.assert_allclose(b["xP"][0], rho * np.stack([np.sin(a), 1 - np.cos(a)], 1), atol=1e-12)
    np.testing.assert_allclose(b["xD"][0], np.stack([np.cos(a), np.sin(a)], 1), atol=1e-12)
    # central differences at 60 Hz: speed rho sin(w dt) / dt (one-sided at frame 0, in sample 0's window)
    speed = rho * np.sin(w / F.FPS) * F.FPS
    np.testing.assert_allclose(b["xV"][1], speed * np.stack([np.cos(a), np.sin(a)], 1), atol=1e-12)
    np.testing.assert_allclose(b["xl"], 6 * 2 * rho * np.sin(w / 12), atol=1e-12)  # six chords of 1/6 s
    np.testing.assert_allclose(b["yyaw_rate"], w, atol=1e-9)


def test_rigid_planar_motion_invariance(clips):
    traj = clips[0]
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = axis_rotation("z", 2.1), [3.0, -7.0, 0.0]
    moved = replace(traj, base_poses=G @ traj.base_poses, contact_points=traj.contact_points @ G[:3, :3].T + G[:3, 3])
    X0, Y0 = build_features(traj)
    X1, Y1 = build_features(moved)
    np.testing.assert_allclose(X1, X0, atol=1e-9)
    np.testing.assert_allclose(Y1, Y0, atol=1e-9)


def test_consecutive_samples_agree(clips):
    X, Y = build_features(clips[0])
    b = blocks(X, Y)
    np.testing.assert_allclose(b["yP"][:-1], b["xP"][1:, 6:], atol=1e-12)
    np.testing.assert_allclose(b["yD"][:-1], b["xD"][1:, 6:], atol=1e-12)
    np.testing.assert_allclose(b["yV"][:-1], b["xV"][1:, 6:], atol=1e-12)
    np.testing.assert_array_equal(b["ys"][:-1], b["xs_prev"][1:])
    np.testing.assert_array_equal(b["ys_dot"][:-1], b["xs_dot_prev"][1:])
    np.testing.assert_allclose(b["xP"][:, 5], 0.0, atol=1e-12)  # the current point is L's origin...
    np.testing.assert_allclose(b["xD"][:, 5], np.broadcast_to([1.0, 0.0], (len(X), 2)), atol=1e-12)  # ...facing x
    np.testing.assert_allclose(b["xl"][:, 0], F.future_length(b["xP"]))
    np.testing.assert_array_equal(b["ys"], clips[0].joint_positions[feature_frames(clips[0].n_frames)])


def mirror_joints(names):
    """Joint permutation and signs of the sagittal mirror on iCub v2.7 (its left/right axes are mirrored)."""
    names = list(names)
    perm = [names.index({"l_": "r_", "r_": "l_"}.get(n[:2], n[:2]) + n[2:]) for n in names]
    sign = np.array([-1.0 if n in ("torso_roll", "torso_yaw", "neck_roll", "neck_yaw") else 1.0 for n in names])
    return np.array(perm), sign


def test_mirrored_trajectory_gives_mirrored_features(clips, robot):
    (X, Y), (Xm, Ym) = build_features(clips[0]), build_features(clips[1])
    b, m = blocks(X, Y), blocks(Xm, Ym)
    flip = np.array([1.0, -1.0])
    for key, tol in (("xP", 2e-3), ("xD", 1e-6), ("xV", 2e-2), ("yP", 2e-3), ("yD", 1e-6), ("yV", 2e-2)):
        np.testing.assert_allclose(m[key], b[key] * flip, atol=tol, err_msg=key)
    np.testing.assert_allclose(m["xl"], b["xl"], atol=1e-3)
    np.testing.assert_allclose(m["yyaw_rate"], -b["yyaw_rate"], atol=1e-6)
    perm, sign = mirror_joints(robot.joint_names)
    np.testing.assert_allclose(m["ys"], b["ys"][:, perm] * sign, atol=2e-3)
    np.testing.assert_allclose(m["xs_prev"], b["xs_prev"][:, perm] * sign, atol=2e-3)


# --- the crouching head block (thesis Eqs. 6.3.1/6.3.2) -------------------------------------------------


@pytest.fixture(scope="module")
def head_features(clips):
    """(X, Y) with the head block of the clip and of its mirror, and the plain (X, Y) of the clip."""
    return build_features(clips[0], head=True), build_features(clips[1], head=True), build_features(clips[0])


def test_head_layout_adds_the_h_block_in_front():
    assert (HEAD_LAYOUT.input_size, HEAD_LAYOUT.output_size) == (161, 113)
    assert (LAYOUT.input_size, LAYOUT.output_size) == (137, 101) and "H" not in LAYOUT.x
    assert HEAD_LAYOUT.x["H"] == slice(0, 24) and HEAD_LAYOUT.y["H"] == slice(0, 12)
    for plain, head, shift in ((LAYOUT.x, HEAD_LAYOUT.x, 24), (LAYOUT.y, HEAD_LAYOUT.y, 12)):
        assert list(head) == ["H", *plain]
        for name, sl in plain.items():
            assert head[name] == slice(sl.start + shift, sl.stop + shift)
    layout = feature_layout(head=True)
    assert len(set(layout.input_names)) == 161 and len(set(layout.output_names)) == 113
    assert layout.input_names[:2] == ("H_x[-0.833s]", "H_x[-0.667s]") and layout.input_names[12] == "H_z[-0.833s]"
    assert layout.output_names[11] == "H_z[+1.000s]" and layout.input_names[24:] == feature_layout().input_names


def test_head_option_only_adds_the_h_block(head_features):
    (X, Y), _, (X0, Y0) = head_features
    assert X.shape == (len(X0), 161) and Y.shape == (len(Y0), 113)
    np.testing.assert_array_equal(X[:, 24:], X0)
    np.testing.assert_array_equal(Y[:, 12:], Y0)
    H, H1 = LAYOUT.points(X[:, HEAD_LAYOUT.x["H"]]), LAYOUT.points(Y[:, HEAD_LAYOUT.y["H"]])
    np.testing.assert_array_equal(H1[:-1], H[1:, 6:])  # y's window is the future of the next sample's


def test_head_block_is_the_head_frame_by_pinocchio(robot, clips, head_features):
    from adherent_lite.kinematics import PinocchioKinematics

    traj, (X, Y) = clips[0], head_features[0]
    kin = PinocchioKinematics.from_robot(robot)
    frames = feature_frames(traj.n_frames)
    for n in (0, len(frames) // 2, len(frames) - 1):
        for j, offset in enumerate(WINDOW_OFFSETS):
            f = frames[n] + offset
            H_B = traj.base_poses[f]
            x_h = kin.forward_kinematics(H_B, traj.joint_positions[f], "head")[:3, 3]
            expected = [(np.linalg.inv(H_B) @ np.r_[x_h, 1.0])[0], x_h[2]]
            np.testing.assert_allclose(LAYOUT.points(X[n, HEAD_LAYOUT.x["H"]])[j], expected, atol=1e-10)
    assert np.all(X[:, HEAD_LAYOUT.x["H"]][:, 12:] > 0.7)  # an upright head at ~0.86 m


def test_head_block_is_invariant_to_a_rigid_planar_motion(clips, head_features):
    traj = clips[0]
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = axis_rotation("z", -2.4), [-5.0, 11.0, 0.0]
    moved = replace(traj, base_poses=G @ traj.base_poses, contact_points=traj.contact_points @ G[:3, :3].T + G[:3, 3])
    X1, Y1 = build_features(moved, head=True)
    np.testing.assert_allclose(X1, head_features[0][0], atol=1e-9)
    np.testing.assert_allclose(Y1, head_features[0][1], atol=1e-9)


def test_mirrored_trajectory_has_the_same_head_block(head_features):
    (X, Y), (Xm, Ym), _ = head_features
    np.testing.assert_allclose(Xm[:, HEAD_LAYOUT.x["H"]], X[:, HEAD_LAYOUT.x["H"]], atol=3e-3)
    np.testing.assert_allclose(Ym[:, HEAD_LAYOUT.y["H"]], Y[:, HEAD_LAYOUT.y["H"]], atol=3e-3)


def test_facing_direction_uses_base_minus_x_and_chest_plus_z():
    R_B = axis_rotation("z", 0.3) @ R_ICUB_FORWARD
    R_T = axis_rotation("z", 0.3) @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]])
    np.testing.assert_allclose(F.facing_directions(R_B, R_T), [np.cos(0.3), np.sin(0.3)], atol=1e-12)
    # chest turned 90 deg left of the base: the mean bisects them
    R_T_left = axis_rotation("z", np.pi / 2) @ R_T
    np.testing.assert_allclose(F.facing_directions(R_B, R_T_left), [np.cos(0.3 + np.pi / 4), np.sin(0.3 + np.pi / 4)],
                               atol=1e-12)
    with pytest.raises(ValueError, match="ground projection"):
        F.facing_directions(R_ICUB_FORWARD, np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0.0]]))  # chest turned back


def test_chest_rotation_matches_pinocchio_frame(robot, clips):
    from adherent_lite.kinematics import PinocchioKinematics

    traj = clips[0]
    kin = PinocchioKinematics.from_robot(robot)
    R = F.chest_rotations(traj.base_poses[:3], traj.joint_positions[:3], robot)
    for k in range(3):
        H = kin.forward_kinematics(traj.base_poses[k], traj.joint_positions[k], "chest")
        np.testing.assert_allclose(R[k], H[:3, :3], atol=1e-12)


def test_local_world_round_trip_and_signed_angle():
    rng = np.random.default_rng(0)
    p, o, d = rng.normal(size=(5, 12, 2)), rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    np.testing.assert_allclose(F.to_world(F.to_local(p, o, d), o, d), p, atol=1e-12)
    np.testing.assert_allclose(F.to_world(F.to_local(p, o, d, vectors=True), o, d, vectors=True), p, atol=1e-12)
    assert F.signed_angle([1.0, 0.0], [0.0, 2.0]) == pytest.approx(np.pi / 2)
    assert F.signed_angle([0.0, 1.0], [1.0, 0.0]) == pytest.approx(-np.pi / 2)
    with pytest.raises(ValueError, match="facing"):
        F.to_local(p, o, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="points must have shape"):
        F.to_local(np.zeros((5, 12, 3)), o, d)


def test_importing_mann_loads_no_heavy_dependency():
    import subprocess
    import sys

    code = "import sys, adherent_lite.mann; print([m for m in ('torch', 'pinocchio', 'pybullet') if m in sys.modules])"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"


def test_bad_input_gives_clear_errors():
    N = 200
    good = planar_trajectory(np.zeros((N, 2)), np.zeros(N))
    with pytest.raises(TypeError, match="trajectory must be a RetargetedTrajectory"):
        build_features({"t": good.t})
    short = planar_trajectory(np.zeros((111, 2)), np.zeros(111))
    with pytest.raises(ValueError, match="at least 112 frames"):
        build_features(short)
    build_features(planar_trajectory(np.zeros((112, 2)), np.zeros(112)))  # exactly enough: one sample
    with pytest.raises(TypeError, match="head must be True or False"):
        build_features(good, head="yes")
    with pytest.raises(ValueError, match="60 Hz"):
        build_features(planar_trajectory(np.zeros((N, 2)), np.zeros(N), fps=120))
    nan = planar_trajectory(np.zeros((N, 2)), np.zeros(N))
    nan.joint_positions[7, 3] = np.nan  # the arrays are writable: checked again here
    with pytest.raises(ValueError, match="joint_positions must be finite"):
        build_features(nan)
    with pytest.raises(ValueError, match="must be finite"):
        planar_trajectory(np.full((N, 2), np.nan), np.zeros(N))
