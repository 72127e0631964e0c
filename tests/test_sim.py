"""The simulated iCub (adherent_lite.sim): damping, contact measurements vs independent oracles, errors."""

import numpy as np
import pinocchio as pin
import pytest

from adherent_lite.envs import postural_configuration
from adherent_lite.sim import ICubSim, JointControl
from adherent_lite.sim.joint_control import joint_groups
from adherent_lite.sim.probes import push_response


def standing_sim(settle_steps: int) -> tuple[ICubSim, np.ndarray]:
    """The nominal robot started at s_bar_0, holding it, after ``settle_steps`` ms."""
    sim = ICubSim()
    s0 = postural_configuration(sim.robot)
    sim.reset(joint_positions=s0)
    sim.set_joint_references(s0)
    sim.step(settle_steps)
    return sim, s0


@pytest.fixture(scope="module")
def standing():
    sim, s0 = standing_sim(1500)
    yield sim, s0
    sim.close()


def test_damped_joint_control_damps_the_whole_body_sway():
    damped = push_response(JointControl())
    assert damped.residual(2.0, 2.5) <= 0.10 * damped.first_peak()  # issue target: <= 10 % of the first peak
    pd = push_response(JointControl.explicit_pd())
    assert pd.residual(2.0, 2.5) > 0.3 * pd.first_peak()  # the explicit PD rings (damping ratio ~0.03)
    assert damped.first_peak() < pd.first_peak() and not damped.fell and not pd.fell
    with pytest.raises(ValueError, match="horizontal component"):
        push_response(force=(0.0, 0.0, 10.0))


def test_standing_contact_wrenches_balance_gravity_and_zmp_is_under_the_com(standing):
    sim, s0 = standing
    H, s, nu = sim.state()
    assert np.abs(nu).max() < 1e-2 and not sim.links_touching_ground()
    w = sim.foot_wrenches()
    total = w["left"][:3] + w["right"][:3]
    np.testing.assert_allclose(total, [0.0, 0.0, sim.robot.mass * 9.81], atol=0.02 * sim.robot.mass * 9.81)
    for foot, cop in sim.foot_cops().items():
        np.testing.assert_allclose(w[foot][3:5], 0.0, atol=1e-6)  # about its CoP a wrench has no tilting torque
        assert cop[2] == pytest.approx(0.0, abs=1e-3)
    # Static equilibrium: the ZMP is the ground projection of the CoM (pinocchio CoM, independent of PyBullet).
    com = pin.centerOfMass(sim.robot.model, sim.robot.new_data(), sim.robot.q_pin(H, s))
    zmp = sim.zmp()
    np.testing.assert_allclose(zmp[:2], com[:2], atol=4e-3)
    assert zmp[2] == 0.0 or abs(zmp[2]) < 1e-3
    assert np.abs(s - s0)[sim.controller.motor].max() < 5e-3  # the motors hold the legs and torso


def test_friction_balances_a_steady_horizontal_force():
    sim, _ = standing_sim(500)
    sim.apply_force("root_link", [15.0, -10.0, 0.0], duration=2.0)
    sim.step(1500)
    w = sim.foot_wrenches()
    np.testing.assert_allclose((w["left"] + w["right"])[:2], [-15.0, 10.0], atol=1.0)
    sim.close()


def test_torque_limits_and_track(standing):
    sim, s0 = standing
    refs = np.repeat(s0[None], 40, axis=0)
    knee = sim.robot.joint_index("l_knee")
    refs[:, knee] += 0.5  # a large step: the motor saturates at the URDF effort
    mean_tau = sim.track(refs, np.zeros_like(refs))
    effort = sim.bodies.effort_limits
    assert mean_tau.shape == (32,)
    assert np.abs(sim.joint_torques()[knee]) <= effort[knee] + 1e-6
    assert mean_tau[knee] > 10.0
    sim.track(np.repeat(s0[None], 300, axis=0), np.zeros((300, 32)))


def test_same_inputs_same_trajectory():
    def run():
        sim = ICubSim()
        s0 = postural_configuration(sim.robot)
        sim.reset(joint_positions=s0, clearance=0.01)
        sim.set_joint_references(s0)
        sim.apply_force("chest", [0.0, 30.0, 0.0], 0.1, start=0.2)
        sim.step(400)
        out = sim.state()
        sim.reset(joint_positions=s0, clearance=0.01)  # a reused simulator matches a fresh one
        sim.set_joint_references(s0)
        sim.apply_force("chest", [0.0, 30.0, 0.0], 0.1, start=0.2)
        sim.step(400)
        again = sim.state()
        sim.close()
        return out, again
    (a, b), (c, _) = run(), run()
    for x, y, z in zip(a, b, c):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)


def test_a_restored_snapshot_repeats_the_original_future_exactly():
    sim = ICubSim()
    try:
        s0 = postural_configuration(sim.robot)
        sim.reset(joint_positions=s0, clearance=0.01)
        sim.set_joint_references(s0)
        sim.apply_force("chest", [0.0, 30.0, 0.0], 0.1, start=0.2)
        sim.step(250)  # the push is under way: the pending force is part of the snapshot
        snap = sim.save_state()
        bent = s0.copy()
        bent[sim.robot.joint_indices("legs")] += 0.05
        sim.set_joint_references(bent)
        sim.step(300)
        first = sim.state(), sim.joint_torques(), sim.foot_wrenches()["left"], sim.time
        sim.set_joint_references(s0)  # a different future in between
        sim.apply_force("root_link", [80.0, 0.0, 0.0], 0.05)
        sim.step(100)
        futures = []
        for _ in range(2):
            sim.restore_state(snap)
            assert sim.time == pytest.approx(0.25)
            sim.set_joint_references(bent)
            sim.step(300)
            futures.append((*sim.state(), sim.joint_torques(), sim.foot_wrenches()["left"]))
            sim.set_joint_references(s0)  # and yet another future in between
            sim.step(50)
        # Restored futures are identical; PyBullet's restoreState differs from the original run by ~1e-9.
        for x, y, z in zip(futures[0], futures[1], [*first[0], *first[1:3]]):
            np.testing.assert_array_equal(x, y)
            np.testing.assert_allclose(x, z, rtol=0, atol=1e-6)
        sim.discard_state(snap)
        with pytest.raises(TypeError, match="SimSnapshot"):
            sim.restore_state("state 3")
        snap = sim.save_state()
        other = ICubSim()
        with pytest.raises(ValueError, match="another simulator"):
            other.restore_state(snap)
        other.close()
        sim.reset(joint_positions=s0)
        with pytest.raises(ValueError, match="valid until the next reset"):
            sim.restore_state(snap)
    finally:
        sim.close()


def test_reset_to_a_given_base_pose_and_a_fall_is_detected():
    sim = ICubSim()
    s0 = postural_configuration(sim.robot)
    H = np.eye(4)
    H[:3, :3] = pin.rpy.rpyToMatrix(0.0, 0.0, 0.7)
    H[:3, 3] = [1.0, 2.0, 0.8]
    sim.reset(joint_positions=s0, base_pose=H)
    np.testing.assert_allclose(sim.base_pose(), H, atol=1e-6)
    np.testing.assert_allclose(sim.joint_state()[0], s0, atol=1e-12)
    sim.reset(joint_positions=s0)
    sim.set_joint_references(s0)
    sim.apply_force("root_link", [400.0, 0.0, 0.0], 0.3)
    sim.step(2500)
    assert sim.links_touching_ground()  # fell over
    sim.close()


def test_groups_and_bad_input(standing):
    sim, s0 = standing
    groups = joint_groups(sim.robot)
    assert groups.count("legs") == 12 and groups.count("torso") == 3 and groups.count("arms") == 8
    assert groups.count("locked") == 9
    with pytest.raises(ValueError, match="link 'nose' is not a link"):
        sim.apply_force("nose", [1, 0, 0], 0.1)
    with pytest.raises(ValueError, match="force must have shape"):
        sim.apply_force("root_link", [1, 0], 0.1)
    with pytest.raises(ValueError, match="s_ref must have shape"):
        sim.set_joint_references(np.zeros(23))
    with pytest.raises(ValueError, match="finite"):
        sim.set_joint_references(np.full(32, np.nan))
    with pytest.raises(ValueError, match="base_pose"):
        sim.reset(joint_positions=s0, base_pose=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="references and velocities"):
        sim.track(np.zeros((3, 32)), np.zeros((2, 32)))
    with pytest.raises(ValueError, match="unknown joint groups"):
        JointControl(motor_groups=("wings",))
    with pytest.raises(ValueError, match="position_gain"):
        JointControl(position_gain=2.0)
    with pytest.raises(TypeError, match="joint_control must be a JointControl"):
        ICubSim(joint_control="stiff")
