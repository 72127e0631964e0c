"""Tests of the stateful fast path adherent_lite.kinematics.Kinematics on iCub v2.7, against raw
pinocchio calls (written here independently), the from-scratch KinematicTree and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm

from adherent_lite import rigid
from adherent_lite.kinematics import Kinematics, pinocchio_configuration, pinocchio_velocity
from adherent_lite.multibody import KinematicTree, integrate_configuration
from adherent_lite.robots import icub

FRAMES = ["l_sole", "r_sole", "l_hand", "r_hand", "head", "chest", "root_link"]
TOL = 1e-9


@pytest.fixture(scope="module")
def robot():
    return icub()


@pytest.fixture(scope="module")
def kin(robot):
    return Kinematics.from_robot(robot)


@pytest.fixture(scope="module")
def tree(robot):
    return KinematicTree.from_robot(robot)


@pytest.fixture(scope="module")
def states(robot):
    """Random (H_base, s, nu): base rotation from a random rotation vector, s within limits, mixed nu."""
    rng = np.random.default_rng(7)
    out = []
    for _ in range(4):
        H = np.eye(4)
        H[:3, :3] = expm(rigid.hat(rng.normal(scale=2.0, size=3)))
        H[:3, 3] = rng.normal(size=3)
        out.append((H, rng.uniform(robot.lower_limits, robot.upper_limits), rng.normal(size=38)))
    return out


def q_pin(H, s):
    """pinocchio configuration written independently of the library: [p, quat (x, y, z, w), s]."""
    return np.concatenate([pin.SE3ToXYZQUAT(pin.SE3(H[:3, :3], H[:3, 3])), s])


def T_map(H):
    """(38, 38) T with ᴮν = T ν."""
    T = np.eye(38)
    T[:3, :3] = T[3:6, 3:6] = H[:3, :3].T
    return T


def test_queries_match_raw_pinocchio(robot, kin, states):
    model, data = robot.model, robot.model.createData()
    for H, s, nu in states:
        q, T = q_pin(H, s), T_map(H)
        kin.update(H, s, nu)
        pin.framesForwardKinematics(model, data, q)
        for f in FRAMES:
            fid = model.getFrameId(f)
            np.testing.assert_allclose(kin.frame_pose(f), data.oMf[fid].homogeneous, atol=TOL)
            J_lwa = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(kin.jacobian(f), J_lwa @ T, atol=TOL)
            np.testing.assert_allclose(kin.jacobian(f, "left"), pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL), atol=TOL)
            np.testing.assert_allclose(kin.frame_velocity(f), J_lwa @ T @ nu, atol=TOL)
        np.testing.assert_allclose(kin.angular_jacobians(FRAMES), [kin.jacobian(f)[3:] for f in FRAMES], atol=TOL)
        np.testing.assert_allclose(kin.frame_poses(FRAMES[:2]), [kin.frame_pose(f) for f in FRAMES[:2]], atol=0)
        np.testing.assert_allclose(kin.com(), pin.centerOfMass(model, data, q), atol=TOL)
        np.testing.assert_allclose(kin.com_jacobian(), pin.jacobianCenterOfMass(model, data, q) @ T, atol=TOL)
        pin.centerOfMass(model, data, q, T @ nu)
        np.testing.assert_allclose(kin.com_velocity(), data.vcom[0], atol=TOL)
        A = pin.computeCentroidalMap(model, data, q)
        np.testing.assert_allclose(kin.centroidal_momentum_matrix("left"), A, atol=TOL)
        np.testing.assert_allclose(kin.centroidal_momentum_matrix(), A @ T, atol=TOL)
        h = pin.computeCentroidalMomentum(model, data, q, T @ nu).vector
        np.testing.assert_allclose(kin.centroidal_momentum(), h, atol=1e-8)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(kin.mass_matrix("left"), M, atol=1e-10)
        np.testing.assert_allclose(kin.mass_matrix(), T.T @ M @ T, atol=1e-10)
        np.testing.assert_allclose(kin.bias_forces("left"), pin.nonLinearEffects(model, data, q, T @ nu), atol=1e-8)


def test_all_frames_and_tree(kin, tree, states):
    for H, s, _ in states[:2]:
        kin.update(H, s)
        np.testing.assert_allclose(kin.frame_poses(), tree.forward_kinematics_all(H, s), atol=TOL)
        np.testing.assert_allclose(kin.centroidal_momentum_matrix(), tree.centroidal_momentum_matrix(H, s), atol=TOL)
        np.testing.assert_allclose(kin.jacobian("l_sole"), tree.jacobian(H, s, "l_sole"), atol=TOL)
        wrenches = np.random.default_rng(3).normal(size=(2, 6)) * 50
        np.testing.assert_allclose(kin.centroidal_dynamics(["l_sole", "r_sole"], wrenches),
                                   tree.centroidal_dynamics(H, s, ["l_sole", "r_sole"], wrenches), atol=1e-8)


def test_velocities_match_finite_differences(robot, kin, states):
    """ẋ_CoM, the frame velocity and ᴳ̄h_lin / m from central differences along the mixed ν (Eq. 1.2.16)."""
    eps = 1e-6
    for H, s, nu in states[:2]:
        kin.update(H, s, nu)
        com_dot, v_hand = kin.com_velocity(), kin.frame_velocity("r_hand")
        plus = Kinematics.from_robot(robot).update(*integrate_configuration(H, s, nu, eps))
        minus = Kinematics.from_robot(robot).update(*integrate_configuration(H, s, nu, -eps))
        np.testing.assert_allclose(com_dot, (plus.com() - minus.com()) / (2 * eps), atol=1e-7)
        H_dot = (plus.frame_pose("r_hand") - minus.frame_pose("r_hand")) / (2 * eps)
        np.testing.assert_allclose(v_hand, rigid.mixed_velocity(kin.frame_pose("r_hand"), H_dot), atol=1e-7)
        np.testing.assert_allclose(kin.centroidal_momentum()[:3], robot.mass * com_dot, atol=1e-8)


def test_drift_terms_match_finite_differences(robot, kin, states):
    """J̇ν and J̇_CoM ν from central differences of the Jacobians along the mixed ν (ν̇ = 0)."""
    eps = 1e-6
    for H, s, nu in states[:2]:
        kin.update(H, s, nu)
        drift = {f: kin.jacobian_dot_nu(f) for f in ("l_sole", "r_hand", "root_link")}
        com_drift = kin.com_jacobian_dot_nu()
        plus = Kinematics.from_robot(robot).update(*integrate_configuration(H, s, nu, eps))
        minus = Kinematics.from_robot(robot).update(*integrate_configuration(H, s, nu, -eps))
        for f, value in drift.items():
            np.testing.assert_allclose(value, (plus.jacobian(f) - minus.jacobian(f)) @ nu / (2 * eps), atol=1e-6)
        np.testing.assert_allclose(com_drift, (plus.com_jacobian() - minus.com_jacobian()) @ nu / (2 * eps), atol=1e-6)
        np.testing.assert_allclose(drift["root_link"], 0.0, atol=1e-12)  # [ṗ_B; ω_B] is part of ν, constant


def test_left_velocity_input_equals_mixed(kin, states):
    H, s, nu = states[0]
    h_mixed = kin.update(H, s, nu).centroidal_momentum()
    h_left = kin.update(H, s, pinocchio_velocity(H, nu), representation="left").centroidal_momentum()
    np.testing.assert_allclose(h_left, h_mixed, atol=1e-10)
    np.testing.assert_allclose(kin.nu, nu, atol=1e-12)


def test_update_invalidates_caches_and_copies_inputs(kin, states):
    (H0, s0, _), (H1, s1, _) = states[:2]
    A0 = kin.update(H0, s0).centroidal_momentum_matrix()
    M0 = kin.mass_matrix()
    A1 = kin.update(H1, s1).centroidal_momentum_matrix()
    assert not np.allclose(A0, A1) and not np.allclose(M0, kin.mass_matrix())
    H, s = H1.copy(), s1.copy()
    pose = kin.update(H, s).frame_pose("l_sole")
    H[0, 3] += 1.0
    s[:] = 0.0
    np.testing.assert_allclose(kin.frame_pose("l_sole"), pose, atol=0)  # the update kept its own copy
    out = kin.centroidal_momentum_matrix()
    out[:] = 0.0
    assert np.any(kin.centroidal_momentum_matrix() != 0.0)  # callers get fresh arrays


def test_update_joints_keeps_the_base(robot, kin, states):
    (H, s0, nu), (_, s1, _) = states[:2]
    expected = Kinematics.from_robot(robot).update(H, s1)
    kin.update(H, s0, nu).update_joints(s1)
    assert kin.nu is None
    np.testing.assert_allclose(kin.frame_pose("r_hand"), expected.frame_pose("r_hand"), atol=1e-12)
    np.testing.assert_allclose(kin.jacobian("r_hand"), expected.jacobian("r_hand"), atol=1e-12)
    np.testing.assert_allclose(kin.centroidal_momentum_matrix(), expected.centroidal_momentum_matrix(), atol=1e-12)
    with pytest.raises(ValueError, match=r"s must have shape \(32,\)"):
        kin.update_joints(s1[:3])
    with pytest.raises(RuntimeError, match="before"):
        Kinematics.from_robot(robot).update_joints(s1)


def test_pinocchio_conversions(robot, states):
    H, s, nu = states[0]
    np.testing.assert_allclose(pinocchio_configuration(H, s), q_pin(H, s), atol=1e-12)
    np.testing.assert_allclose(pinocchio_velocity(H, nu), T_map(H) @ nu, atol=1e-12)
    np.testing.assert_allclose(robot.q_pin(H, s), q_pin(H, s), atol=1e-12)


def test_bad_input(robot, states):
    kin = Kinematics.from_robot(robot)
    with pytest.raises(RuntimeError, match=r"call update\(H_base, s\) before"):
        kin.jacobian("l_sole")
    with pytest.raises(RuntimeError, match="before"):
        kin.com()
    H, s, nu = states[0]
    bad_R = np.eye(4)
    bad_R[:3, :3] = np.diag([1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match=r"H_base\[:3, :3\] must be a rotation matrix.*det = -1"):
        kin.update(bad_R, s)
    skewed = H.copy()
    skewed[:3, :3] *= 1.001
    with pytest.raises(ValueError, match=r"H_base\[:3, :3\] must be a rotation matrix"):
        kin.update(skewed, s)
    with pytest.raises(ValueError, match="last row"):
        kin.update(np.vstack([H[:3], [0.0, 0.0, 0.1, 1.0]]), s)
    with pytest.raises(ValueError, match=r"H_base must have shape \(4, 4\)"):
        kin.update(np.eye(3), s)
    H_nan = H.copy()
    H_nan[1, 3] = np.nan
    with pytest.raises(ValueError, match="H_base must be finite"):
        kin.update(H_nan, s)
    with pytest.raises(ValueError, match=r"s must have shape \(32,\)"):
        kin.update(H, s[:31])
    with pytest.raises(ValueError, match="s must be finite"):
        kin.update(H, np.r_[np.inf, s[1:]])
    with pytest.raises(ValueError, match=r"nu must have shape \(38,\)"):
        kin.update(H, s, nu[:32])
    with pytest.raises(ValueError, match="nu must be finite"):
        kin.update(H, s, np.r_[nu[:-1], np.nan])
    with pytest.raises(ValueError, match="representation must be 'mixed'"):
        kin.update(H, s, nu, representation="body")
    with pytest.raises(TypeError, match="H_base must be a numeric array"):
        kin.update("eye", s)
    kin.update(H, s)
    with pytest.raises(RuntimeError, match=r"needs the system velocity: call update\(H_base, s, nu\)"):
        kin.com_velocity()
    for query in (kin.centroidal_momentum, kin.bias_forces, lambda: kin.frame_velocity("l_sole"),
                  lambda: kin.jacobian_dot_nu("l_sole"), kin.com_jacobian_dot_nu):
        with pytest.raises(RuntimeError, match="needs the system velocity"):
            query()
    with pytest.raises(ValueError, match="unknown frame 'l_sloe'.*'l_sole'"):
        kin.frame_pose("l_sloe")
    with pytest.raises(ValueError, match="unknown frame 'nope'"):
        kin.frame_poses(["l_sole", "nope"])
    with pytest.raises(TypeError, match="frame name must be a string"):
        kin.jacobian(3)
    with pytest.raises(TypeError, match="frames must be a sequence"):
        kin.frame_poses("l_sole")
    with pytest.raises(ValueError, match="representation must be 'mixed'"):
        kin.jacobian("l_sole", representation="world")
    with pytest.raises(ValueError, match="representation must be 'mixed'"):
        kin.centroidal_momentum_matrix("right")
    with pytest.raises(ValueError, match=r"wrenches must have shape \(2, 6\)"):
        kin.centroidal_dynamics(["l_sole", "r_sole"], np.zeros((1, 6)))
    # a failed update leaves the last good state in place
    np.testing.assert_allclose(kin.frame_pose("root_link"), H, atol=1e-12)
