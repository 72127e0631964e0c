"""Imitation warm start (ours): the cloned actor reproduces its teacher; options and errors."""

import numpy as np
import pytest
import torch

from adherent_lite.envs.policies import PostureReturnPolicy
from adherent_lite.envs.warm_start import clone_into_actor, collect_teacher_states
from adherent_lite.rl.policies import GaussianPolicy


def test_cloned_actor_matches_the_teacher_on_held_out_states():
    teacher = PostureReturnPolicy(10.0)
    obs, act = collect_teacher_states(teacher, steps=600, noise_std=0.3, seed=0,
                                      env_kwargs=dict(pushes=False, episode_length=2.0))
    np.testing.assert_allclose(act, teacher.predict(obs), atol=1e-9)  # the recorded labels are the teacher's
    actor = GaussianPolicy(62, 23, hidden=(64, 64), activation="relu", seed=0)
    test_obs = obs[500:]
    before = np.mean((actor(torch.as_tensor(test_obs, dtype=torch.float32)).detach().numpy() - act[500:]) ** 2)
    losses = clone_into_actor(actor, obs[:500], act[:500], epochs=60, lr=3e-3, batch_size=32, seed=0)
    after = np.mean((actor(torch.as_tensor(test_obs, dtype=torch.float32)).detach().numpy() - act[500:]) ** 2)
    assert losses[-1] < 0.2 * losses[0]
    assert after < 0.5 * before  # generalizes to states (another episode) it was not fitted on


def test_same_seed_same_states_and_bad_input():
    kw = dict(steps=20, seed=3, env_kwargs=dict(pushes=False))
    a = collect_teacher_states(PostureReturnPolicy(5.0), **kw)
    b = collect_teacher_states(PostureReturnPolicy(5.0), **kw)
    np.testing.assert_array_equal(a[0], b[0])
    actor = GaussianPolicy(62, 23, hidden=(8,), seed=0)
    with pytest.raises(ValueError, match="actor maps 62 -> 23"):
        clone_into_actor(actor, np.zeros((4, 61)), np.zeros((4, 23)))
    with pytest.raises(ValueError, match="same N"):
        clone_into_actor(actor, np.zeros((4, 62)), np.zeros((3, 23)))
    with pytest.raises(ValueError, match="noise_std"):
        collect_teacher_states(PostureReturnPolicy(5.0), steps=2, noise_std=-1.0)


def test_training_with_warm_start_records_it(tmp_path):
    from adherent_lite.envs.training import train_push_recovery

    kw = dict(n_envs=1, seed=0, env_kwargs={"episode_length": 0.2}, batch_size=10, minibatch_size=10, n_epochs=1,
              hidden=(8,), value_hidden=(8,), progress=False)
    ppo = train_push_recovery(tmp_path, total_timesteps=10, warm_start={"steps": 50, "epochs": 5}, **kw)
    ppo.close()
    import json
    info = json.loads((tmp_path / "train_info.json").read_text())["warm_start"]
    assert info["steps"] == 50 and info["mse_last_epoch"] < info["mse_first_epoch"]
    with pytest.raises(ValueError, match="unknown warm_start options"):
        train_push_recovery(tmp_path / "b", total_timesteps=10, warm_start={"gian": 3}, **kw)
    with pytest.raises(ValueError, match="without normalize_obs"):
        train_push_recovery(tmp_path / "c", total_timesteps=10, warm_start={}, normalize_obs=True, **kw)
