"""Searching the pushless training episodes for a way to stand (adherent_lite.envs.standing_search)."""

import numpy as np
import pytest

from adherent_lite.envs import evaluate_standing
from adherent_lite.envs.evaluation import trial_seeds
from adherent_lite.envs.policies import PostureReturnPolicy
from adherent_lite.envs.push_protocol import PRE_PUSH_GAIN
from adherent_lite.envs.recovery_search import CEMSettings
from adherent_lite.envs import standing_search as ss

TINY = CEMSettings(population=3, elites=1, iterations=1, horizon=0.16, knot_steps=2)
KW = dict(settings=TINY, replan_steps=2, control_time=0.16, tail=0.08, persist_iterations=0, episode_length=0.4)


def test_search_then_hold_and_the_episode_is_the_one_evaluate_standing_runs():
    seed = trial_seeds(1000, 1)[0]
    r = ss.receding_horizon_standing(seed=seed, search_seed=1, **KW)
    # searches at steps 0 and 2; the second is the last, so its whole 4-step plan runs: 2 + 4 searched steps
    assert r.searched_steps == 6 and r.rollouts == 2 * TINY.population
    assert r.actions.shape == (10, 23) and r.observations.shape == (11, 62) and r.stood and r.fall_time is None
    hold = PostureReturnPolicy(PRE_PUSH_GAIN)
    for k in range(r.searched_steps, len(r.actions)):
        np.testing.assert_allclose(r.actions[k], hold.predict(r.observations[k]), atol=1e-12)
    replayed = iter(r.actions)  # the oracle: evaluate_standing's episode 0 of seed 1000, fed the same actions
    seen = []
    st = evaluate_standing(lambda o: seen.append(o) or next(replayed), episodes=1, episode_length=0.4, seed=1000,
                           progress=False)
    assert st.success.tolist() == [True]
    np.testing.assert_allclose(np.array(seen), r.observations[:-1], atol=1e-6)  # restoring is exact to ~1e-9
    assert ss.replay_standing(r.actions[:r.searched_steps], seed, episode_length=0.4) == (True, None)


def test_a_replay_without_actions_is_the_hold_itself_and_its_noise_is_seeded():
    seed = trial_seeds(1000, 3)[2]  # an episode the posture hold falls in, about 1 s after the start
    hold = evaluate_standing(PostureReturnPolicy(PRE_PUSH_GAIN), episodes=3, episode_length=1.5, seed=1000, progress=False)
    stood, fall = ss.replay_standing(np.zeros((0, 23)), seed, episode_length=1.5)
    assert not stood and not hold.success[2] and fall == pytest.approx(hold.fall_times[2])
    noisy = [ss.replay_standing(np.zeros((10, 23)), seed, action_noise=1.0, noise_seed=s, episode_length=1.5)
             for s in (4, 4)]
    assert noisy[0] == noisy[1]
    for bad, match in [(np.zeros((3, 22)), "shape"), (np.full((3, 23), np.nan), "finite")]:
        with pytest.raises(ValueError, match=match):
            ss.replay_standing(bad, seed)
    with pytest.raises(ValueError, match="action_noise"):
        ss.replay_standing(np.zeros((1, 23)), seed, action_noise=-1.0)


def test_a_policys_recorded_actions_replay_to_its_own_episode():
    seed = trial_seeds(1000, 3)[2]
    hold = PostureReturnPolicy(PRE_PUSH_GAIN)
    acts = ss.policy_actions(hold, seed, steps=10, episode_length=1.5)
    assert acts.shape == (10, 23)
    by_itself = evaluate_standing(hold, episodes=3, episode_length=1.5, seed=1000, progress=False)
    stood, fall = ss.replay_standing(acts, seed, episode_length=1.5)  # its 10 actions, then itself again
    assert not stood and fall == pytest.approx(by_itself.fall_times[2])
    assert len(ss.policy_actions(hold, seed, steps=1000, episode_length=1.5)) == round(by_itself.fall_times[2] / 0.04)
    with pytest.raises(ValueError, match="steps"):
        ss.policy_actions(hold, seed, steps=0)


def test_the_search_is_seeded():
    seed = trial_seeds(1000, 1)[0]
    a, b, c = (ss.receding_horizon_standing(seed=seed, search_seed=s, **KW).actions for s in (1, 1, 2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[:6], c[:6])


def test_bad_input_is_rejected():
    for kwargs, match in [(dict(control_time=0.0), "control_time"), (dict(tail=np.nan), "tail"),
                          (dict(replan_steps=3), "multiple of knot_steps"), (dict(episode_length=-1.0), "episode_length"),
                          (dict(env_kwargs=dict(nonsense=1)), "nonsense")]:
        with pytest.raises((ValueError, TypeError), match=match):
            ss.receding_horizon_standing(**{**KW, **kwargs})


def test_grid_resumes_reads_back_and_rejects_malformed_files(tmp_path, monkeypatch):
    calls = []

    def fake(seed, episode_length, **options):
        calls.append(seed)
        stood = seed % 2 == 0
        return ss.StandingSearchResult(stood, None if stood else 0.5, np.zeros((3, 23)), 2, 7, np.zeros((4, 62)))

    monkeypatch.setattr(ss, "receding_horizon_standing", fake)
    out = tmp_path / "standing.csv"
    seeds = trial_seeds(5, 3)
    res = ss.searched_standing(out, episodes=3, seed=5, episode_length=2.0, progress=False, record_dir=tmp_path / "rec")
    assert calls == seeds and res.episode_length == 2.0
    for k, s in enumerate(seeds):  # the searched actions (2 of 3 steps), seed and outcome of each episode
        with np.load(tmp_path / "rec" / f"episode_{k:03d}.npz") as f:
            assert f["actions"].shape == (2, 23) and int(f["reset_seed"]) == s and bool(f["stood"]) == (s % 2 == 0)
    assert res.success.tolist() == [s % 2 == 0 for s in seeds]
    assert np.array_equal(np.isnan(res.fall_times), res.success)
    again = ss.searched_standing(out, episodes=3, seed=5, episode_length=2.0, progress=False)  # nothing left to run
    assert len(calls) == 3 and again.success.tolist() == res.success.tolist()
    with pytest.raises(ValueError, match="not \\(3, 6"):
        ss.searched_standing(out, episodes=3, seed=6, episode_length=2.0, progress=False)
    lines = out.read_text().splitlines()
    (tmp_path / "cut.csv").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(ValueError, match="episodes \\[2\\] of 3 are missing"):
        ss.load_searched_standing(tmp_path / "cut.csv")
    (tmp_path / "foreign.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a searched-standing CSV"):
        ss.load_searched_standing(tmp_path / "foreign.csv")
    with pytest.raises(ValueError, match="no searched-standing rows"):
        ss.load_searched_standing(tmp_path / "absent.csv")
    with pytest.raises(ValueError, match="episodes"):
        ss.searched_standing(out, episodes=0, progress=False)


def test_command_line_runs_the_grid(tmp_path, monkeypatch, capsys):
    from adherent_lite.cli import main

    seen = []
    monkeypatch.setattr(ss, "receding_horizon_standing", lambda seed, episode_length, **o: seen.append(o) or
                        ss.StandingSearchResult(True, None, np.zeros((1, 23)), 1, 1, np.zeros((2, 62))))
    assert main(["search-standing", "--out", str(tmp_path / "s.csv"), "--episodes", "2", "--control-time", "1.5",
                 "--tail", "2.5", "--persist-iterations", "3"]) == 0
    assert seen == [dict(control_time=1.5, tail=2.5, persist_iterations=3)] * 2
    assert "stood the whole 20 s in 2/2 episodes" in capsys.readouterr().out
