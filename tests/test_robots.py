"""iCub v2.7 model: names, groups, limits, feet, pinocchio conversions and the PyBullet copy."""

import numpy as np
import pinocchio as pin
import pybullet as p
import pytest

from adherent_lite import rigid
from adherent_lite.kinematics import pinocchio_velocity
from adherent_lite.robots import icub
from adherent_lite.urdf import sanitize_urdf_for_pybullet

ADHERENT_ORDER_HEADS = ["l_hip_pitch", "r_hip_pitch", "torso_pitch", "l_shoulder_pitch", "neck_pitch", "r_shoulder_pitch"]


@pytest.fixture(scope="module")
def robot():
    return icub()


def _pybullet_mass(urdf, flags):
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(urdf, flags=flags, physicsClientId=client)
        n = p.getNumJoints(body, physicsClientId=client)
        masses = [p.getDynamicsInfo(body, j, physicsClientId=client)[0] for j in range(-1, n)]
        return float(sum(masses)), n
    finally:
        p.disconnect(client)


def test_joint_order_is_adherent_order(robot):
    assert len(robot.joint_names) == 32 == robot.n_joints
    starts = [robot.joint_names[i] for i in (0, 6, 12, 15, 22, 25)]
    assert starts == ADHERENT_ORDER_HEADS
    assert robot.model.nq == 39 and robot.model.nv == 38
    assert robot.model.joints[1].shortname() == "JointModelFreeFlyer"


def test_groups(robot):
    g = robot.groups
    assert len(g["controlled"]) == 23
    assert set(g["controlled"]) == set(g["legs"]) | set(g["torso"]) | {
        f"{side}_{j}" for side in "lr" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")}
    assert set().union(*(g[k] for k in ("left_leg", "right_leg", "torso", "left_arm", "right_arm", "neck"))) == set(robot.joint_names)
    np.testing.assert_array_equal(robot.joint_indices("torso"), [12, 13, 14])
    assert robot.joint_index("l_knee") == 3


def test_mass_and_limits(robot):
    assert robot.mass == pytest.approx(33.06, abs=0.01)
    assert robot.mass == pytest.approx(pin.computeTotalMass(robot.model), rel=1e-12)
    assert np.all(robot.lower_limits < robot.upper_limits)
    s = robot.random_joints(np.random.default_rng(0))
    assert np.all((s >= robot.lower_limits) & (s <= robot.upper_limits))
    np.testing.assert_array_equal(s, robot.random_joints(np.random.default_rng(0)))
    np.testing.assert_array_equal(s, robot.random_joints(0))  # an int seed is the same stream
    with pytest.raises(TypeError, match="seed must be a non-negative integer"):
        robot.random_joints(-1)


def test_unknown_names_raise(robot):
    with pytest.raises(ValueError, match="unknown joint 'l_kne'.*l_knee"):
        robot.joint_index("l_kne")
    with pytest.raises(ValueError, match="unknown frame 'l_sol'.*l_sole"):
        robot.frame_id("l_sol")
    with pytest.raises(ValueError, match="unknown joint group"):
        robot.joint_indices("hands")
    with pytest.raises(ValueError, match="foot must be 'left' or 'right'"):
        robot.sole_rectangle("middle")
    with pytest.raises(TypeError):
        robot.frame_id(3)


def test_frames_exist(robot):
    for name in ("root_link", "l_sole", "r_sole", "chest", "head", "l_foot", "r_foot", "l_hand", "r_hand"):
        assert robot.model.frames[robot.frame_id(name)].name == name


def test_sole_rectangles_match_pybullet_collision_box(robot):
    """Independent oracle: PyBullet's own reading of the foot collision box, moved to the sole frame."""
    data = robot.new_data()
    q = pin.neutral(robot.model)
    pin.framesForwardKinematics(robot.model, data, q)
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(robot.pybullet_urdf(), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        # After lumping fixed links, each foot box lives on the child link of the ankle-roll joint.
        links = {p.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
                 for j in range(p.getNumJoints(body, physicsClientId=client))}
        for foot, link_name in (("left", "l_ankle_roll"), ("right", "r_ankle_roll")):
            rect = robot.sole_rectangle(foot)
            shapes = [s for s in p.getCollisionShapeData(body, links[link_name], physicsClientId=client)
                      if s[2] == p.GEOM_BOX]
            assert len(shapes) == 1
            dims = np.array(shapes[0][3])
            assert rect.length == pytest.approx(dims[0], abs=1e-9)
            assert rect.width == pytest.approx(dims[1], abs=1e-9)
            # Box centre in world (via PyBullet link state) vs rectangle centre in world (via pinocchio).
            state = p.getLinkState(body, links[link_name], computeForwardKinematics=True, physicsClientId=client)
            # Collision frames are given relative to the link's inertial (CoM) frame, and PyBullet's
            # base pose is that of the base's inertial frame: go back to the URDF base frame.
            pos, orn = p.multiplyTransforms(state[0], state[1], shapes[0][5], shapes[0][6])
            com_pos, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
            local_pos, local_orn = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
            base_pos, base_orn = p.multiplyTransforms(com_pos, com_orn, *p.invertTransform(local_pos, local_orn))
            inv_pos, inv_orn = p.invertTransform(base_pos, base_orn)
            centre_in_base = np.array(p.multiplyTransforms(inv_pos, inv_orn, pos, orn)[0])
            H_sole = data.oMf[robot.frame_id(rect.frame)].homogeneous
            corners = rect.corners()
            centre_local = np.array([corners[:, 0].mean(), corners[:, 1].mean(), rect.z + dims[2] / 2])
            centre_pin = H_sole[:3, :3] @ centre_local + H_sole[:3, 3]
            np.testing.assert_allclose(centre_pin, centre_in_base, atol=1e-6)
    finally:
        p.disconnect(client)
    left, right = robot.sole_rectangle("left"), robot.sole_rectangle("right")
    assert left.length == pytest.approx(0.16) and left.width == pytest.approx(0.072)
    assert left.y_min == pytest.approx(-right.y_max) and left.y_max == pytest.approx(-right.y_min)


def test_pybullet_mass_equals_pinocchio_mass(robot):
    mass, n = _pybullet_mass(robot.pybullet_urdf(), p.URDF_USE_INERTIA_FROM_FILE)
    assert mass == pytest.approx(robot.mass, abs=1e-6)
    assert n == 32  # fixed joints are lumped: only the revolute joints remain


def _pybullet_com(urdf, flags, robot):
    """Whole-body CoM in the base link frame, from PyBullet's link CoMs at the zero posture."""
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(urdf, flags=flags, physicsClientId=client)
        n = p.getNumJoints(body, physicsClientId=client)
        masses = np.array([p.getDynamicsInfo(body, j, physicsClientId=client)[0] for j in range(-1, n)])
        coms = [p.getBasePositionAndOrientation(body, physicsClientId=client)[0]]
        coms += [p.getLinkState(body, j, physicsClientId=client)[0] for j in range(n)]
        # loadURDF puts the URDF base frame at the world origin, so world = base coordinates.
        return masses @ np.array(coms) / masses.sum()
    finally:
        p.disconnect(client)


def test_pybullet_com_equals_pinocchio_com(robot):
    """PyBullet's URDF_MERGE_FIXED_LINKS misplaces merged CoMs (bullet3 PR #4683); our lumping does not."""
    data = robot.new_data()
    com_pin = pin.centerOfMass(robot.model, data, pin.neutral(robot.model))
    com_ours = _pybullet_com(robot.pybullet_urdf(), p.URDF_USE_INERTIA_FROM_FILE, robot)
    np.testing.assert_allclose(com_ours, com_pin, atol=1e-7)
    import tempfile
    from pathlib import Path

    sanitized = sanitize_urdf_for_pybullet(Path(robot.urdf_path).read_text(), robot.package_dir)
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as fh:
        fh.write(sanitized)
    com_merged = _pybullet_com(fh.name, p.URDF_MERGE_FIXED_LINKS | p.URDF_USE_INERTIA_FROM_FILE, robot)
    Path(fh.name).unlink()
    assert np.linalg.norm(com_merged - com_pin) > 0.01


def test_naive_pybullet_load_is_too_heavy(robot):
    """Why the sanitizer exists: frame links without <inertial> get 1 kg each in PyBullet."""
    import tempfile
    from pathlib import Path

    text = Path(robot.urdf_path).read_text().replace("package://", robot.package_dir + "/")
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as fh:
        fh.write(text)
    mass, _ = _pybullet_mass(fh.name, p.URDF_MERGE_FIXED_LINKS)
    Path(fh.name).unlink()
    assert mass > robot.mass + 100


def test_pybullet_model_has_the_32_joints(robot):
    """Same joints, but PyBullet keeps the URDF order (neck after the right arm): map by name."""
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(robot.pybullet_urdf(), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        names = [p.getJointInfo(body, j, physicsClientId=client)[1].decode()
                 for j in range(p.getNumJoints(body, physicsClientId=client))]
    finally:
        p.disconnect(client)
    assert sorted(names) == sorted(robot.joint_names) and len(names) == 32


def test_pinocchio_configuration_and_velocity_follow_our_conventions(robot):
    rng = np.random.default_rng(1)
    data = robot.new_data()
    base = robot.frame_id("root_link")
    for _ in range(5):
        H = pin.exp6(rng.normal(size=6)).homogeneous
        s = robot.random_joints(rng)
        nu = rng.normal(size=38)
        q, v = robot.q_pin(H, s), pinocchio_velocity(H, nu)
        pin.forwardKinematics(robot.model, data, q, v)
        pin.updateFramePlacements(robot.model, data)
        np.testing.assert_allclose(data.oMf[base].homogeneous, H, atol=1e-12)
        twist = pin.getFrameVelocity(robot.model, data, base, pin.LOCAL_WORLD_ALIGNED).vector
        np.testing.assert_allclose(twist, nu[:6], atol=1e-12)
    with pytest.raises(ValueError, match="s must have shape"):
        robot.q_pin(np.eye(4), np.zeros(31))
    with pytest.raises(ValueError, match="rotation matrix"):
        robot.q_pin(np.diag([1.0, 1.0, -1.0, 1.0]), np.zeros(32))
    with pytest.raises(ValueError, match="finite"):
        pinocchio_velocity(np.eye(4), np.full(38, np.nan))
