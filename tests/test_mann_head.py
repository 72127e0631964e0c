"""Tests of adherent_lite.mann.head: the crouching head features of thesis §6.3.2 and Table 6.4."""

import numpy as np
import pytest

from adherent_lite.mann import head as Hd
from adherent_lite.retarget.trajectory import RetargetedTrajectory
from adherent_lite.rigid import axis_rotation


@pytest.fixture(scope="module")
def robot():
    from adherent_lite.robots import icub

    return icub()


def still_trajectory(base_z, s=None):
    """A trajectory standing at the origin facing world +x, base height ``base_z`` (N,)."""
    N = len(base_z)
    H = np.tile(np.eye(4), (N, 1, 1))
    H[:, :3, :3] = np.diag([-1.0, -1.0, 1.0])
    H[:, 2, 3] = base_z
    S = np.zeros((N, 32)) if s is None else s
    t = np.arange(N) / 60
    return RetargetedTrajectory(t=t, base_poses=H, joint_positions=S, joint_velocities=np.gradient(S, t, axis=0),
                                support_foot=np.array(["left"] * N), support_vertex=np.zeros(N, int),
                                contact_points=np.zeros((N, 3)), orientation_errors=np.zeros((N, 12)))


def test_head_positions_match_the_from_scratch_tree(robot):
    from adherent_lite.multibody import KinematicTree

    tree = KinematicTree.from_robot(robot)
    rng = np.random.default_rng(0)
    H = np.tile(np.eye(4), (3, 1, 1))
    H[:, :3, :3] = [axis_rotation("z", a) @ axis_rotation("y", b) for a, b in rng.normal(size=(3, 2))]
    H[:, :3, 3] = rng.normal(size=(3, 3))
    S = np.array([robot.random_joints(k) for k in range(3)])
    x_h = Hd.head_positions_of(H, S, robot)
    for k in range(3):
        np.testing.assert_allclose(x_h[k], tree.forward_kinematics(H[k], S[k], "head")[:3, 3], atol=1e-10)


def test_head_features_closed_form():
    H = np.eye(4)
    H[:3, :3] = axis_rotation("z", 0.5) @ axis_rotation("y", 0.3)
    H[:3, 3] = [1.0, 2.0, 0.6]
    local = np.array([-0.2, 0.05, 0.4])  # head in the base frame
    x_h = H[:3, :3] @ local + H[:3, 3]
    np.testing.assert_allclose(Hd.head_features_of(H[None], x_h[None]), [[-0.2, x_h[2]]], atol=1e-12)


def test_statistics_by_hand(robot):
    z = np.r_[np.full(30, 0.6), np.full(20, 0.45)]
    traj = still_trajectory(z)
    crouched = np.arange(50) >= 30
    st = Hd.head_statistics(traj, crouched, robot=robot)
    upright = Hd.head_features(traj, robot)[0]
    assert st["frames"] == (20, 30)
    np.testing.assert_allclose(st["upright"], upright, atol=1e-12)
    np.testing.assert_allclose(st["crouched"], upright - [0.0, 0.15], atol=1e-12)
    np.testing.assert_allclose(st["difference"], [0.0, 0.15], atol=1e-12)
    walking = np.arange(50) % 2 == 0  # the mask is honoured
    assert Hd.head_statistics(traj, crouched, walking, robot)["frames"] == (10, 15)


def test_synthetic_crouch_retargets_like_table_6_4(robot):
    """The synthetic crouch (mocap.synth) retargeted: the head drops and leans as in Table 6.4 (left)."""
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget

    clip = generate_clip("forward", 30.0, seed=0, crouched=True)
    traj = retarget(clip.motion, robot, progress=False)
    c = clip.commands.crouch
    st = Hd.head_statistics(traj, c > 0.5, ~clip.standing & ((c > 0.55) | (c < 0.05)), robot)
    thesis = Hd.TABLE_6_4_RETARGETED
    np.testing.assert_allclose(st["difference"], thesis["difference"], atol=0.02)
    assert st["upright"][1] == pytest.approx(thesis["upright"][1], abs=0.02)  # upright head height 0.859 m
    assert st["crouched"][0] < st["upright"][0] - 0.08  # base x points back: more negative = leaning forward


def test_bad_input_gives_clear_errors(robot):
    traj = still_trajectory(np.full(10, 0.6))
    with pytest.raises(TypeError, match="trajectory must be a RetargetedTrajectory"):
        Hd.head_features({"t": traj.t})
    with pytest.raises(ValueError, match=r"crouched must be a boolean array of shape \(10,\)"):
        Hd.head_statistics(traj, np.zeros(9, bool), robot=robot)
    with pytest.raises(ValueError, match="crouched must be a boolean"):
        Hd.head_statistics(traj, np.zeros(10), robot=robot)
    with pytest.raises(ValueError, match="no crouched walking frames"):
        Hd.head_statistics(traj, np.zeros(10, bool), robot=robot)
    with pytest.raises(ValueError, match="head_positions must have shape"):
        Hd.head_features_of(traj.base_poses, np.zeros((10, 2)))
    with pytest.raises(ValueError, match="joint_positions must have shape"):
        Hd.head_positions_of(traj.base_poses, np.zeros((10, 31)), robot)
