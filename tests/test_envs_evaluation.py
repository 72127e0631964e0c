"""Evaluation protocols of §4.3.3, policy files and episode recordings (tiny grids: they are slow)."""

import json

import numpy as np
import pytest
import torch

from adherent_lite.envs import (Push, PushRecoveryEnv, ZeroPolicy, evaluate_planar_pushes, evaluate_random_pushes,
                                evaluate_thrown_sphere, load_pretrained_push_policy, record_episode)
from adherent_lite.envs.evaluation import consecutive_withstood, run_episode
from adherent_lite.envs.policies import PushPolicy, load_push_policy, save_push_policy
from adherent_lite.rl.policies import GaussianPolicy, RunningMeanStd


def test_planar_pushes_public_api_and_outcomes():
    """Zero-action PD: stands without a push, falls under 600 N, in the push's direction."""
    r = evaluate_planar_pushes(ZeroPolicy(), magnitudes=[0, 600], directions=2, friction=1.0, trials=1, seed=0,
                               push_time=0.4, check_time=1.6, joint_noise_deg=0.0)
    assert r.success_rate.shape == (2, 2) and r.success.shape == (2, 2, 1)
    np.testing.assert_array_equal(r.success_rate, [[1.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(r.angles, [0.0, np.pi])
    assert np.all((r.fall_times[1] > 0.4) & (r.fall_times[1] <= 1.6)) and np.all(np.isnan(r.fall_times[0]))
    assert r.friction == 1.0 and r.duration == 0.2
    # A callable works as a policy too; inputs are checked.
    r2 = evaluate_planar_pushes(lambda obs: np.zeros(23), magnitudes=[0], directions=1, push_time=0.1,
                                check_time=0.2, joint_noise_deg=0.0)
    assert r2.success_rate.tolist() == [[1.0]]
    with pytest.raises(ValueError, match="magnitudes"):
        evaluate_planar_pushes(ZeroPolicy(), magnitudes=[-10])
    with pytest.raises(ValueError, match="directions"):
        evaluate_planar_pushes(ZeroPolicy(), directions=0)
    with pytest.raises(ValueError, match="push_time < check_time"):
        evaluate_planar_pushes(ZeroPolicy(), magnitudes=[10], push_time=3.0, check_time=2.0)
    with pytest.raises(TypeError, match="predict"):
        evaluate_planar_pushes(object(), magnitudes=[10])


def test_random_pushes_count_consecutive_withstood():
    ps = [Push(1.0, 0.2, (1, 0, 0)), Push(3.0, 0.2, (1, 0, 0)), Push(5.0, 0.2, (1, 0, 0))]
    assert consecutive_withstood(ps, None, 8.0) == 3
    assert consecutive_withstood(ps, 3.5, 8.0) == 1  # fell after the 2nd push started
    assert consecutive_withstood(ps, 0.5, 8.0) == 0
    assert consecutive_withstood(ps, 7.0, 8.0) == 2  # the 3rd is withstood only if standing at the end
    r = evaluate_random_pushes(ZeroPolicy(), magnitudes=[20, 800], durations=[0.2], link="chest", trials=1,
                               episode_length=3.0, mean_interval=1.0, settle_time=0.5, joint_noise_deg=0.0)
    assert r.consecutive.shape == (2, 1, 1) and r.link == "chest"
    assert r.survived[0, 0, 0] and r.consecutive[0, 0, 0] == r.pushes_applied[0, 0, 0] > 0  # gentle pushes
    assert not r.survived[1, 0, 0] and r.consecutive[1, 0, 0] <= 1  # 800 N x 0.2 s on the chest
    with pytest.raises(ValueError, match="durations"):
        evaluate_random_pushes(ZeroPolicy(), durations=[0.0])


def test_thrown_sphere_hits_the_robot():
    light = evaluate_thrown_sphere(ZeroPolicy(), directions=1, trials=1, throw_time=0.3, check_time=1.0,
                                   joint_noise_deg=0.0)
    assert light.hit.all() and light.success.shape == (1, 1)
    heavy = evaluate_thrown_sphere(ZeroPolicy(), directions=1, mass=60.0, speed=3.0, throw_time=0.3,
                                   check_time=1.5, joint_noise_deg=0.0)
    assert heavy.hit.all() and not heavy.success.any()  # a 180 Ns blow knocks the bare PD over


def test_run_episode_stops_at_until_and_returns_the_summed_reward():
    env = PushRecoveryEnv(randomize=False, pushes=False, joint_position_std=0.0, joint_velocity_std=0.0)
    terms = []
    out = run_episode(env, ZeroPolicy(), seed=0, until=0.2,
                      callback=lambda e, obs, info: terms.append(sum(info["reward_terms"].values())))
    # Oracle: the same deterministic episode stepped by hand, its rewards summed here.
    env.reset(seed=0)
    by_hand = [env.step(np.zeros(23))[1] for _ in range(5)]
    assert out == {"fell": False, "fall_time": None, "time": pytest.approx(0.2),
                   "return": pytest.approx(sum(by_hand), rel=1e-12), "steps": 5}
    assert out["return"] == pytest.approx(sum(terms), rel=1e-9)  # the Table 4.2 terms add up to it
    assert min(by_hand) > 0  # a standing robot earns every step, so a dropped step would show
    env.close()


def _actor():
    actor = GaussianPolicy(62, 23, hidden=(16, 8), activation="relu", seed=0)
    with torch.no_grad():
        for p in actor.parameters():
            p.normal_(0.0, 0.3, generator=torch.Generator().manual_seed(1))
    return actor


def test_policy_file_roundtrip(tmp_path):
    actor = _actor()
    rms = RunningMeanStd(62)
    rms.update(np.random.default_rng(0).normal(2.0, 3.0, (100, 62)))
    bound = np.full(23, np.pi)
    path = save_push_policy(tmp_path / "push_recovery_policy.pt", actor, -bound, bound, "clip", rms, {"steps": 10})
    assert (tmp_path / "push_recovery_policy_obs.npz").exists()
    policy = load_push_policy(path)
    obs = np.random.default_rng(1).normal(size=(5, 62))
    expected = actor(torch.as_tensor(rms.normalize(obs), dtype=torch.float32)).detach().numpy()
    np.testing.assert_allclose(policy.predict(obs), np.clip(expected, -np.pi, np.pi), rtol=1e-5, atol=1e-6)
    assert policy.predict(obs[0]).shape == (23,) and policy.metadata == {"steps": 10}
    noisy = policy.predict(obs, deterministic=False)
    assert noisy.shape == (5, 23) and not np.allclose(noisy, policy.predict(obs))
    with pytest.raises(ValueError, match=r"obs must have shape \(62,\)"):
        policy.predict(np.zeros(61))
    # Loaded through the public loader from an explicit path, and usable by the protocols.
    loaded = load_pretrained_push_policy(path)
    assert isinstance(loaded, PushPolicy)
    r = evaluate_planar_pushes(loaded, magnitudes=[0], directions=1, push_time=0.1, check_time=0.2)
    assert r.success_rate.shape == (1, 1)


def test_ppo_checkpoint_is_accepted(tmp_path):
    from adherent_lite.rl import PPO

    ppo = PPO(lambda: PushRecoveryEnv(pushes=False, episode_length=0.2), n_envs=1, batch_size=8, minibatch_size=8,
              hidden=(8,), activation="relu", normalize_obs=True, seed=0)
    try:
        ppo.save(tmp_path / "ckpt.pt")
        policy = load_push_policy(tmp_path / "ckpt.pt")
        obs = np.random.default_rng(0).uniform(-1, 1, (3, 62))
        np.testing.assert_allclose(policy.predict(obs), ppo.predict(obs), rtol=1e-5, atol=1e-6)
    finally:
        ppo.close()


def test_missing_pretrained_policy_names_the_training_command(tmp_path, monkeypatch):
    monkeypatch.setenv("ADHERENT_LITE_DATA", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="adherent-lite train-push"):
        load_pretrained_push_policy()
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_pretrained_push_policy(tmp_path / "nope.pt")
    (tmp_path / "bad.pt").write_bytes(b"")
    torch.save({"format": "something else"}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="neither a push-policy file"):
        load_push_policy(tmp_path / "bad.pt")


def test_record_episode_to_meshcat_animation():
    env = PushRecoveryEnv(randomize=False, joint_position_std=0.0, joint_velocity_std=0.0,
                          render_mode="rgb_array", render_width=32, render_height=24)
    rec = record_episode(env, ZeroPolicy(), seconds=0.4, seed=0, options={"pushes": [Push(0.1, 0.2, (50, 0, 0))]},
                         render=True)
    env.close()
    assert rec.times.shape == (11,) and rec.H_base.shape == (11, 4, 4) and rec.s.shape == (11, 32)
    assert len(rec.frames) == 11 and rec.frames[0].shape == (24, 32, 3)
    assert not rec.fell and rec.duration == pytest.approx(0.4)
    assert set(rec.reward_terms) >= {"postural", "links_in_contact"} and rec.reward_terms["postural"].shape == (11,)
    np.testing.assert_allclose(sum(rec.reward_terms.values()), rec.rewards, atol=1e-9)
    scene = rec.animation(stride=2, mesh_cell=0.05)
    html = scene.to_html()
    assert "MeshCat.Viewer" in html and scene.n_commands > 10
    with pytest.raises(ValueError, match="stride"):
        rec.animation(stride=0)


def test_train_push_recovery_writes_logs_policy_and_resumes(tmp_path):
    from adherent_lite.envs.training import train_push_recovery

    kw = dict(n_envs=1, seed=0, env_kwargs={"episode_length": 0.4}, batch_size=20, minibatch_size=10, n_epochs=1,
              hidden=(8,), value_hidden=(8,), progress=False)
    train_push_recovery(tmp_path, total_timesteps=20, **kw).close()
    for name in ("progress.csv", "checkpoint.pt", "push_recovery_policy.pt", "train_info.json"):
        assert (tmp_path / name).exists(), name
    assert "reward_terms/postural" in (tmp_path / "progress.csv").read_text().splitlines()[0]
    ppo = train_push_recovery(tmp_path, total_timesteps=40, resume=True, **kw)
    assert ppo.num_timesteps == 40 and ppo.iteration == 2
    obs = np.zeros((2, 62))
    np.testing.assert_allclose(load_push_policy(tmp_path / "push_recovery_policy.pt").predict(obs), ppo.predict(obs),
                               rtol=1e-5, atol=1e-6)
    ppo.close()
    # exploration_std replaces the learned std of a resumed run (nothing left to train: it stays as set).
    ppo = train_push_recovery(tmp_path, total_timesteps=40, resume=True, exploration_std=0.05, **kw)
    np.testing.assert_allclose(ppo.policy.log_std.detach().exp().numpy(), 0.05, rtol=1e-6)
    assert ppo.policy.log_std.requires_grad
    ppo.close()
    assert json.loads((tmp_path / "train_info.json").read_text())["exploration_std_set"] == 0.05
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="exploration_std"):
            train_push_recovery(tmp_path, total_timesteps=40, resume=True, exploration_std=bad, **kw)
    # A GAE lambda given on --resume replaces the preset's 1 and stays in the checkpoint.
    train_push_recovery(tmp_path, total_timesteps=60, resume=True, lam=0.9, **kw).close()
    assert json.loads((tmp_path / "train_info.json").read_text())["ppo_config"]["lam"] == 0.9
    ppo = train_push_recovery(tmp_path, total_timesteps=60, resume=True, **kw)
    assert ppo.config["lam"] == 0.9 and ppo.num_timesteps == 60
    ppo.close()
    with pytest.raises(ValueError, match="lam"):
        train_push_recovery(tmp_path, total_timesteps=80, resume=True, lam=1.5, **kw)


def test_evaluate_standing_on_the_training_distribution():
    from adherent_lite.envs import evaluate_standing

    calm = dict(randomize=False, joint_position_std=0.0, joint_velocity_std=0.0, initial_clearance=0.0)
    r = evaluate_standing(ZeroPolicy(), episodes=1, episode_length=1.0, env_kwargs=calm, progress=False)
    assert r.success_rate == 1.0 and np.isnan(r.fall_times).all() and r.mean_standing_time == 1.0
    # The thesis' initial state (10 deg, 90 deg/s, raised base) topples the bare PD within ~2 s.
    r = evaluate_standing(ZeroPolicy(), episodes=3, episode_length=4.0, seed=1, progress=False)
    again = evaluate_standing(ZeroPolicy(), episodes=3, episode_length=4.0, seed=1, progress=False)
    assert r.success_rate == 0.0 and np.all((r.fall_times > 0) & (r.fall_times < 4.0))
    assert r.mean_standing_time == pytest.approx(r.fall_times.mean())
    np.testing.assert_array_equal(r.fall_times, again.fall_times)
    with pytest.raises(ValueError, match="episodes"):
        evaluate_standing(ZeroPolicy(), episodes=0)
    with pytest.raises(ValueError, match="episode_length"):
        evaluate_standing(ZeroPolicy(), episode_length=-1.0)


def test_posture_return_policy_reads_the_joints_from_the_observation():
    from adherent_lite.envs import PostureReturnPolicy

    env = PushRecoveryEnv(randomize=False, pushes=False)
    obs, _ = env.reset(seed=2)
    ctrl = env.robot.joint_indices("controlled")
    _, s, _, _ = env.state()  # true joint positions: an independent path from the normalized observation
    pol = PostureReturnPolicy(gain=2.0)
    np.testing.assert_allclose(pol.predict(obs), np.clip(2.0 * (env.postural[ctrl] - s[ctrl]), -np.pi, np.pi),
                               atol=1e-5)
    assert pol.predict(np.stack([obs, obs])).shape == (2, 23)
    assert np.abs(PostureReturnPolicy(gain=1e3).predict(obs)).max() == pytest.approx(np.pi)
    env.close()
    with pytest.raises(ValueError, match="gain"):
        PostureReturnPolicy(gain=-1.0)
    with pytest.raises(ValueError, match="obs"):
        pol.predict(np.zeros(61))


def test_gaussian_action_noise_is_seeded_and_has_the_std():
    from adherent_lite.envs import GaussianActionNoise

    obs = np.zeros(62)
    a = np.array([GaussianActionNoise(ZeroPolicy(), 0.1, seed=4).predict(obs) for _ in range(1)])
    b = np.array([GaussianActionNoise(ZeroPolicy(), 0.1, seed=4).predict(obs) for _ in range(1)])
    np.testing.assert_array_equal(a, b)
    noisy = GaussianActionNoise(ZeroPolicy(), 0.1, seed=0)
    samples = np.array([noisy.predict(obs) for _ in range(400)])
    assert abs(samples.std() - 0.1) < 0.005 and abs(samples.mean()) < 0.005
    from adherent_lite.robots import icub

    robot = icub()
    controlled = [robot.joint_names[i] for i in robot.joint_indices("controlled")]
    legs = [n for n in controlled if n in robot.groups["legs"]]
    a = GaussianActionNoise(ZeroPolicy(), 0.1, seed=0, joints=legs).predict(obs)
    is_leg = np.isin(controlled, legs)
    assert is_leg.sum() == 12 and np.all(a[~is_leg] == 0.0) and np.all(a[is_leg] != 0.0)
    with pytest.raises(ValueError, match="l_knee_x"):
        GaussianActionNoise(ZeroPolicy(), 0.1, joints=["l_knee_x"])
    with pytest.raises(ValueError, match="non-empty"):
        GaussianActionNoise(ZeroPolicy(), 0.1, joints=[])
    with pytest.raises(TypeError, match="predict"):
        GaussianActionNoise(lambda o: o, 0.1)
    with pytest.raises(ValueError, match="std"):
        GaussianActionNoise(ZeroPolicy(), -0.1)


def test_parallel_evaluations_equal_the_serial_ones():
    """workers=2 runs the same trials in two processes: bit-identical results, returns included."""
    from functools import partial

    from adherent_lite.envs import PostureReturnPolicy, evaluate_standing
    from adherent_lite.envs.evaluation import protocol_env, run_trials

    policy = PostureReturnPolicy(10.0)
    kw = dict(magnitudes=[0, 150], directions=3, trials=1, seed=0, push_time=0.4, check_time=1.6, progress=False)
    serial, parallel = (evaluate_planar_pushes(policy, workers=w, **kw) for w in (1, 2))
    np.testing.assert_array_equal(serial.success, parallel.success)
    np.testing.assert_array_equal(serial.fall_times, parallel.fall_times)
    st = [evaluate_standing(policy, episodes=3, episode_length=1.5, seed=1, progress=False, workers=w) for w in (1, 3)]
    np.testing.assert_array_equal(st[0].fall_times, st[1].fall_times)
    rp = [evaluate_random_pushes(ZeroPolicy(), magnitudes=[300], durations=[0.2], trials=2, episode_length=2.0,
                                 mean_interval=0.5, settle_time=0.3, progress=False, workers=w) for w in (1, 2)]
    np.testing.assert_array_equal(rp[0].consecutive, rp[1].consecutive)
    np.testing.assert_array_equal(rp[0].pushes_applied, rp[1].pushes_applied)
    # the episodes themselves are the same, to the last bit of their summed reward
    jobs = [(s, None) for s in (3, 4, 5)]
    make = partial(protocol_env, 1.0, 2.0, 0.8, None)
    assert run_trials(make, policy, jobs, workers=1) == run_trials(make, policy, jobs, workers=2)


def test_parallel_evaluations_reject_stateful_policies_and_report_worker_errors():
    import os
    import time
    from functools import partial

    from adherent_lite.envs.evaluation import protocol_env, run_trials
    from adherent_lite.envs.policies import GaussianActionNoise

    with pytest.raises(ValueError, match="workers=1"):
        evaluate_planar_pushes(GaussianActionNoise(ZeroPolicy(), 0.1), magnitudes=[0], directions=2, workers=2)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        evaluate_planar_pushes(ZeroPolicy(), magnitudes=[0], directions=1, workers=0)
    with pytest.raises(ValueError, match="episode_length"):  # bad arguments raise here, not in a worker
        run_trials(partial(protocol_env, 1.0, 2.0, -1.0, None), ZeroPolicy(), [(0, None)] * 2, workers=2)

    parent = os.getpid()

    def policy(obs):
        if os.getpid() != parent:
            raise RuntimeError("boom in the worker")
        time.sleep(0.1)  # leave the worker time to start and take a job
        return np.zeros(23)

    with pytest.raises(RuntimeError, match="evaluation worker failed: RuntimeError: boom in the worker"):
        run_trials(partial(protocol_env, 1.0, 0.0, 0.2, None), policy, [(k, None) for k in range(6)], workers=2)


def _square(x):
    if x < 0:
        raise ValueError(f"negative {x}")
    return x * x


def test_process_map_keeps_the_order_and_raises_the_jobs_errors():
    from adherent_lite.envs.evaluation import process_map

    assert list(process_map(_square, range(7), workers=3)) == [x * x for x in range(7)]
    assert list(process_map(_square, [3], workers=4)) == [9]
    with pytest.raises(ValueError, match="negative -2"):
        list(process_map(_square, [1, -2, 3], workers=2))
    with pytest.raises(ValueError, match="workers must be >= 1"):
        list(process_map(_square, [1, 2], workers=0))
