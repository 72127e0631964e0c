"""Tests of adherent_lite.multibody (thesis §1.2) against raw pinocchio calls, finite differences
and closed forms, on iCub v2.7."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm

from adherent_lite import rigid
from adherent_lite.kinematics import PinocchioKinematics
from adherent_lite.multibody import KinematicTree, integrate_configuration, numerical_jacobian
from adherent_lite.robots import icub

FRAMES = ["l_sole", "r_sole", "l_hand", "r_hand", "head", "chest", "root_link"]
TOL = 1e-9


@pytest.fixture(scope="module")
def robot():
    return icub()


@pytest.fixture(scope="module")
def tree(robot):
    return KinematicTree.from_robot(robot)


@pytest.fixture(scope="module")
def fast(robot):
    return PinocchioKinematics.from_robot(robot)


@pytest.fixture(scope="module")
def pin_data(robot):
    return robot.model.createData()


def random_configurations(robot, n, seed):
    """n random (H_base, s): base rotation from a random rotation vector, s uniform within limits."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        H = np.eye(4)
        H[:3, :3] = expm(rigid.hat(rng.normal(scale=2.0, size=3)))
        H[:3, 3] = rng.normal(size=3)
        out.append((H, rng.uniform(robot.lower_limits, robot.upper_limits)))
    return out


def q_pin(H, s):
    """pinocchio configuration, written independently of the library: [p, quat (x, y, z, w), s]."""
    return np.concatenate([pin.SE3ToXYZQUAT(pin.SE3(H[:3, :3], H[:3, 3])), s])


def mixed_to_left(H, n):
    """T with ᴮν = T ν: base linear and angular velocities rotated into the base axes."""
    T = np.eye(6 + n)
    T[:3, :3] = T[3:6, 3:6] = H[:3, :3].T
    return T


CONFIGS = 10


@pytest.fixture(scope="module")
def configs(robot):
    return random_configurations(robot, CONFIGS, seed=0)


# ---- raw pinocchio oracles --------------------------------------------------------------------


def test_forward_kinematics_matches_pinocchio(robot, tree, pin_data, configs):
    model, data = robot.model, pin_data
    for H, s in configs:
        pin.framesForwardKinematics(model, data, q_pin(H, s))
        for frame in FRAMES:
            expected = data.oMf[model.getFrameId(frame)].homogeneous
            np.testing.assert_allclose(tree.forward_kinematics(H, s, frame), expected, atol=TOL, rtol=0)
        all_poses = tree.forward_kinematics_all(H, s)
        expected_all = np.array([data.oMf[model.getFrameId(n)].homogeneous for n in tree.frame_names])
        np.testing.assert_allclose(all_poses, expected_all, atol=TOL, rtol=0)
        np.testing.assert_allclose(tree.link_poses(H, s), [data.oMi[j].homogeneous for j in range(1, model.njoints)], atol=TOL)


def test_parent_to_child_transforms_match_pinocchio(robot, tree, pin_data, configs):
    """Eq. (1.2.3) with the corrected Rodrigues joint rotation equals pinocchio's liMi."""
    for H, s in configs[:3]:
        pin.forwardKinematics(robot.model, pin_data, q_pin(H, s))
        local = tree.parent_to_child_transforms(s)
        np.testing.assert_allclose(local[1:], [pin_data.liMi[j].homogeneous for j in range(2, robot.model.njoints)], atol=TOL)


def test_jacobians_match_pinocchio(robot, tree, pin_data, configs):
    model, data, n = robot.model, pin_data, robot.n_joints
    for H, s in configs:
        q = q_pin(H, s)
        T = mixed_to_left(H, n)
        for frame in FRAMES:
            fid = model.getFrameId(frame)
            J_local = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            J_lwa = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(tree.jacobian(H, s, frame, representation="left"), J_local, atol=TOL, rtol=0)
            np.testing.assert_allclose(tree.jacobian(H, s, frame, representation="mixed"), J_lwa @ T, atol=TOL, rtol=0)


def test_com_and_cmm_match_pinocchio(robot, tree, pin_data, configs):
    model, data, n = robot.model, pin_data, robot.n_joints
    for H, s in configs:
        q = q_pin(H, s)
        np.testing.assert_allclose(tree.com(H, s), pin.centerOfMass(model, data, q), atol=TOL, rtol=0)
        Ag = pin.computeCentroidalMap(model, data, q)  # acts on pinocchio's (left) velocity
        np.testing.assert_allclose(tree.centroidal_momentum_matrix(H, s, representation="left"), Ag, atol=TOL, rtol=0)
        cmm = tree.centroidal_momentum_matrix(H, s)
        assert cmm.shape == (6, 6 + n)  # Eq. 1.2.34c erratum: 6 x (6 + n)
        np.testing.assert_allclose(cmm, Ag @ mixed_to_left(H, n), atol=TOL, rtol=0)


def test_spatial_inertias_match_pinocchio(robot, tree):
    """Eq. (1.2.30) with the rotational inertia about the link-frame origin = pinocchio Inertia.matrix()."""
    expected = np.array([robot.model.inertias[j].matrix() for j in range(1, robot.model.njoints)])
    np.testing.assert_allclose(tree.spatial_inertias, expected, atol=1e-12)
    assert tree.mass == pytest.approx(robot.mass, abs=1e-12)


# ---- finite differences ------------------------------------------------------------------------


def perturbed(H, s, direction, eps, representation):
    """Configuration moved by eps along a system-velocity direction (38,) of ``representation``:
    base on SE(3) (left: H exp(eps ξ^); mixed: p + eps v, exp(eps ω^) R), joints additively."""
    H_new = H.copy()
    if representation == "left":
        H_new = H @ expm(eps * rigid.hat(direction[:6]))
    else:
        H_new[:3, 3] = H[:3, 3] + eps * direction[:3]
        H_new[:3, :3] = expm(eps * rigid.hat(direction[3:6])) @ H[:3, :3]
    return H_new, s + eps * direction[6:]


def fd_frame_velocity(H_plus, H_minus, H, eps, representation):
    H_dot = (H_plus - H_minus) / (2 * eps)
    if representation == "left":
        return rigid.vee(np.linalg.inv(H) @ H_dot, tol=1e-6)
    W = H_dot[:3, :3] @ H[:3, :3].T
    return np.concatenate([H_dot[:3, 3], [W[2, 1], W[0, 2], W[1, 0]]])


@pytest.mark.parametrize("representation", ["mixed", "left"])
def test_jacobian_matches_finite_differences(robot, tree, configs, representation):
    eps = 1e-6
    n = 6 + robot.n_joints
    for H, s in configs[:2]:
        for frame in ["l_sole", "r_hand"]:
            H_F = tree.forward_kinematics(H, s, frame)
            J_fd = np.zeros((6, n))
            for j in range(n):
                e = np.zeros(n)
                e[j] = 1.0
                H_plus = tree.forward_kinematics(*perturbed(H, s, e, eps, representation), frame)
                H_minus = tree.forward_kinematics(*perturbed(H, s, e, -eps, representation), frame)
                J_fd[:, j] = fd_frame_velocity(H_plus, H_minus, H_F, eps, representation)
            np.testing.assert_allclose(tree.jacobian(H, s, frame, representation), J_fd, atol=1e-6, rtol=0)


@pytest.mark.parametrize("representation", ["mixed", "left"])
def test_numerical_jacobian_matches_pinocchio(robot, pin_data, configs, representation):
    """The library's finite-difference oracle (used by the notebook) against pinocchio's Jacobians."""
    model, data, n = robot.model, pin_data, robot.n_joints
    fid = model.getFrameId("r_sole")

    def fk(H, s):
        pin.framesForwardKinematics(model, data, q_pin(H, s))
        return data.oMf[fid].homogeneous

    H, s = configs[2]
    ref = pin.LOCAL if representation == "left" else pin.LOCAL_WORLD_ALIGNED
    J = pin.computeFrameJacobian(model, data, q_pin(H, s), fid, ref)
    if representation == "mixed":
        J = J @ mixed_to_left(H, n)
    np.testing.assert_allclose(numerical_jacobian(fk, H, s, representation), J, atol=1e-6, rtol=0)


def test_integrate_configuration(robot, configs):
    rng = np.random.default_rng(6)
    H, s = configs[1]
    nu = rng.normal(size=6 + robot.n_joints)
    H_l, s_l = integrate_configuration(H, s, nu, 0.3, representation="left")
    q_next = pin.integrate(robot.model, q_pin(H, s), 0.3 * nu)  # pinocchio: body twist on SE(3)
    np.testing.assert_allclose(q_pin(H_l, s_l)[:3], q_next[:3], atol=1e-12)
    np.testing.assert_allclose(H_l[:3, :3], pin.Quaternion(q_next[3:7]).matrix(), atol=1e-12)
    np.testing.assert_allclose(s_l, q_next[7:], atol=1e-12)
    H_m, s_m = integrate_configuration(H, s, nu, 0.3, representation="mixed")
    np.testing.assert_allclose(H_m[:3, 3], H[:3, 3] + 0.3 * nu[:3], atol=1e-12)
    np.testing.assert_allclose(H_m[:3, :3], expm(0.3 * rigid.hat(nu[3:6])) @ H[:3, :3], atol=1e-12)
    with pytest.raises(ValueError, match="nu must have shape"):
        integrate_configuration(H, s, nu[:-1], 0.1)
    with pytest.raises(ValueError, match="representation"):
        integrate_configuration(H, s, nu, 0.1, representation="right")


@pytest.mark.parametrize("representation", ["mixed", "left"])
def test_cmm_linear_part_is_mass_times_com_velocity(robot, tree, configs, representation):
    """Eq. (1.2.35): ᴳ̄h^p = m ẋ_CoM, with ẋ_CoM from finite differences of Eq. (1.2.33)."""
    eps = 1e-6
    n = 6 + robot.n_joints
    H, s = configs[3]
    dcom = np.zeros((3, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        dcom[:, j] = (tree.com(*perturbed(H, s, e, eps, representation)) - tree.com(*perturbed(H, s, e, -eps, representation))) / (2 * eps)
    cmm = tree.centroidal_momentum_matrix(H, s, representation)
    np.testing.assert_allclose(cmm[:3], tree.mass * dcom, atol=1e-6 * tree.mass, rtol=0)


# ---- fast path -----------------------------------------------------------------------------------


def test_fast_path_equals_scratch(robot, tree, fast, configs):
    rng = np.random.default_rng(1)
    assert fast.frame_names == tree.frame_names and fast.joint_names == tree.joint_names
    for H, s in configs[:4]:
        np.testing.assert_allclose(fast.forward_kinematics_all(H, s), tree.forward_kinematics_all(H, s), atol=TOL)
        for frame in FRAMES:
            np.testing.assert_allclose(fast.forward_kinematics(H, s, frame), tree.forward_kinematics(H, s, frame), atol=TOL)
            for rep in ("mixed", "left"):
                np.testing.assert_allclose(fast.jacobian(H, s, frame, rep), tree.jacobian(H, s, frame, rep), atol=TOL)
        np.testing.assert_allclose(fast.com(H, s), tree.com(H, s), atol=TOL)
        for rep in ("mixed", "left"):
            np.testing.assert_allclose(fast.centroidal_momentum_matrix(H, s, rep), tree.centroidal_momentum_matrix(H, s, rep), atol=TOL)
            wrenches = rng.normal(size=(2, 6)) * 50
            np.testing.assert_allclose(
                fast.centroidal_dynamics(H, s, ["l_sole", "r_sole"], wrenches, representation=rep),
                tree.centroidal_dynamics(H, s, ["l_sole", "r_sole"], wrenches, representation=rep), atol=1e-8)


# ---- centroidal dynamics --------------------------------------------------------------------------


def test_centroidal_dynamics_balanced_wrenches_give_zero_rate(tree, configs):
    """Closed form: soles carrying m|g| (split 40/60) with torques cancelling their moment about the CoM."""
    H, s = configs[0]
    x = tree.com(H, s)
    weight = -tree.mass * tree.gravity
    wrenches = []
    for frame, share in (("l_sole", 0.4), ("r_sole", 0.6)):
        o = tree.forward_kinematics(H, s, frame)[:3, 3]
        force = share * weight
        wrenches.append(np.concatenate([force, -np.cross(o - x, force)]))  # mixed: torque about o_C
    rate = tree.centroidal_dynamics(H, s, ["l_sole", "r_sole"], wrenches, representation="mixed")
    np.testing.assert_allclose(rate, 0.0, atol=1e-9)
    # no contacts: the momentum only changes by gravity, [m g; 0]
    np.testing.assert_allclose(tree.centroidal_dynamics(H, s, [], np.zeros((0, 6))), np.r_[tree.mass * tree.gravity, 0, 0, 0], atol=1e-12)


def test_centroidal_dynamics_matches_pinocchio_force_transforms(robot, tree, pin_data, configs):
    rng = np.random.default_rng(2)
    model, data = robot.model, pin_data
    frames = ["l_sole", "r_sole", "r_hand"]
    for H, s in configs[:3]:
        q = q_pin(H, s)
        x = pin.centerOfMass(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        wrenches = rng.normal(size=(3, 6)) * 30
        gravity = pin.Force(np.r_[robot.mass * model.gravity.linear, 0, 0, 0])
        for rep in ("left", "mixed"):
            total = gravity
            for frame, f in zip(frames, wrenches):
                oMc = data.oMf[model.getFrameId(frame)]
                R = oMc.rotation if rep == "left" else np.eye(3)
                total = total + pin.SE3(R, oMc.translation - x).act(pin.Force(f))  # Ḡ X^{C} f
            np.testing.assert_allclose(tree.centroidal_dynamics(H, s, frames, wrenches, representation=rep), total.vector, atol=1e-9)


def test_centroidal_dynamics_matches_forward_dynamics(robot, tree, pin_data, configs):
    """Physics check: with the soles pushed by wrenches, pinocchio's ABA acceleration gives a momentum
    rate (computeCentroidalMomentumTimeVariation) equal to Eq. (1.2.36), whatever τ and ν are."""
    rng = np.random.default_rng(3)
    model, data = robot.model, pin_data
    H, s = configs[4]
    q = q_pin(H, s)
    v = rng.normal(size=model.nv)
    tau = np.r_[np.zeros(6), rng.normal(size=robot.n_joints)]
    wrenches = rng.normal(size=(2, 6)) * 40  # body (left) coordinates of each sole frame
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    for frame, f in zip(["l_sole", "r_sole"], wrenches):
        fr = model.frames[model.getFrameId(frame)]
        fext[fr.parentJoint] = fext[fr.parentJoint] + fr.placement.act(pin.Force(f))  # joint-frame coordinates
    a = pin.aba(model, data, q, v, tau, fext)
    pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
    rate = tree.centroidal_dynamics(H, s, ["l_sole", "r_sole"], wrenches, representation="left")
    np.testing.assert_allclose(rate, data.dhg.vector, atol=1e-7)


# ---- mass matrix and bias forces (fast path only, Eq. 1.2.25) -------------------------------------


def test_mass_matrix_properties_and_energy(robot, tree, fast, configs):
    rng = np.random.default_rng(4)
    n = 6 + robot.n_joints
    H, s = configs[5]
    M = fast.mass_matrix(H, s)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0
    m = robot.mass
    np.testing.assert_allclose(M[:3, :3], m * np.eye(3), atol=1e-10)
    np.testing.assert_allclose(M[:3, 3:6], -m * rigid.hat(tree.com(H, s) - H[:3, 3]), atol=1e-10)
    # first six rows = momentum at B[I]; moved to Ḡ they give the from-scratch CMM
    H_G_BI = np.eye(4)
    H_G_BI[:3, 3] = H[:3, 3] - tree.com(H, s)
    np.testing.assert_allclose(rigid.force_transform(H_G_BI) @ M[:6], tree.centroidal_momentum_matrix(H, s), atol=1e-9)
    # kinetic energy ½ νᵀMν = Σ_i ½ vᵢᵀ 𝕄ᵢ vᵢ from the from-scratch link Jacobians (left, Eq. 1.2.22)
    nu = rng.normal(size=n)
    nu_left = mixed_to_left(H, robot.n_joints) @ nu
    energy = 0.0
    for i, link in enumerate(tree.link_names):
        v_i = tree.jacobian(H, s, link, representation="left") @ nu_left
        energy += 0.5 * v_i @ tree.spatial_inertias[i] @ v_i
    assert 0.5 * nu @ M @ nu == pytest.approx(energy, rel=1e-10)
    np.testing.assert_allclose(fast.mass_matrix(H, s, "left"), pin.crba(robot.model, robot.model.createData(), q_pin(H, s)), atol=1e-12)


def test_mixed_dynamics_matches_aba_trajectory(robot, fast, configs):
    """ν̇ from the mixed M and h equals the finite-difference rate of the mixed velocity along
    pinocchio's ABA motion (base velocity integrated on SE(3) in pinocchio's left convention)."""
    rng = np.random.default_rng(5)
    model, n = robot.model, robot.n_joints
    data = model.createData()
    for H, s in configs[6:8]:
        nu = rng.normal(size=6 + n)
        tau = rng.normal(size=n) * 5
        nu_dot = np.linalg.solve(fast.mass_matrix(H, s), np.r_[np.zeros(6), tau] - fast.bias_forces(H, s, nu))
        v = mixed_to_left(H, n) @ nu
        a = pin.aba(model, data, q_pin(H, s), v, np.r_[np.zeros(6), tau])
        dt = 1e-6

        def nu_mixed(t):
            R_t = H[:3, :3] @ expm(t * rigid.hat(v[3:6]))
            v_t = v + t * a
            return np.r_[R_t @ v_t[:3], R_t @ v_t[3:6], v_t[6:]]

        fd = (nu_mixed(dt) - nu_mixed(-dt)) / (2 * dt)
        np.testing.assert_allclose(nu_dot, fd, atol=1e-5 * max(1.0, np.abs(fd).max()), rtol=0)
        assert np.allclose(fast.bias_forces(H, s, v, "left"), pin.nonLinearEffects(model, data, q_pin(H, s), v))


def test_gravity_term_in_mixed_representation(robot, tree, fast, configs):
    """With ν = 0 the bias is G(q): base force −m g and torque (x_CoM − p_B) × (−m g) in world axes."""
    H, s = configs[8]
    G = fast.bias_forces(H, s, np.zeros(6 + robot.n_joints))
    weight = -robot.mass * tree.gravity
    np.testing.assert_allclose(G[:3], weight, atol=1e-9)
    np.testing.assert_allclose(G[3:6], np.cross(tree.com(H, s) - H[:3, 3], weight), atol=1e-9)


# ---- topology and helpers --------------------------------------------------------------------------


def test_topology(robot, tree):
    model = robot.model
    assert tree.n_links == tree.n_joints + 1 == 33
    assert tree.link_names[0] == "root_link" and tree.parent("root_link") is None and tree.path("root_link") == ()
    for i, link in enumerate(tree.link_names[1:], start=1):
        assert tree.link_number(link) == i
        assert tree.link_number(tree.parent(link)) < i  # valid numbering ρ_l
        assert tree.link_number(tree.parent(link)) == model.parents[i + 1] - 1
        assert tree.parent_joint(link) == model.names[i + 1]
        path = tree.path(link)
        assert path[-1] == link and all(tree.parent(b) == a for a, b in zip(path, path[1:]))
        assert link in tree.children(tree.parent(link))
    assert tree.frame_link("l_sole") == "l_ankle_2"
    assert tree.path("l_ankle_2") == ("l_hip_1", "l_hip_2", "l_upper_leg", "l_lower_leg", "l_ankle_1", "l_ankle_2")
    xy = tree.tree_layout()
    assert xy.shape == (33, 2)
    for i in range(1, tree.n_links):
        assert xy[i, 1] == xy[tree.parent_indices[i], 1] - 1
    for i in range(tree.n_links):
        kids = np.flatnonzero(tree.parent_indices == i)
        if kids.size:
            assert xy[kids, 0].min() <= xy[i, 0] <= xy[kids, 0].max()


def test_skeleton_segments(tree, configs):
    H, s = configs[0]
    seg = tree.skeleton_segments(H, s, frames=["l_sole", "r_hand"])
    assert seg.shape == (tree.n_links - 1 + 2, 2, 3)
    poses = tree.link_poses(H, s)
    np.testing.assert_allclose(seg[: tree.n_links - 1, 1], poses[1:, :3, 3])
    np.testing.assert_allclose(seg[: tree.n_links - 1, 0], poses[tree.parent_indices[1:], :3, 3])
    np.testing.assert_allclose(seg[-1, 1], tree.forward_kinematics(H, s, "r_hand")[:3, 3])


# ---- bad input ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["tree", "fast"])
def test_bad_inputs(tree, fast, which):
    obj = tree if which == "tree" else fast
    H, s = np.eye(4), np.zeros(32)
    bad_R = np.eye(4)
    bad_R[:3, :3] = np.diag([1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="H_base"):
        obj.forward_kinematics(bad_R, s, "l_sole")
    with pytest.raises(ValueError, match="H_base"):
        obj.com(np.eye(3), s)
    H_nan = H.copy()
    H_nan[0, 3] = np.nan
    with pytest.raises(ValueError, match="H_base must be finite"):
        obj.jacobian(H_nan, s, "l_sole")
    with pytest.raises(ValueError, match=r"s must have shape \(32,\)"):
        obj.com(H, np.zeros(31))
    with pytest.raises(ValueError, match="s must be finite"):
        obj.centroidal_momentum_matrix(H, np.r_[np.nan, np.zeros(31)])
    with pytest.raises(ValueError, match="unknown frame 'l_sloe'.*'l_sole'"):
        obj.forward_kinematics(H, s, "l_sloe")
    with pytest.raises(TypeError, match="frame name must be a string"):
        obj.jacobian(H, s, 3)
    for rep in ("right", "world", None):
        with pytest.raises(ValueError, match="representation must be 'mixed'"):
            obj.jacobian(H, s, "l_sole", representation=rep)
    with pytest.raises(ValueError, match="representation must be 'mixed'"):
        obj.centroidal_momentum_matrix(H, s, representation="local")
    with pytest.raises(TypeError, match="contact_frames"):
        obj.centroidal_dynamics(H, s, "l_sole", np.zeros((1, 6)))
    with pytest.raises(ValueError, match=r"wrenches must have shape \(2, 6\)"):
        obj.centroidal_dynamics(H, s, ["l_sole", "r_sole"], np.zeros((1, 6)))
    with pytest.raises(ValueError, match="unknown frame"):
        obj.centroidal_dynamics(H, s, ["l_sole", "nope"], np.zeros((2, 6)))


def test_bad_inputs_specific(robot, tree, fast):
    with pytest.raises(ValueError, match="unknown link 'l_hip'"):
        tree.parent("l_hip")
    with pytest.raises(TypeError, match="frames must be a sequence"):
        tree.skeleton_segments(np.eye(4), np.zeros(32), frames="l_sole")
    with pytest.raises(ValueError, match="nu must have shape"):
        fast.bias_forces(np.eye(4), np.zeros(32), np.zeros(32))
    with pytest.raises(ValueError, match="joint_names"):
        KinematicTree.from_model(robot.model, robot.joint_names[::-1])
    fixed = pin.buildModelFromUrdf(robot.urdf_path)
    with pytest.raises(ValueError, match="free-flyer"):
        KinematicTree.from_model(fixed)
    with pytest.raises(ValueError, match="free-flyer"):
        PinocchioKinematics.from_model(fixed)
