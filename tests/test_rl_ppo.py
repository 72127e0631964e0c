"""The PPO trainer: learning on Pendulum-v1, truncation bootstrap, logging, checkpoints, seeding, errors."""

import csv

import gymnasium as gym
import numpy as np
import pytest
import torch

from adherent_lite.rl import PPO, update_kl_coef
from adherent_lite.rl import experiments


class CountingEnv(gym.Env):
    """Deterministic toy env: obs = [t / L, 1]; reward 1 per step; ends after L steps; reports reward terms."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, length=5, terminate=False):
        self.length, self.terminate = length, terminate

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 1.0], np.float32), {}

    def step(self, action):
        assert self.action_space.contains(np.asarray(action, np.float32))
        self.t += 1
        end = self.t >= self.length
        obs = np.array([self.t / self.length, 1.0], np.float32)
        info = {"reward_terms": {"alive": 1.0, "time": float(self.t)}}
        return obs, 1.0, end and self.terminate, end and not self.terminate, info


def pendulum():
    return gym.make("Pendulum-v1")


SMALL = dict(n_envs=2, batch_size=128, minibatch_size=32, n_epochs=2)


def _stable(history):
    """The log without wall-clock fields, NaN (no episode finished yet) written as None so == works."""
    return [{k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in row.items() if k not in ("time_s", "fps")}
            for row in history]


def test_ppo_learns_pendulum():
    """A real learning test: 50k steps take the deterministic return from about -1200 to about -200.

    (Seeds 0, 1, 2 of this configuration measured -190, -181, -216 over 20 evaluation episodes.)
    """
    ppo = PPO.from_preset("pendulum", pendulum, seed=0, batch_size=1024, minibatch_size=64, lr_schedule="constant")
    before = ppo.evaluate(n_episodes=10, seed=100)["mean"]
    ppo.learn(total_timesteps=50_000, progress=False)
    after = ppo.evaluate(n_episodes=10, seed=100)["mean"]
    ppo.close()
    print(f"Pendulum-v1 mean return: before {before:.0f}, after {after:.0f}")
    assert after > before + 600, (before, after)
    assert after > -500, after
    assert ppo.history[-1]["ep_return_mean"] > ppo.history[0]["ep_return_mean"] + 500


def test_truncated_episodes_bootstrap_from_the_final_observation():
    ppo = PPO(lambda: CountingEnv(length=3), n_envs=2, batch_size=12, minibatch_size=4, seed=0)
    buf = ppo._collect()
    assert buf["truncated"][[2, 5], :].all() and not buf["terminated"].any()
    with torch.no_grad():
        v_final = float(ppo.value(torch.tensor([[1.0, 1.0]])))  # final obs [3/3, 1] is never in buf["obs"]
    np.testing.assert_allclose(buf["final_values"][[2, 5], :], v_final, rtol=1e-6)
    np.testing.assert_allclose(buf["obs"][3], [[0.0, 1.0]] * 2)  # the row after the cut starts a new episode
    ppo.close()
    ppo_t = PPO(lambda: CountingEnv(length=3, terminate=True), n_envs=1, batch_size=6, minibatch_size=3, seed=0)
    buf_t = ppo_t._collect()
    assert buf_t["terminated"][[2, 5], 0].all() and np.all(buf_t["final_values"] == 0.0)
    ppo_t.close()


def test_episode_statistics_and_reward_terms_are_logged(tmp_path, capsys):
    with PPO(lambda: CountingEnv(length=5), seed=0, **{**SMALL, "batch_size": 20, "minibatch_size": 10}) as ppo:
        ppo.learn(40, log_csv=tmp_path / "log.csv")  # progress=None: quiet when not on a terminal
    assert capsys.readouterr().err == ""
    row = ppo.history[-1]
    assert row["episodes"] == 4 and row["ep_return_mean"] == 5.0 and row["ep_length_mean"] == 5.0
    assert row["reward_terms/alive"] == 5.0 and row["reward_terms/time"] == 1 + 2 + 3 + 4 + 5
    for key in ("approx_kl", "clip_fraction", "explained_variance", "kl", "value_loss", "entropy", "lr"):
        assert key in row
    rows = list(csv.DictReader(open(tmp_path / "log.csv")))
    assert len(rows) == 2 and float(rows[-1]["reward_terms/time"]) == 15.0
    log = experiments.read_log_csv(tmp_path / "log.csv")
    for key, column in log.items():
        expected = [row[key] for row in ppo.history]
        np.testing.assert_allclose(column, np.asarray(expected, float), rtol=1e-12, equal_nan=True)
    assert not list(tmp_path.glob("*.tmp"))


def test_callback_runs_each_iteration_and_extends_the_log(tmp_path):
    seen = []

    def callback(ppo, row):
        seen.append((ppo.iteration, row["timesteps"]))
        return {"extra": 10.0 * ppo.iteration} if ppo.iteration % 2 == 0 else None

    with PPO(lambda: CountingEnv(length=5), seed=0, **{**SMALL, "batch_size": 20, "minibatch_size": 10}) as ppo:
        ppo.learn(60, log_csv=tmp_path / "log.csv", callback=callback)
    assert seen == [(1, 20), (2, 40), (3, 60)]
    assert [row.get("extra") for row in ppo.history] == [None, 20.0, None]
    rows = list(csv.DictReader(open(tmp_path / "log.csv")))
    assert [r["extra"] for r in rows] == ["", "20.0", ""]


def test_same_seed_same_run_and_sync_equals_async():
    runs = []
    for seed, vec in ((0, "sync"), (0, "sync"), (1, "sync"), (0, "async")):
        with PPO(pendulum, seed=seed, vectorization=vec, normalize_obs=True, **SMALL) as ppo:
            ppo.learn(256, progress=False)
            runs.append((_stable(ppo.history), [p.detach().clone() for p in ppo.policy.parameters()]))
    (h0, p0), (h1, p1), (h2, p2), (h3, p3) = runs
    assert h0 == h1 and all(torch.equal(a, b) for a, b in zip(p0, p1))
    assert h0 != h2 and not all(torch.equal(a, b) for a, b in zip(p0, p2))
    assert h0 == h3 and all(torch.equal(a, b) for a, b in zip(p0, p3))  # async workers, same numbers


class TargetBandit(gym.Env):
    """One-step episodes with a constant observation and reward −(a − 0.5)²: the best action is 0.5."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    TARGET = 0.5

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, np.float32), {}

    def step(self, action):
        return np.ones(1, np.float32), -float((action[0] - self.TARGET) ** 2), True, False, {}


@pytest.mark.parametrize("objective", ["pg", "is", "clip", "kl", "clip_kl"])
def test_every_objective_trains_and_beta_follows_eq_2_2_41(objective):
    """Eight updates on the bandit (about half a second) move the policy mean from about 0 at least halfway
    to 0.5 and raise the sampled return, whatever the objective; the KL objectives adapt beta by Eq. (2.2.41)."""
    with PPO(TargetBandit, seed=0, objective=objective, kl_coef=0.5, kl_target=0.001, n_envs=1, batch_size=128,
             minibatch_size=32, n_epochs=4, lr=3e-3, hidden=(8,), log_std_init=-1.0) as ppo:
        before = abs(float(ppo.predict(np.ones(1))[0]) - TargetBandit.TARGET)
        ppo.learn(8 * 128, progress=False)
        after = abs(float(ppo.predict(np.ones(1))[0]) - TargetBandit.TARGET)
    assert before > 0.45 and after < 0.5 * before, (before, after)
    returns = [row["ep_return_mean"] for row in ppo.history]
    assert np.mean(returns[-2:]) > returns[0] + 0.1, returns
    for prev, row in zip(ppo.history[:-1], ppo.history[1:]):
        if objective in ("kl", "clip_kl"):
            assert row["kl_coef"] == update_kl_coef(prev["kl_coef"], prev["kl"], 0.001)
        else:
            assert row["kl_coef"] == 0.5


def test_checkpoint_round_trip_and_resume(tmp_path):
    ckpt = tmp_path / "ppo.pt"
    ppo = PPO(pendulum, seed=3, objective="clip_kl", normalize_obs=True, **SMALL)
    ppo.learn(256, checkpoint_path=ckpt, progress=False)
    assert ckpt.exists() and not list(tmp_path.glob("*.tmp"))
    state = torch.load(ckpt, weights_only=True)  # plain tensors and containers: safe to load
    assert state["format"] == "adherent_lite.rl.PPO/1" and state["action_high"].tolist() == [2.0]
    loaded = PPO.load(ckpt, pendulum)
    for a, b in zip(ppo.policy.state_dict().values(), loaded.policy.state_dict().values()):
        assert torch.equal(a, b)
    for a, b in zip(ppo.value.state_dict().values(), loaded.value.state_dict().values()):
        assert torch.equal(a, b)
    sa, sb = ppo.optimizer.state_dict()["state"], loaded.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg_sq"], sb[k]["exp_avg_sq"]) for k in sa)
    np.testing.assert_array_equal(ppo.obs_rms.mean, loaded.obs_rms.mean)
    assert (loaded.num_timesteps, loaded.iteration, loaded.kl_coef) == (ppo.num_timesteps, ppo.iteration, ppo.kl_coef)
    assert _stable(loaded.history) == _stable(ppo.history)
    obs = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_array_equal(ppo.predict(obs), loaded.predict(obs))
    ppo.close()
    # resuming continues the counters, and is deterministic
    again = PPO.load(ckpt, pendulum)
    loaded.learn(512, progress=False)
    again.learn(512, progress=False)
    assert loaded.num_timesteps == 512 and loaded.iteration == 4 and len(loaded.history) == 4
    assert _stable(loaded.history) == _stable(again.history)
    loaded.close()
    again.close()


def test_thesis_preset_is_table_4_3():
    p = PPO.THESIS_PUSH_RECOVERY
    assert (p["clip"], p["gamma"], p["lam"], p["lr"]) == (0.3, 0.95, 1.0, 1e-4)
    assert (p["batch_size"], p["minibatch_size"], p["n_epochs"], p["n_envs"]) == (10_000, 512, 32, 32)
    assert p["hidden"] == (512, 128) and p["activation"] == "relu" and p["objective"] == "clip_kl"
    with PPO.from_preset("thesis_push_recovery", CountingEnv, n_envs=2) as ppo:
        widths = [m.out_features for m in ppo.policy.mean_net if isinstance(m, torch.nn.Linear)]
        assert widths == [512, 128, 1]
        assert [m.out_features for m in ppo.value.net if isinstance(m, torch.nn.Linear)] == [512, 128, 1]
        assert ppo.steps_per_env == 5000
    with pytest.raises(TypeError):
        PPO.THESIS_PUSH_RECOVERY["clip"] = 0.2  # presets are read-only


def test_predict_shapes_and_bounds():
    with PPO(pendulum, seed=0, **SMALL) as ppo:
        a = ppo.predict(np.zeros(3))
        assert a.shape == (1,) and a.dtype == np.float32
        batch = ppo.predict(np.ones((4, 3)) * 50.0, deterministic=False)
        assert batch.shape == (4, 1) and np.all(np.abs(batch) <= 2.0)


def test_ppo_rejects_bad_inputs(tmp_path):
    with pytest.raises(TypeError, match="unknown PPO hyperparameter"):
        PPO(pendulum, learning_rate=1e-3)
    with pytest.raises(ValueError, match="vectorization must be"):
        PPO(pendulum, vectorization="threads")
    with pytest.raises(ValueError, match="minibatch_size"):
        PPO(pendulum, batch_size=64, minibatch_size=128)
    with pytest.raises(ValueError, match="clip must be > 0"):
        PPO(pendulum, clip=0.0)
    with pytest.raises(ValueError, match="objective must be one of"):
        PPO(pendulum, objective="trpo")
    with pytest.raises(TypeError, match="hidden must be a sequence"):
        PPO(pendulum, hidden=64)
    with pytest.raises(TypeError, match="env_fn must be a callable"):
        PPO(42)
    with pytest.raises(TypeError, match="1-D Box action space"):
        PPO(lambda: gym.make("CartPole-v1"), n_envs=1)
    with PPO(pendulum, **SMALL) as ppo:
        with pytest.raises(ValueError, match="obs must have shape"):
            ppo.predict(np.zeros(4))
        with pytest.raises(ValueError, match="obs must be finite"):
            ppo.predict([np.nan, 0.0, 0.0])
        ppo.save(tmp_path / "c.pt")
    with pytest.raises(RuntimeError, match="closed"):
        ppo.learn(10)
    with pytest.raises(ValueError, match="hidden cannot be overridden"):
        PPO.load(tmp_path / "c.pt", pendulum, hidden=(8,))
    with pytest.raises(FileNotFoundError):
        PPO.load(tmp_path / "missing.pt", pendulum)
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a PPO checkpoint"):
        PPO.load(tmp_path / "other.pt", pendulum)
    with pytest.raises(ValueError, match="spaces"):
        PPO.load(tmp_path / "c.pt", CountingEnv)


def test_pendulum_experiment_writes_logs_and_checkpoint(tmp_path):
    paths = experiments.pendulum_learning_curves(tmp_path, timesteps=800, seeds=(5,), progress=False, checkpoint_seed=5)
    assert set(paths) == {("ppo", 5), ("reinforce", 5)}
    reinforce = experiments.read_log_csv(paths[("reinforce", 5)])
    assert reinforce["timesteps"][-1] == 800 and reinforce["iteration"][-1] == 1  # one step per 800 samples
    agent = PPO.load(tmp_path / "pendulum_ppo_seed5.pt", pendulum, n_envs=1)
    assert agent.num_timesteps == 4096 and agent.config["objective"] == "clip"
    agent.close()
    with pytest.raises(ValueError, match="unknown algorithm"):
        experiments.pendulum_learning_curves(tmp_path, timesteps=10, algorithms=("sac",))
    with pytest.raises(FileNotFoundError):
        experiments.read_log_csv(tmp_path / "none.csv")


def test_initialization_does_not_depend_on_the_callers_thread_count():
    prev = torch.get_num_threads()
    params = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            with PPO(pendulum, seed=0, hidden=(256, 256), **SMALL) as ppo:
                params.append(torch.cat([p.detach().flatten() for p in ppo.policy.parameters()]))
            assert torch.get_num_threads() == n  # restored after construction
    finally:
        torch.set_num_threads(prev)
    assert torch.equal(params[0], params[1])
