"""Searching the simulator for push recoveries (adherent_lite.envs.recovery_search): pieces vs oracles, seeds, errors."""

from dataclasses import replace

import numpy as np
import pytest

from adherent_lite.envs import Push
from adherent_lite.envs.config import AGENT_DT, MAX_JOINT_VELOCITY
from adherent_lite.envs.evaluation import protocol_env
from adherent_lite.envs.push_protocol import replay_recovery
from adherent_lite.envs.recovery_search import (CEMSettings, cem_search, knot_actions, receding_horizon_recovery,
                                                score_future, search_recovery)

TINY = CEMSettings(population=3, elites=1, iterations=2, horizon=0.2, knot_steps=2)


def test_knot_actions_interpolate_like_numpy_and_respect_the_bound():
    knots = np.random.default_rng(0).uniform(-4, 4, (4, 23))
    got = knot_actions(knots, 7, 2)
    t = np.arange(7) / 2
    oracle = np.stack([np.interp(t, np.arange(4), knots[:, j]) for j in range(23)], axis=1)
    np.testing.assert_allclose(got, np.clip(oracle, -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY), atol=1e-12)
    for bad, match in [(np.zeros((3, 22)), "shape"), (np.full((3, 23), np.nan), "finite")]:
        with pytest.raises(ValueError, match=match):
            knot_actions(bad, 4, 2)
    with pytest.raises(ValueError, match="do not cover"):
        knot_actions(np.zeros((2, 23)), 5, 2)


def test_settings_are_validated():
    assert CEMSettings(horizon=1.6, knot_steps=4).knots == 11 and CEMSettings(horizon=1.6).horizon_steps == 40
    for kwargs, match in [(dict(elites=40), "elites"), (dict(population=1), "population"),
                          (dict(smoothing=1.5), "smoothing"), (dict(horizon=0.01), "at least one agent step"),
                          (dict(initial_std=-1.0), "initial_std")]:
        with pytest.raises(ValueError, match=match):
            CEMSettings(**kwargs)


def test_liftoffs_count_each_foot_leaving_the_ground():
    from adherent_lite.envs.push_protocol import RecoverySearchResult

    feet = np.array([[1, 1], [0, 1], [0, 1], [1, 1], [1, 0], [0, 0], [1, 1]], bool)
    none = np.zeros((0, 23))
    r = RecoverySearchResult(1.0, 0.0, True, None, none, 0, [], feet, np.zeros((7, 3)), np.zeros((8, 62)), none)
    assert r.liftoffs == 3
    assert RecoverySearchResult(1.0, 0.0, True, None, none, 0, [], ~feet[:1], np.zeros((1, 3)), np.zeros((2, 62)),
                                none).liftoffs == 2


def test_score_counts_time_up_and_a_calm_end():
    env = protocol_env(1.0, 0.0, 10.0, None)
    env.reset(seed=0)
    score, stood = score_future(env, np.zeros((0, 23)), 10)
    v = np.linalg.norm(env.measurements.com_velocity)
    assert stood and score == pytest.approx(10 * AGENT_DT + 1 - v) and v < 0.05
    env.reset(seed=0, options={"pushes": [Push(0.0, 0.5, (600.0, 0.0, 0.0), "root_link")]})
    score, stood = score_future(env, np.zeros((0, 23)), 100)
    assert not stood and 0.2 < score < 2.0  # the time it took to fall
    env.close()


def test_the_posture_term_rewards_ending_near_the_postural():
    env = protocol_env(1.0, 2.0, 10.0, None)
    env.reset(seed=1)
    snapshot = env.save_state()
    plain, _ = score_future(env, np.zeros((0, 23)), 10)
    m = env.measurements
    e = np.linalg.norm(m.joint_positions - m.postural)  # the oracle: the end state's distance, measured by hand
    env.restore_state(snapshot)
    scored, stood = score_future(env, np.zeros((0, 23)), 10, posture_scale=0.5)
    assert stood and 0.0 < e < 0.5 and scored == pytest.approx(plain + 1.0 - e / 0.5, abs=1e-6)
    env.restore_state(snapshot)
    far, _ = score_future(env, np.full((10, 23), 0.5), 10, posture_scale=0.5)  # 0.2 rad per joint off: no bonus
    env.restore_state(snapshot)
    assert far == pytest.approx(score_future(env, np.full((10, 23), 0.5), 10)[0], abs=1e-6)
    with pytest.raises(ValueError, match="posture_scale"):
        CEMSettings(posture_scale=-1.0)
    env.discard_state(snapshot)
    env.close()


def test_a_hold_policy_ends_the_future_as_if_it_acted_itself():
    from adherent_lite.envs.policies import PostureReturnPolicy

    env, hold = protocol_env(1.0, 2.0, 10.0, None), PostureReturnPolicy(10.0)
    obs, _ = env.reset(seed=3)
    snapshot, plan = env.save_state(), np.full((3, 23), 0.3)
    score, stood = score_future(env, plan, 12, hold=hold, obs=obs)
    env.restore_state(snapshot)
    o = obs
    for k in range(12):  # the oracle: the same actions, stepped by hand
        o, *_ = env.step(plan[k] if k < 3 else hold.predict(o))
    v = np.linalg.norm(env.measurements.com_velocity)
    assert stood and score == pytest.approx(12 * AGENT_DT + 1 - v, abs=1e-6)
    env.restore_state(snapshot)
    assert score_future(env, plan, 12)[0] != pytest.approx(score, abs=1e-9)  # holding the references is another future
    with pytest.raises(ValueError, match="needs obs"):
        score_future(env, plan, 12, hold=hold)
    env.discard_state(snapshot)
    env.close()


def test_cem_is_seeded_leaves_the_env_where_it_was_and_never_forgets_its_best():
    env = protocol_env(1.0, 0.0, 10.0, None)
    env.reset(seed=0, options={"pushes": [Push(0.0, 0.2, (300.0, 0.0, 0.0), "root_link")]})
    obs0 = env.restore_state(env.save_state())
    runs = [cem_search(env, TINY, 30, np.random.default_rng(s)) for s in (1, 1, 2)]
    np.testing.assert_array_equal(runs[0].knots, runs[1].knots)
    assert runs[0].score == runs[1].score and not np.array_equal(runs[0].knots, runs[2].knots)
    for r in runs:
        assert r.rollouts == 6 and r.score == max(r.best_scores) and len(r.median_scores) == 2
    np.testing.assert_array_equal(env.restore_state(env.save_state()), obs0)  # the search restored its start
    persisted = cem_search(env, TINY, 30, np.random.default_rng(1), extra_iterations=2)  # nothing stands 300 N
    assert not persisted.stood and len(persisted.best_scores) == 4 and persisted.rollouts == 12
    again, stood = score_future(env, knot_actions(runs[0].knots, TINY.horizon_steps, TINY.knot_steps), 30)
    assert again == pytest.approx(runs[0].score, abs=1e-6) and stood == runs[0].stood  # the best replays
    env.close()


def test_a_robust_candidate_scores_its_worst_future():
    env = protocol_env(1.0, 0.0, 10.0, None)
    env.reset(seed=0, options={"pushes": [Push(0.0, 0.2, (30.0, 0.0, 0.0), "root_link")]})
    still = CEMSettings(population=2, elites=1, iterations=1, horizon=0.4, initial_std=1e-6)
    plain = cem_search(env, still, 25, np.random.default_rng(0))
    shaken = cem_search(env, replace(still, robust_draws=3, robust_noise=3.0), 25, np.random.default_rng(0))
    assert plain.stood and plain.rollouts == 2 and shaken.rollouts == 6
    assert shaken.score < plain.score and not shaken.stood  # the same near-zero plans, shaken at the bound, fall
    env.close()
    for kwargs, match in [(dict(robust_draws=0), "robust_draws"), (dict(robust_noise=-0.1), "robust_noise")]:
        with pytest.raises(ValueError, match=match):
            CEMSettings(**kwargs)


def test_searches_replay_in_the_protocol_and_reject_bad_input():
    easy = search_recovery(60.0, 1.0, TINY, tail=0.2, push_time=0.1, check_time=0.8)
    assert easy.success and easy.fall_time is None and easy.actions.shape == (5, 23)
    steps_after = int(round((0.8 - 0.1) / AGENT_DT))
    assert easy.feet.shape == (steps_after, 2) and easy.base_positions.shape == (steps_after, 3)
    still = search_recovery(60.0, 1.0, CEMSettings(population=2, elites=1, iterations=1, horizon=0.2, initial_std=1e-4),
                            tail=0.2, push_time=0.1, check_time=0.8)
    # ~zero action: the feet rock (contact lost for a few steps) but the robot ends on both, where it was
    runs = sum(len([g for g in "".join("1" if c else "0" for c in foot).split("1") if g]) for foot in still.feet.T)
    assert still.success and still.feet[-1].all() and still.liftoffs == runs
    assert np.linalg.norm(still.base_positions[-1, :2] - still.base_positions[0, :2]) < 0.02
    hard = search_recovery(700.0, 0.0, TINY, tail=0.2, push_time=0.1, check_time=2.0)
    assert not hard.success and 0.1 < hard.fall_time < 2.0
    mpc = receding_horizon_recovery(60.0, 0.0, TINY, replan_steps=2, control_time=0.2, tail=0.1, push_time=0.1,
                                    check_time=0.6)
    assert mpc.success and len(mpc.searches) == 3 and mpc.actions.shape == (5, 23) and mpc.rollouts == 18
    calm = receding_horizon_recovery(60.0, 0.0, TINY, replan_steps=2, control_time=0.2, tail=0.1, push_time=0.1,
                                     check_time=0.6, persist_iterations=3)  # candidates stand: no extra iterations
    assert calm.searches[0].stood and all(len(x.best_scores) == 2 for x in calm.searches if x.stood)
    kw = dict(push_time=0.1, check_time=0.6)
    assert replay_recovery(60.0, 0.0, mpc.actions, **kw) == (True, None)  # deterministic: replays to the same end
    assert replay_recovery(700.0, 0.0, hard.actions, push_time=0.1, check_time=2.0) == (False, hard.fall_time)
    still10, long = np.zeros((10, 23)), dict(push_time=0.1, check_time=1.5)
    assert replay_recovery(60.0, 0.0, still10, action_noise=1.0, noise_steps=0, **long) == (True, None)
    shaken, fall = replay_recovery(60.0, 0.0, still10, action_noise=1.0, **long)  # 1 rad/s noise for 0.4 s topples it
    assert not shaken and 0.5 < fall < 1.5
    for bad in [np.zeros((3, 22)), np.full((3, 23), np.nan)]:
        with pytest.raises(ValueError, match="actions"):
            replay_recovery(60.0, 0.0, bad, **kw)
    with pytest.raises(ValueError, match="push_time < check_time"):
        search_recovery(60.0, 0.0, TINY, push_time=2.0, check_time=1.0)
    with pytest.raises(ValueError, match="magnitude"):
        search_recovery(-5.0, 0.0, TINY)
    with pytest.raises(ValueError, match="multiple of knot_steps"):
        receding_horizon_recovery(60.0, 0.0, TINY, replan_steps=3)
    with pytest.raises(RuntimeError, match="fell"):
        search_recovery(60.0, 0.0, TINY, push_time=3.0, joint_noise_deg=30.0, seed=1)


def test_observations_are_what_an_executor_sees_and_the_plan_stays_the_label():
    kw = dict(replan_steps=2, control_time=0.2, tail=0.1, push_time=0.1, check_time=0.6)
    plain = receding_horizon_recovery(60.0, 0.0, TINY, **kw)
    assert np.array_equal(plain.planned, plain.actions)
    assert plain.observations.shape == (len(plain.feet) + 1, 62)
    seen = []

    def student(obs):
        seen.append(np.array(obs))
        return np.full(23, 0.05 * len(seen))

    dagger = receding_horizon_recovery(60.0, 0.0, TINY, executor=student, **kw)
    assert len(seen) == 5 and np.allclose(dagger.actions[:, 0], 0.05 * np.arange(1, 6))
    np.testing.assert_array_equal(np.array(seen), dagger.observations[:5])  # the obs before each executed step
    assert dagger.observations[0].tolist() == plain.observations[0].tolist()  # the same state at the onset
    assert not np.allclose(dagger.planned, dagger.actions)
    never = receding_horizon_recovery(60.0, 0.0, TINY, executor=student, executor_probability=0.0, **kw)
    assert len(seen) == 5 and np.array_equal(never.actions, never.planned)
    late = receding_horizon_recovery(60.0, 0.0, TINY, reaction_steps=1, **kw)  # the hold acts first, then 2 replans
    assert len(late.searches) == 2 and np.array_equal(late.actions[0], late.planned[0])
    assert late.observations[0].tolist() == plain.observations[0].tolist() and late.actions.shape == (5, 23)
    shaken = receding_horizon_recovery(60.0, 0.0, TINY, action_noise=0.1, **kw)
    assert 0.07 < np.std(shaken.actions - shaken.planned) < 0.13  # N(0, 0.1) on every executed action
    again = receding_horizon_recovery(60.0, 0.0, TINY, action_noise=0.1, **kw)
    np.testing.assert_array_equal(again.actions, shaken.actions)  # seeded
    with pytest.raises(ValueError, match="action_noise"):
        receding_horizon_recovery(60.0, 0.0, TINY, action_noise=-0.1, **kw)
    with pytest.raises(TypeError, match="predict"):
        receding_horizon_recovery(60.0, 0.0, TINY, executor="policy.pt", **kw)
    with pytest.raises(ValueError, match="executor_probability"):
        receding_horizon_recovery(60.0, 0.0, TINY, executor=student, executor_probability=1.5, **kw)


def test_grid_resumes_reads_back_and_rejects_malformed_files(tmp_path, monkeypatch):
    from adherent_lite.envs import recovery_grid

    out = tmp_path / "grid.csv"
    kwargs = dict(directions=2, settings=TINY, push_time=0.1, check_time=0.6, control_time=0.1, tail=0.1)
    first = recovery_grid.searched_recovery_grid(out, [60.0], **kwargs)
    assert first.success.shape == (1, 2, 1) and first.success_rate[0, 0] == 1.0
    text = out.read_text()
    calls = []
    monkeypatch.setattr(recovery_grid, "_run_trial", lambda job: calls.append(job) or {})
    again = recovery_grid.searched_recovery_grid(out, [60.0], **kwargs)  # nothing left to do
    assert calls == [] and out.read_text() == text
    np.testing.assert_array_equal(again.success, first.success)
    out.write_text("\n".join(text.splitlines()[:2]) + "\n")  # an interrupted run: one trial of two
    with pytest.raises(ValueError, match="1 of 2 .* cells are missing"):
        recovery_grid.load_searched_recoveries(out)
    with pytest.raises(ValueError, match="no rows for method 'open_loop'"):
        recovery_grid.load_searched_recoveries(out, method="open_loop")
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a searched-recovery CSV"):
        recovery_grid.load_searched_recoveries(tmp_path / "bad.csv")
    with pytest.raises(ValueError, match="method"):
        recovery_grid.searched_recovery_grid(out, [60.0], method="ppo")
