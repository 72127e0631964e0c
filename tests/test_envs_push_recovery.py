"""The PyBullet push-recovery environment (thesis §4.1): model, spaces, physics, pushes, seeding, errors."""

import gymnasium
import numpy as np
import pinocchio as pin
import pytest
from gymnasium.utils.env_checker import check_env

import adherent_lite.envs  # noqa: F401  (registers the id)
from adherent_lite.envs import ENV_ID, Push, PushRecoveryEnv, postural_configuration, sample_push_schedule, uniform_sphere
from adherent_lite.envs.observation import OBSERVATION_SLICES as SL
from adherent_lite.envs.push_recovery import ACTION_REPEAT, MAX_JOINT_VELOCITY
from adherent_lite.robots import icub

ZERO = np.zeros(23)


@pytest.fixture(scope="module")
def standing():
    """A nominal robot (no noise, no randomization, no pushes) after 1 s of zero actions."""
    env = PushRecoveryEnv(randomize=False, pushes=False, joint_position_std=0.0, joint_velocity_std=0.0)
    env.reset(seed=0)
    for _ in range(25):
        obs, r, terminated, truncated, info = env.step(ZERO)
    yield env, obs, info
    env.close()


def rollout(env, seed, actions, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out, rewards = [obs], []
    for a in actions:
        obs, r, terminated, truncated, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards)


def test_registered_env_passes_gymnasium_checker():
    env = gymnasium.make(ENV_ID, episode_length=0.4)
    assert env.observation_space.shape == (62,) and env.action_space.shape == (23,)
    np.testing.assert_allclose(env.action_space.high, MAX_JOINT_VELOCITY, rtol=1e-6)
    check_env(env.unwrapped)
    env.close()


def test_model_mass_and_joints_match_pinocchio(standing):
    """PyBullet masses, link inertias and kinematics vs pinocchio (independent reader of the same URDF).

    This is what ``URDF_MERGE_FIXED_LINKS`` gets wrong (bullet3 PR #4683) and the lumped URDF fixes.
    """
    env, _, _ = standing
    robot, p, cid, body = env.robot, env.sim.p, env.sim.client, env.sim.body
    n = p.getNumJoints(body, physicsClientId=cid)
    assert n == 32
    total = 0.0
    for j in range(-1, n):
        mass, _, diag, pos, orn = p.getDynamicsInfo(body, j, physicsClientId=cid)[:5]
        total += mass
        pin_joint = 1 if j == -1 else robot.model.getJointId(p.getJointInfo(body, j, physicsClientId=cid)[1].decode())
        inertia = robot.model.inertias[pin_joint]
        assert mass == pytest.approx(inertia.mass, rel=1e-9)
        np.testing.assert_allclose(pos, inertia.lever, atol=1e-9)  # CoM in the link frame
        R = np.reshape(p.getMatrixFromQuaternion(orn), (3, 3))
        np.testing.assert_allclose(R @ np.diag(diag) @ R.T, inertia.inertia, atol=1e-8)
    assert total == pytest.approx(robot.mass, rel=1e-9) == pytest.approx(33.06, abs=0.01)
    H, s, nu, _ = env.state()
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, robot.q_pin(H, s))
    for pb_index, name in enumerate(p.getJointInfo(body, j, physicsClientId=cid)[12].decode() for j in range(n)):
        link = p.getLinkState(body, pb_index, computeForwardKinematics=1, physicsClientId=cid)
        oMf = data.oMf[robot.frame_id(name)]
        np.testing.assert_allclose(link[4], oMf.translation, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(np.reshape(p.getMatrixFromQuaternion(link[5]), (3, 3)), oMf.rotation, atol=1e-6)
    # Whole-body CoM from PyBullet's link CoMs equals pinocchio's.
    masses = [p.getDynamicsInfo(body, j, physicsClientId=cid)[0] for j in range(-1, n)]
    coms = [p.getBasePositionAndOrientation(body, physicsClientId=cid)[0]]
    coms += [p.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=cid)[0] for j in range(n)]
    np.testing.assert_allclose(np.array(masses) @ np.array(coms) / total,
                               pin.centerOfMass(robot.model, robot.new_data(), robot.q_pin(H, s)), atol=1e-7)


def test_postural_has_flat_feet_and_centred_com():
    robot = icub()
    s0 = postural_configuration(robot)
    data = robot.new_data()
    H = np.eye(4)
    q = robot.q_pin(H, s0)
    pin.framesForwardKinematics(robot.model, data, q)
    com = pin.centerOfMass(robot.model, data, q)
    rect = robot.sole_rectangle("left")
    for foot in ("l_sole", "r_sole"):
        H_sole = data.oMf[robot.frame_id(foot)].homogeneous
        assert H_sole[2, 2] == pytest.approx(1.0, abs=1e-8)  # sole parallel to the ground with the base upright
        com_in_sole = np.linalg.solve(H_sole, np.r_[com, 1.0])
        assert com_in_sole[0] == pytest.approx(0.5 * (rect.x_min + rect.x_max), abs=2e-4)  # mid-foot
    locked = [i for i, n in enumerate(robot.joint_names) if n not in robot.groups["controlled"]]
    assert np.all(s0[locked] == 0.0)
    assert np.all((s0 >= robot.lower_limits) & (s0 <= robot.upper_limits))


def test_zero_action_standing(standing):
    env, obs, info = standing
    H0 = env.state()[0]
    for _ in range(75):  # 3 more seconds
        obs, r, terminated, truncated, info = env.step(ZERO)
        assert not terminated
    H, s, nu, s_ref = env.state()
    assert info["time"] == pytest.approx(4.0)
    assert H[2, 3] == pytest.approx(H0[2, 3], abs=2e-3) and abs(H[2, 3] - 0.613) < 0.01
    assert np.linalg.norm(H[:2, 3] - H0[:2, 3]) < 0.01  # no drift
    assert np.abs(s - s_ref).max() < 0.02  # PD tracks the postural within ~1 deg
    assert np.abs(nu).max() < 0.05
    m = env.measurements
    assert m.contact_left and m.contact_right
    assert m.force_left + m.force_right == pytest.approx(env.robot.mass * 9.81, rel=0.02)
    assert info["reward_kernels"]["com_projection"] == 1.0 and info["reward_kernels"]["feet_in_contact"] == 1.0
    assert sum(info["reward_terms"].values()) == pytest.approx(r)


def test_observation_matches_independent_quantities(standing):
    """Observation blocks vs PyBullet link states (CoM from link CoMs and nominal masses) and pinocchio."""
    env, _, _ = standing
    obs, _, _, _, _ = env.step(ZERO)
    robot, p, cid, body = env.robot, env.sim.p, env.sim.client, env.sim.body
    H, s, nu, _ = env.state()
    ctrl = robot.joint_indices("controlled")
    lo, hi = robot.lower_limits[ctrl], robot.upper_limits[ctrl]
    np.testing.assert_allclose(obs[SL["joint_positions"]], 2 * (s[ctrl] - lo) / (hi - lo) - 1, atol=1e-6)
    np.testing.assert_allclose(obs[SL["joint_velocities"]], nu[6:][ctrl] / np.pi, atol=1e-6)
    assert obs[SL["base_height"]][0] == pytest.approx(2 * H[2, 3] / 0.78 - 1, abs=1e-6)
    rpy = pin.rpy.matrixToRpy(H[:3, :3])
    np.testing.assert_allclose(obs[SL["base_orientation"]], rpy[:2] / (2 * np.pi), atol=1e-6)
    np.testing.assert_array_equal(obs[SL["contacts"]], [1, 1])
    # CoM velocity: mass-weighted link CoM velocities from PyBullet (nominal masses, no randomization).
    n = p.getNumJoints(body, physicsClientId=cid)
    masses = np.array([p.getDynamicsInfo(body, j, physicsClientId=cid)[0] for j in range(-1, n)])
    vels = [p.getBaseVelocity(body, physicsClientId=cid)[0]]
    vels += [p.getLinkState(body, j, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=cid)[6]
             for j in range(n)]
    v_com = masses @ np.array(vels) / masses.sum()
    np.testing.assert_allclose(obs[SL["com_velocity"]], v_com / 3.0, atol=1e-5)
    # Feet positions in the base frame: sole frames from pinocchio.
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, robot.q_pin(H, s))
    feet = [H[:3, :3].T @ (data.oMf[robot.frame_id(f)].translation - H[:3, 3]) for f in ("l_sole", "r_sole")]
    np.testing.assert_allclose(obs[SL["feet_positions"]], np.concatenate(feet) / 0.78, atol=1e-5)
    fz = env.measurements.force_left, env.measurements.force_right
    np.testing.assert_allclose(obs[SL["cop_forces"]], 2 * np.array(fz) / 330 - 1, atol=1e-5)


def test_observations_stay_in_the_box_under_random_actions():
    env = PushRecoveryEnv(push_mean_interval=0.5)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=1)
    top_speed = 0.0
    for _ in range(60):
        assert env.observation_space.contains(obs)
        obs, r, terminated, truncated, info = env.step(env.action_space.sample() * 3)  # out of range: clipped
        assert np.isfinite(r) and set(info["reward_terms"]) == set(info["reward_kernels"])
        top_speed = max(top_speed, np.abs(env.state()[2][6:]).max())
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    assert top_speed < 50.0  # an unstable explicit PD would hit PyBullet's 100 rad/s clamp


def test_default_gains_satisfy_the_explicit_pd_stability_bound():
    """dt * lambda_max(M^-1 D) < 2 (D = Kd + URDF damping) on random configurations (pinocchio oracle)."""
    env = PushRecoveryEnv(pushes=False, joint_control="explicit_pd")
    robot = env.robot
    damping = env.sim.controller.kd + env.sim.bodies.urdf_damping
    env.close()
    data = robot.new_data()
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        M = pin.crba(robot.model, data, robot.q_pin(np.eye(4), robot.random_joints(rng)))
        M = np.triu(M) + np.triu(M, 1).T
        worst = max(worst, np.max(np.linalg.eigvals(np.linalg.inv(M)[6:, 6:] * damping).real) * 1e-3)
    assert worst < 1.5


def test_forced_fall_terminates_with_minus_ten():
    env = PushRecoveryEnv(randomize=False, pushes=False, joint_position_std=0.0, joint_velocity_std=0.0)
    env.reset(seed=0, options={"pushes": [Push(0.4, 0.2, (0.0, 1500.0, 0.0))]})
    for _ in range(75):
        obs, r, terminated, truncated, info = env.step(ZERO)
        if terminated:
            break
    assert terminated and info["fallen"] and 0.4 < info["time"] < 3.0
    assert info["reward_terms"]["links_in_contact"] == -10.0
    assert env.state()[0][1, 3] > 0.2  # pushed towards +y
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(ZERO)
    env.close()
    limp = PushRecoveryEnv(randomize=False, pushes=False, joint_control="explicit_pd",
                           gains={k: (0.0, 0.0) for k in ("legs", "torso", "arms", "locked")})
    limp.reset(seed=0)
    for _ in range(50):
        *_, terminated, truncated, info = limp.step(ZERO)
        if terminated:
            break
    assert terminated and info["time"] < 2.0  # without PD torques the robot collapses
    limp.close()


def test_push_schedule_statistics():
    rng = np.random.default_rng(0)
    pushes = sample_push_schedule(rng, horizon=20_000.0, magnitude=200.0, duration=0.2, mean_interval=5.0)
    onsets = np.array([x.start for x in pushes])
    gaps = np.diff(onsets)
    assert gaps.mean() == pytest.approx(5.0, abs=0.1)
    assert gaps.min() >= 0.2 and gaps.max() <= 9.8  # never overlapping
    assert np.allclose([x.magnitude for x in pushes], 200.0) and all(x.duration == 0.2 for x in pushes)
    dirs = np.array([x.force for x in pushes]) / 200.0
    assert np.linalg.norm(dirs.mean(axis=0)) < 0.05
    from scipy.stats import kstest
    for k in range(3):  # each coordinate of a uniform unit vector is uniform on [-1, 1] (Archimedes)
        assert kstest(dirs[:, k], "uniform", args=(-1, 2)).pvalue > 1e-3
    v = uniform_sphere(np.random.default_rng(1), 20_000)
    np.testing.assert_allclose(np.cov(v.T), np.eye(3) / 3, atol=0.01)
    with pytest.raises(ValueError, match="mean_interval"):
        sample_push_schedule(rng, 10.0, duration=1.0, mean_interval=0.5)


def test_pushes_follow_the_schedule_in_the_env():
    env = PushRecoveryEnv(randomize=False, push_mean_interval=0.4, push_magnitude=50.0, episode_length=2.0)
    env.reset(seed=3)
    assert env.pushes and all(x.magnitude == pytest.approx(50.0) for x in env.pushes)
    gaps = np.diff([0.0] + [x.start for x in env.pushes])
    assert np.all(gaps >= 0.2 - 1e-12)
    first = env.pushes[0]
    active = []
    while True:
        *_, terminated, truncated, info = env.step(ZERO)
        active.append((info["time"], info["push_active"], info["pushes_started"]))
        if terminated or truncated:
            break
    t_on = [t for t, a, _ in active if a]
    assert t_on and min(t_on) >= first.start
    assert all(any(x.start <= t < x.end for x in env.pushes) == a for t, a, _ in active)
    env.close()


def test_seeding_reproduces_trajectories():
    actions = np.random.default_rng(5).uniform(-1, 1, (30, 23))
    a = PushRecoveryEnv(push_mean_interval=0.5)
    b = PushRecoveryEnv(push_mean_interval=0.5)
    first, r1 = rollout(a, 7, actions)
    rollout(a, 8, actions)  # another episode in between must not matter
    again, r2 = rollout(a, 7, actions)
    other, r3 = rollout(b, 7, actions)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, other)
    np.testing.assert_array_equal(r1, r3)
    different, _ = rollout(b, 9, actions)
    assert not np.array_equal(first[:5], different[:5])
    info_a = a.reset(seed=7)[1]
    assert info_a["friction"] == b.reset(seed=7)[1]["friction"] and 0.5 <= info_a["friction"] <= 3.0
    assert 0.0 <= info_a["delay"] <= 0.020 and info_a["mass"] != pytest.approx(a.robot.mass)
    a.close()
    b.close()


def test_snapshots_replay_the_same_future():
    """save_state / restore_state with randomization, a pending push and an actuation delay line."""
    env = PushRecoveryEnv(joint_position_std=0.0, joint_velocity_std=0.0, initial_clearance=0.0,
                          delay_range=(0.01, 0.02))
    pushes = [Push(0.3, 0.2, (60.0, 20.0, 0.0), "root_link")]
    rng = np.random.default_rng(3)
    before, after, other = (rng.uniform(-0.3, 0.3, (n, 23)) for n in (10, 20, 20))

    def future(actions):
        obs, rewards = [], []
        for a in actions:
            o, r, terminated, truncated, info = env.step(a)
            obs.append(o)
            rewards.append(r)
            assert not terminated
        return np.array(obs), np.array(rewards), info["time"]

    env.reset(seed=4, options={"pushes": pushes})
    assert env.reset(seed=4, options={"pushes": pushes})[1]["delay"] > 0
    future(before)
    snap = env.save_state()
    original = future(after)
    replays = []
    for _ in range(2):
        obs = env.restore_state(snap)
        assert env.time == pytest.approx(0.4) and obs.shape == (62,)
        replays.append(future(after))
        future(other)
    np.testing.assert_array_equal(replays[0][0], replays[1][0])
    np.testing.assert_array_equal(replays[0][1], replays[1][1])
    np.testing.assert_allclose(replays[0][0], original[0], rtol=0, atol=1e-4)
    np.testing.assert_allclose(replays[0][1], original[1], rtol=1e-5)
    env.discard_state(snap)
    with pytest.raises(TypeError, match="EnvSnapshot"):
        env.restore_state(snap.sim)
    snap = env.save_state()
    env.reset(seed=5)
    with pytest.raises(ValueError, match="valid until the next reset"):
        env.restore_state(snap)
    fresh = PushRecoveryEnv()
    with pytest.raises(RuntimeError, match="running episode"):
        fresh.save_state()
    fresh.close()
    env.close()


def test_actuation_delay_holds_back_the_references():
    """With a 40 ms delay the first agent step's references never reach the PD; with none they do."""
    moved = {}
    for delay in (0.0, 0.04):
        env = PushRecoveryEnv(randomize=False, pushes=False, joint_position_std=0.0, joint_velocity_std=0.0)
        env.reset(seed=0, options={"delay": delay})
        for _ in range(10):
            env.step(ZERO)
        elbow = env.robot.joint_index("l_elbow")
        k = list(env.robot.groups["controlled"]).index("l_elbow")
        s_before = env.state()[1][elbow]
        a = ZERO.copy()
        a[k] = 2.0
        env.step(a)
        moved[delay] = env.state()[1][elbow] - s_before
        assert env.state()[3][elbow] - s_before == pytest.approx(2.0 * ACTION_REPEAT * 1e-3, abs=0.02)
        env.close()
    assert moved[0.0] > 0.03 and abs(moved[0.04]) < 0.005


def test_reference_window_stops_the_unseen_windup():
    """Both feet down, a steady 0.1 rad/s on one hip roll winds its reference up, unseen, by 20 deg in 4 s
    (the joint cannot follow); ``reference_window`` bounds that gap, and a window that never binds
    changes nothing."""
    gaps, traces = {}, {}
    for w in (None, 0.1, 10.0):
        env = PushRecoveryEnv(randomize=False, pushes=False, joint_position_std=0.0, joint_velocity_std=0.0,
                              reference_window=w)
        env.reset(seed=0)
        j, k = env.robot.joint_index("l_hip_roll"), list(env.robot.groups["controlled"]).index("l_hip_roll")
        a = ZERO.copy()
        a[k] = -0.1
        obs = [env.step(ZERO if i < 10 else a)[0] for i in range(110)]
        _, s, _, s_ref = env.state()
        gaps[w], traces[w] = s_ref[j] - s[j], np.array(obs)
        assert not env.state()[0][2, 3] < 0.4   # still standing
        env.close()
    assert gaps[None] < np.deg2rad(-15.0)
    assert -0.1 - 0.1 * ACTION_REPEAT * 1e-3 - 1e-9 <= gaps[0.1] < -0.09
    np.testing.assert_array_equal(traces[10.0], traces[None])
    for bad in (0.0, -0.1, float("nan"), float("inf"), "wide"):
        with pytest.raises(ValueError, match="reference_window must be None or a finite number > 0"):
            PushRecoveryEnv(reference_window=bad)


def test_bad_actions_and_options():
    env = PushRecoveryEnv(randomize=False, pushes=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(23, np.nan))
    with pytest.raises(ValueError, match=r"shape \(23,\)"):
        env.step(np.zeros(22))
    with pytest.raises(TypeError, match="numeric"):
        env.step("fast")
    np.testing.assert_allclose(env.check_action(np.full(23, 10.0)), np.pi)  # clipped, not raised
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"wind": 1})
    with pytest.raises(TypeError, match="Push"):
        env.reset(options={"pushes": [(1.0, 0.2, (1, 0, 0))]})
    with pytest.raises(ValueError, match="push link 'nose'"):
        env.reset(options={"pushes": [Push(1.0, 0.2, (1, 0, 0), "nose")]})
    env.close()
    with pytest.raises(TypeError, match="unknown PushRecoveryEnv options"):
        PushRecoveryEnv(push_strength=3)
    with pytest.raises(ValueError, match="episode_length must be"):
        PushRecoveryEnv(episode_length=-1.0)
    with pytest.raises(ValueError, match="push_link 'nose'"):
        PushRecoveryEnv(push_link="nose")
    with pytest.raises(ValueError, match="push force"):
        Push(1.0, 0.2, (1.0, np.nan, 0.0))


def test_truncation_and_render():
    env = PushRecoveryEnv(render_mode="rgb_array", randomize=False, pushes=False, episode_length=0.12,
                          render_width=64, render_height=48)
    env.reset(seed=0)
    flags = [env.step(ZERO)[3] for _ in range(3)]
    assert flags == [False, False, True]
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()
    with pytest.raises(RuntimeError, match="render_mode"):
        PushRecoveryEnv(pushes=False).render()
