"""The Ray rollout backend on a local runtime (ray.init(num_cpus=2)), against the vector-env path.

Oracles: the single-machine :class:`Rollouts` on the same seeds (the batch), numpy's one-pass mean and
variance of regenerated observations (the merged normalization statistics).
"""

import csv
import sys
import time

import gymnasium
import numpy as np
import pytest
import torch

from adherent_lite.rl import PPO
from adherent_lite.rl.cluster import check_address, connect

ray = pytest.importorskip("ray", reason="the Ray backend is the optional extra adherent_lite[cluster]")

from adherent_lite.rl.ray_rollout import ray_backend  # noqa: E402

SMALL = dict(n_envs=4, batch_size=40, minibatch_size=20, n_epochs=2, hidden=(16,), seed=0)


class DriftEnv(gymnasium.Env):
    """x' = 0.9 x + coupling * [a, a, -a] + 0.5 noise; -|x|^2 reward; 7-step episodes, terminated if |x_0| > 1.5."""

    def __init__(self, coupling: float = 0.1):
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (3,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.coupling, self.offset = coupling, 0.0

    def configure(self, offset: float) -> None:
        self.offset = offset

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.x = 0, self.np_random.normal(size=3) + self.offset
        return self.x.copy(), {}

    def step(self, action):
        a = float(np.clip(action, -1, 1)[0])
        self.t += 1
        self.x = 0.9 * self.x + self.coupling * np.array([a, a, -a]) + 0.5 * self.np_random.normal(size=3)
        reward = -float(self.x @ self.x)
        info = {"reward_terms": {"state": reward, "effort": -a * a}}
        return self.x.copy(), reward, bool(abs(self.x[0]) > 1.5), self.t >= 7, info


def uncoupled():
    return DriftEnv(coupling=0.0)


@pytest.fixture(scope="module")
def runtime():
    """One local runtime for the module (workers inherit PYTHONPATH); this module's envs pickled by value."""
    ray.init(address="local", num_cpus=2, include_dashboard=False)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    ray.shutdown()


def test_two_workers_collect_the_single_machine_batch(runtime):
    """Same seeds, same batch: flags, episode counts and the noise stream exactly; floats to 1e-5.

    Not bitwise: each worker evaluates the networks on its own envs only, and float32 matrix products
    on 2 rows round differently from those on 4 (measured differences ~1e-7).
    """
    with PPO(DriftEnv, **SMALL) as vec, PPO(DriftEnv, backend=ray_backend(2, address=None), **SMALL) as dist:
        assert dist.rollouts.envs.blocks == [(0, 2), (2, 2)]
        gen_v, gen_d = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
        for it in range(2):
            bv = vec.rollouts.collect(vec.policy, vec.value, gen_v, 10)
            bd = dist.rollouts.collect(dist.policy, dist.value, gen_d, 10)
            for key in ("obs", "u", "mean", "logp", "values", "rewards", "final_values", "last_value"):
                assert bd[key].shape == bv[key].shape and bd[key].dtype == bv[key].dtype, key
                np.testing.assert_allclose(bd[key], bv[key], rtol=1e-5, atol=1e-5, err_msg=key)
            for key in ("terminated", "truncated", "episodes"):
                np.testing.assert_array_equal(bd[key], bv[key], err_msg=key)
            assert [e[:2] for e in bd["episode_log"]] == [e[:2] for e in bv["episode_log"]]
            assert torch.equal(gen_d.get_state(), gen_v.get_state())
            assert bd["log"]["workers_lost"] == 0
        np.testing.assert_array_equal(bd["obs"].shape, (10, 4, 3))
        sv, sd = vec.rollouts.episode_stats(), dist.rollouts.episode_stats()
        assert sd.keys() == sv.keys() and sd == pytest.approx(sv, rel=1e-5)
        # one PPO iteration on each path: a batch of batch_size, the same log up to the same rounding
        vec.learn(40, progress=False)
        dist.learn(40, progress=False)
        rv, rd = vec.history[-1], dist.history[-1]
        assert rd["timesteps"] == rv["timesteps"] == 40 and rd["episodes"] == rv["episodes"]
        assert (rd["workers"], rd["workers_lost"]) == (2, 0) and rd["ray_overhead_s"] >= 0
        for key in ("ep_return_mean", "value_loss", "kl", "entropy"):
            assert rd[key] == pytest.approx(rv[key], rel=1e-4, abs=1e-6), key
        for p_d, p_v in zip(dist.policy.parameters(), vec.policy.parameters()):
            torch.testing.assert_close(p_d, p_v, rtol=1e-4, atol=1e-5)


def _raw_observations(env_seed: int, n_envs: int, n_steps: int) -> np.ndarray:
    """The observations a rollout of n_steps feeds to the statistics, regenerated env by env (autoreset)."""
    out = []
    for k in range(n_envs):
        env = uncoupled()
        obs, _ = env.reset(seed=env_seed + k)
        for _ in range(n_steps):
            out.append(obs)
            obs, _, term, trunc, _ = env.step(np.zeros(1, np.float32))
            if term or trunc:
                obs, _ = env.reset()
    return np.array(out)


def test_merged_observation_statistics_are_the_one_pass_ones(runtime):
    """Uneven blocks (2 + 1 envs), two rollouts: the merged statistics equal numpy's one-pass mean and var."""
    kw = {**SMALL, "n_envs": 3, "batch_size": 30, "normalize_obs": True}
    with PPO(uncoupled, backend=ray_backend(2, address=None), **kw) as dist, PPO(uncoupled, **kw) as vec:
        for ppo in (dist, vec):
            for _ in range(2):
                ppo.rollouts.collect(ppo.policy, ppo.value, torch.Generator().manual_seed(0), 10)
        x = _raw_observations(dist.rollouts.env_seed, 3, 20)
        for rms in (dist.obs_rms, vec.obs_rms):
            assert rms.count == len(x) == 60
            np.testing.assert_allclose(rms.mean, x.mean(axis=0), rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(rms.var, x.var(axis=0), rtol=1e-12, atol=1e-14)


def test_a_killed_worker_is_replaced_and_its_rollout_dropped(runtime):
    with PPO(DriftEnv, backend=ray_backend(2, address=None), **SMALL) as ppo:
        pool = ppo.rollouts.envs
        assert pool.call("configure", offset=3.0) == (None,) * 4
        ray.kill(pool.workers[0])
        ppo.learn(40, progress=False)  # 20 steps from worker 1 only, then a full batch: 60
        lost = [row["workers_lost"] for row in ppo.history]
        assert lost == [1, 0] and [row["timesteps"] for row in ppo.history] == [20, 60]
        assert pool.generations == [1, 0]
        assert pool.call("offset") == (3.0,) * 4  # the configure call was replayed on the replacement


def test_push_recovery_runs_and_resumes_across_backends(runtime, tmp_path):
    """Ray -> vector envs -> Ray on one run folder: one CSV, one checkpoint, 10 steps per iteration."""
    from adherent_lite.envs.training import train_push_recovery
    from adherent_lite.rl.checkpoint import read_state

    common = dict(env_kwargs={"episode_length": 0.2}, seed=0, batch_size=10, minibatch_size=10, n_epochs=1,
                  hidden=(8,), progress=False)
    for steps, resume, address in ((10, False, "local"), (20, True, None), (30, True, "local")):
        train_push_recovery(tmp_path, steps, n_envs=2, resume=resume, ray_address=address,
                            n_workers=2 if address else None, **common).close()
        assert ray.is_initialized()  # the test's runtime was reused, not shut down
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert [int(r["timesteps"]) for r in rows] == [10, 20, 30]
    assert [r["workers_lost"] for r in rows] == ["0", "", "0"]
    assert read_state(tmp_path / "checkpoint.pt")["num_timesteps"] == 30


def test_bad_addresses_fail_fast_with_a_clear_message():
    for bad in ("ray:/host:10001", "host", "ray://host:0", "", None):
        with pytest.raises(ValueError, match="Ray address must be"):
            check_address(bad)
    for address in ("ray://127.0.0.1:1", "127.0.0.1:1", "ray://10.255.255.1:10001"):
        t0 = time.perf_counter()
        with pytest.raises(ConnectionError, match="no Ray cluster answers"):
            connect(address, timeout=1.0)
        assert time.perf_counter() - t0 < 5.0, address


def test_cli_without_ray_names_the_extra(tmp_path, monkeypatch, capsys):
    from adherent_lite.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    assert main(["train-push", "--out", str(tmp_path), "--ray", "local", "--workers", "2"]) == 2
    assert "adherent_lite[cluster]" in capsys.readouterr().err
    assert main(["train-push", "--out", str(tmp_path), "--workers", "2"]) == 2
    assert "--workers needs --ray" in capsys.readouterr().err
