"""Retargeting (thesis §5.1.1, §5.3): calibration, Eq. 5.1.1 targets, the orientation-IK QP against
three solvers, ground-truth recovery, the kinematically feasible base (Eq. 5.3.1) checked with an
independent forward kinematics, the WBGR base's swaying, saving, the real CMU clip and the CLI."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from adherent_lite.mocap import CMU_CLIP, read_bvh, shared_mocap_dir, write_bvh
from adherent_lite.mocap.synth import generate_clip
from adherent_lite.kinematics import PinocchioKinematics
from adherent_lite.retarget import (CORRESPONDENCES, TARGET_LINKS, Calibration, OrientationIK,
                                    RetargetedTrajectory, joint_limit_violations, link_targets, retarget,
                                    retarget_main, robot_reference_joints, support_sliding, swaying)
from adherent_lite.retarget.wbgr import WBGR_SEGMENTS, closest_yaw, human_motion_from_robot
from adherent_lite.robots import icub

CMU = shared_mocap_dir() / CMU_CLIP if shared_mocap_dir() else None
GROUND_TRUTH_TOL = 1e-5  # rad: joint angles recovered from a BVH made from a known iCub trajectory


@pytest.fixture(scope="module")
def robot():
    return icub()


@pytest.fixture(scope="module")
def clip():
    return generate_clip("mixed", duration=16.0, seed=3)


@pytest.fixture(scope="module")
def trajectories(robot, clip):
    return {base: retarget(clip.motion, robot, base=base) for base in ("feasible", "wbgr")}


def test_calibration_maps_the_human_n_pose_to_the_robot_n_pose(robot, clip):
    cal = Calibration.from_motion(clip.motion, robot)
    kin = PinocchioKinematics.from_robot(robot)
    H = np.eye(4)
    H[:3, :3] = Rotation.from_euler("z", np.pi).as_matrix()
    for i, seg in enumerate(WBGR_SEGMENTS):
        R_robot = kin.forward_kinematics(H, np.zeros(32), CORRESPONDENCES[seg])[:3, :3]
        # synthetic skeleton: N-pose orientations are the identity, so ᴴR_R = ᴵR_R,ref
        np.testing.assert_allclose(cal.rotations[i], R_robot, atol=1e-12)
        np.testing.assert_allclose(cal.human_reference[i], np.eye(3), atol=1e-12)


def test_targets_are_eq_5_1_1(robot, clip):
    cal = Calibration.from_motion(clip.motion, robot)
    T = link_targets(clip.motion, cal, flat_feet=False, straight_head=False)
    k = 321
    for i, seg in enumerate(WBGR_SEGMENTS):
        np.testing.assert_allclose(T[k, i], clip.motion.orientation(seg)[k] @ cal.rotations[i], atol=1e-12)
    flat = link_targets(clip.motion, cal)
    sole = robot.model.frames[robot.frame_id("l_sole")].placement.rotation
    foot = robot.model.frames[robot.frame_id("l_foot")].placement.rotation
    z_sole = (flat[:, WBGR_SEGMENTS.index("LeftFoot")] @ foot.T @ sole)[:, :, 2]
    np.testing.assert_allclose(z_sole, np.tile([0, 0, 1], (clip.motion.n_frames, 1)), atol=1e-12)


def test_closest_yaw_survives_a_toe_pointing_foot():
    R = Rotation.from_euler("ZY", [0.7, 1.5]).as_matrix()  # yaw 0.7, pitched 86°: x axis nearly vertical
    assert closest_yaw(R) == pytest.approx(0.7, abs=1e-12)


def test_ik_rotations_and_errors_are_in_world_axes(robot):
    """The IK works in base axes internally; its public link rotations and errors are world ones."""
    rng = np.random.default_rng(4)
    ik, kin = OrientationIK(robot), PinocchioKinematics.from_robot(robot)
    H = np.eye(4)
    H[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    s = robot.random_joints(rng)
    R = ik.link_rotations(H[:3, :3], s)
    np.testing.assert_allclose(R, [kin.forward_kinematics(H, s, link)[:3, :3] for link in ik.links], atol=1e-12)
    w = rng.normal(scale=0.3, size=(len(ik.links), 3))
    targets = Rotation.from_rotvec(w).as_matrix() @ R  # log(R_target R_iᵀ) = w_i
    np.testing.assert_allclose(ik.errors(H[:3, :3], s, targets), w, atol=1e-12)


def test_qp_solvers_agree(robot):
    rng = np.random.default_rng(0)
    A, b = rng.normal(size=(36, 32)), rng.normal(size=36)
    lo, hi = -np.full(32, 0.05), np.full(32, 0.05)  # many bounds active
    steps = {}
    for solver in ("osqp", "cvxpy", "bvls"):
        ik = OrientationIK(robot, solver=solver, damping=1e-3)
        steps[solver] = ik.qp_step(A, b, lo, hi)
    active = np.sum(np.isclose(np.abs(steps["bvls"]), 0.05))
    assert 5 <= active < 32
    np.testing.assert_allclose(steps["osqp"], steps["bvls"], atol=1e-6)
    np.testing.assert_allclose(steps["cvxpy"], steps["bvls"], atol=1e-6)
    # KKT: the gradient of the cost points outward on active bounds and vanishes on free ones
    g = A.T @ (A @ steps["bvls"] - b) + 1e-3 * steps["bvls"]
    free = ~np.isclose(np.abs(steps["bvls"]), 0.05)
    np.testing.assert_allclose(g[free], 0.0, atol=1e-8)
    assert np.all(g[~free] * np.sign(steps["bvls"][~free]) <= 1e-8)


def known_trajectory(robot, N=180):
    """A smooth iCub-like trajectory inside the joint limits (wrist pitch/yaw fixed: no target sees them)."""
    rng = np.random.default_rng(1)
    t = np.arange(N) / 60
    mid = {"hip_pitch": 0.3, "hip_roll": 0.15, "knee": -0.6, "ankle_pitch": -0.1, "shoulder_pitch": -0.3,
           "shoulder_roll": 0.5, "shoulder_yaw": 0.2, "elbow": 0.8}
    s_mid = np.array([next((v for k, v in mid.items() if n.endswith(k)), 0.0) for n in robot.joint_names])
    fixed = np.array(["wrist_pitch" in n or "wrist_yaw" in n for n in robot.joint_names])
    S = s_mid + np.where(fixed, 0.0, 0.3) * np.sin(2 * np.pi * rng.uniform(0.3, 1.0, 32) * t[:, None]
                                                   + rng.uniform(0, 2 * np.pi, 32))
    S = np.clip(S, robot.lower_limits + 0.05, robot.upper_limits - 0.05)
    H = np.tile(np.eye(4), (N, 1, 1))
    H[:, :3, :3] = Rotation.from_euler("ZYX", np.column_stack([np.pi + 0.3 * np.sin(t), 0.1 * np.sin(2 * t),
                                                               0.05 * np.cos(3 * t)])).as_matrix()
    H[:, 0, 3], H[:, 2, 3] = 0.5 * t, 0.6
    return t, H, S, fixed


def test_ground_truth_joint_angles_are_recovered(robot, tmp_path):
    t, H, S, fixed = known_trajectory(robot)
    path = write_bvh(tmp_path / "known.bvh", human_motion_from_robot(robot, t, H, S))
    traj = retarget(read_bvh(path), robot, flat_feet=False, straight_head=False)
    err = np.abs(traj.joint_positions - S)
    assert err[:, ~fixed].max() < GROUND_TRUTH_TOL
    np.testing.assert_allclose(traj.joint_positions[:, fixed], 0.0, atol=1e-12)  # untouched from the N-pose
    np.testing.assert_allclose(traj.base_rotations, H[:, :3, :3], atol=1e-6)
    assert traj.orientation_errors.max() < 1e-5


def sole_vertices_independent(robot, traj):
    """World positions (N, 8, 3) of the sole corners via kinematics.PinocchioKinematics (validated path)."""
    kin = PinocchioKinematics.from_robot(robot)
    out = []
    for H, s in zip(traj.base_poses, traj.joint_positions):
        v = []
        for foot in ("left", "right"):
            rect = robot.sole_rectangle(foot)
            Hs = kin.forward_kinematics(H, s, rect.frame)
            v.append(rect.corners() @ Hs[:3, :3].T + Hs[:3, 3])
        out.append(np.concatenate(v))
    return np.array(out)


def test_feasible_base_keeps_the_support_vertex_fixed(robot, trajectories):
    traj = trajectories["feasible"]
    V = sole_vertices_independent(robot, traj)
    N = traj.n_frames
    support = V[np.arange(N), traj.support_vertex]
    np.testing.assert_allclose(support, traj.contact_points, atol=1e-9)  # Eq. (5.3.1)
    runs = np.split(np.arange(N), np.flatnonzero(np.diff(traj.support_vertex)) + 1)
    drift = [np.linalg.norm(support[r, :2] - support[r[0], :2], axis=1).max() for r in runs]
    assert len(runs) > 10 and max(drift) < 1e-3  # < 1 mm per stance
    # the contact is the lowest vertex (up to the switching hysteresis) and on the ground
    assert np.all(support[:, 2] <= V[:, :, 2].min(axis=1) + 1e-4 + 1e-12)
    assert np.abs(support[:, 2]).max() < 1e-9 and V[:, :, 2].min() > -2e-4
    assert set(np.unique(traj.support_foot)) == {"left", "right"}
    assert support_sliding(robot, traj).max_drift < 1e-9
    assert swaying(robot, traj)["ratio"] == pytest.approx(1.0, abs=1e-6)


def test_wbgr_base_slides_and_sways(robot, trajectories, clip):
    traj = trajectories["wbgr"]
    np.testing.assert_allclose(np.diff(traj.base_positions, axis=0), np.diff(clip.motion.position("Pelvis"), axis=0),
                               atol=1e-12)
    assert support_sliding(robot, traj).max_drift > 0.05
    assert swaying(robot, traj)["ratio"] > 1.3  # the base runs ahead of what the robot's legs account for
    feasible = trajectories["feasible"]
    np.testing.assert_allclose(traj.joint_positions, feasible.joint_positions)  # same WBGR joints


def test_velocities_limits_and_save_load(robot, trajectories, tmp_path):
    traj = trajectories["feasible"]
    np.testing.assert_allclose(traj.joint_velocities[5], (traj.joint_positions[6] - traj.joint_positions[4]) / (2 / 60),
                               atol=1e-9)
    assert joint_limit_violations(robot, traj.joint_positions) == {}
    path = traj.save(tmp_path / "traj.npz")
    back = RetargetedTrajectory.load(path)
    for name in ("t", "base_poses", "joint_positions", "joint_velocities", "support_vertex", "contact_points",
                 "orientation_errors"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert back.support_foot.tolist() == traj.support_foot.tolist()
    assert back.joint_names == robot.joint_names and back.link_names == TARGET_LINKS
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="not a RetargetedTrajectory"):
        RetargetedTrajectory.load(tmp_path / "other.npz")


def test_validation(robot, clip):
    m = clip.motion.slice(0, 5)
    with pytest.raises(ValueError, match="base must be one of"):
        retarget(m, robot, base="pelvis")
    with pytest.raises(ValueError, match="solver must be one of"):
        retarget(m, robot, solver="gurobi")
    with pytest.raises(ValueError, match="not targets"):
        retarget(m, robot, weights={"l_hand": 1.0})
    with pytest.raises(ValueError, match="non-negative"):
        OrientationIK(robot, weights={"chest": -1.0})
    ik = OrientationIK(robot)
    with pytest.raises(ValueError, match="targets must be finite with shape"):
        ik.solve(np.eye(3), np.zeros((11, 3, 3)), np.zeros(32))
    with pytest.raises(ValueError, match="R_base must be a rotation"):
        ik.solve(2 * np.eye(3), np.tile(np.eye(3), (12, 1, 1)), np.zeros(32))
    with pytest.raises(ValueError, match="s0 must have shape"):
        ik.solve(np.eye(3), np.tile(np.eye(3), (12, 1, 1)), np.zeros(31))
    with pytest.raises(TypeError, match="Calibration"):
        retarget(m, robot, calibration=np.eye(3))
    from dataclasses import replace

    with pytest.raises(ValueError, match="matches no known WBGR segment map"):
        retarget(replace(m, names=tuple(n + "_x" for n in m.names), segment_map=None), robot)
    with pytest.raises(ValueError, match="support_foot"):
        RetargetedTrajectory(t=[0.0, 1.0], base_poses=np.tile(np.eye(4), (2, 1, 1)), joint_positions=np.zeros((2, 32)),
                             joint_velocities=np.zeros((2, 32)), support_foot=np.array(["left", "up"]),
                             support_vertex=np.zeros(2, int), contact_points=np.zeros((2, 3)),
                             orientation_errors=np.zeros((2, 12)))


@pytest.mark.parametrize("w", [1e-3, 1.0, 1e3])
def test_weights_change_the_compromise(robot, w):
    """A foot target yawed by ψ about the vertical conflicts with its leg's targets: the ankle cannot yaw,
    so only the hip yaw helps, and it turns the upper leg, lower leg and foot alike. The weighted least
    squares over that one angle x, min w (ψ − x)² + x² + x², gives x = ψ w / (w + 2): foot error
    2ψ / (w + 2), leg errors ψ w / (w + 2) — weights that were ignored would give ψ/3 and ψ/3 at every w."""
    psi = 0.4
    R_base, s0 = np.eye(3), robot_reference_joints(robot)
    targets = OrientationIK(robot).link_rotations(R_base, s0)
    foot = TARGET_LINKS.index("l_foot")
    targets[foot] = targets[foot] @ Rotation.from_rotvec([0.0, 0.0, psi]).as_matrix()
    reached = OrientationIK(robot).solve(R_base, targets, s0)[1]
    _, err, _ = OrientationIK(robot, weights={"l_foot": w}).solve(R_base, targets, s0)
    legs = [TARGET_LINKS.index(name) for name in ("l_upper_leg", "l_lower_leg")]
    assert err[foot] == pytest.approx(2 * psi / (w + 2), abs=1e-3)
    np.testing.assert_allclose(err[legs], psi * w / (w + 2), atol=1e-3)
    others = [i for i in range(len(TARGET_LINKS)) if i != foot and i not in legs]
    np.testing.assert_allclose(err[others], reached[others], atol=1e-6)  # the other limbs do not take part


@pytest.mark.skipif(CMU is None or not CMU.is_file(), reason="real CMU clip not available")
def test_cmu_clip_retargets_within_limits(robot):
    motion = read_bvh(CMU).resample(60)
    traj = retarget(motion, robot)
    assert traj.n_frames == 498
    assert joint_limit_violations(robot, traj.joint_positions) == {}
    assert support_sliding(robot, traj).max_drift < 1e-3
    assert np.degrees(np.median(traj.orientation_errors)) < 10.0
    moved = np.linalg.norm(traj.base_positions[-1, :2] - traj.base_positions[0, :2])
    assert 0.8 < moved < 3.0  # iCub covers less ground than the 2.6 m the subject walked


def test_cli(tmp_path, capsys):
    clip = generate_clip("forward", duration=5.0, seed=0)
    src = clip.save(tmp_path / "in.bvh")
    assert retarget_main([str(src), str(tmp_path / "out.npz"), "--quiet", "--mirror"]) == 0
    out = RetargetedTrajectory.load(tmp_path / "out.npz")
    assert out.n_frames == 300 and "mirror" in out.source
    assert "joint-limit violations: 0" in capsys.readouterr().out
