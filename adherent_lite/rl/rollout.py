"""Experience for PPO: vector environments, one rollout batch, episode statistics (thesis §2.2.3, §4.2.2).

Taught in ``book/05_policy_gradients_ppo.ipynb``. :class:`Rollouts` is everything of a PPO run that
faces the environments; the update that consumes its batches is in :mod:`adherent_lite.rl.ppo`.

* The vector env is built from ``env_fn`` with ``vectorization="sync"`` (one process) or
  ``"async"`` (one subprocess per environment, for expensive simulators such as PyBullet).
* It is created with ``autoreset_mode=SAME_STEP``: when an episode ends, ``step`` already returns the
  first observation of the next one and hands the final observation in ``info["final_obs"]``;
  the rollout evaluates V on it to bootstrap truncated episodes (``final_values`` of
  :func:`~adherent_lite.rl.returns.gae`), and terminated episodes are not bootstrapped.
* Actions are Gaussian samples mapped into the Box by ``action_mode`` ("clip" or "squash", see
  :func:`~adherent_lite.rl.policies.to_env_action`). The standard-normal noise of the samples is
  white by default; ``noise_beta > 0`` draws it colored instead (spectrum ~ ``f ** -noise_beta``,
  one sequence per env and action dimension over each rollout of at least 2 steps, see
  :mod:`~adherent_lite.rl.exploration`), same marginal N(0, 1), so the log-probabilities are unchanged.
* Reward components: if the environment's ``info`` holds ``info["reward_terms"]`` (the key is
  :data:`REWARD_TERMS_KEY`), a dict of per-step scalar reward terms, their per-episode sums are
  logged as ``reward_terms/<name>`` (mean over the last ``stats_window`` episodes), as in the
  component-wise curves of Fig. 4.3.
* Observations can be normalized by running mean and std (``normalize_obs``); the statistics are
  updated during rollouts and frozen when acting outside them. Each batch also carries the
  statistics of its own raw observations (``obs_stats``), what a distributed backend merges.
* A :class:`Rollouts` may be one *shard* of a larger population of environments (``shard=(first,
  total)``): its envs are numbers ``first, first + 1, ...`` of ``total``, and at every step the
  exploration noise is drawn for all ``total`` envs and the shard takes its own rows, so shards that
  start from the same generator state draw exactly the noise one :class:`Rollouts` of all ``total``
  envs would (how :mod:`adherent_lite.rl.ray_rollout` matches the single-machine path).

:class:`RolloutsBase` is what every backend shares (spaces, action mapping, observation statistics,
the window of finished episodes); :class:`Rollouts` adds the gymnasium vector env, and
:class:`~adherent_lite.rl.ray_rollout.RayRollouts` Ray actors.

The rollout runs under ``torch.no_grad``, each network evaluated once per vector step on all envs.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np
import torch

from adherent_lite.checks import as_count
from adherent_lite.rl.exploration import colored_noise
from adherent_lite.rl.policies import RunningMeanStd, gaussian_log_prob, to_env_action

REWARD_TERMS_KEY = "reward_terms"
"""``info`` key under which an environment may report a dict of per-step reward components."""


def make_vector_env(env_fn: Callable, n_envs: int, vectorization: str = "sync", async_context=None):
    """``n_envs`` copies of ``env_fn()`` in a gymnasium vector env with same-step autoreset."""
    from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

    fns = [env_fn] * n_envs
    if vectorization == "sync":
        return SyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
    return AsyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP, context=async_context)


class RolloutsBase:
    """What every rollout backend of :class:`~adherent_lite.rl.ppo.PPO` shares: spaces, statistics, episodes.

    ``obs_space``, ``act_space``: the spaces of one environment (TypeError unless both are 1-D Boxes);
    ``config``: a checked PPO configuration (:func:`~adherent_lite.rl.config.check_config`);
    ``env_seed`` seeds the first reset (and every reset after :attr:`env_seed` is changed and the
    environments restarted, as when resuming). A backend sets :attr:`envs` (``None`` once closed;
    ``envs.call(name, *args, **kwargs)`` calls a method on every environment) and implements
    ``collect(policy, value, noise, n_steps)`` with the batch layout of :meth:`Rollouts.collect`.
    """

    def __init__(self, obs_space, act_space, config: dict, env_seed: int):
        import gymnasium

        for name, space in (("observation", obs_space), ("action", act_space)):
            if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
                raise TypeError(f"PPO needs a 1-D Box {name} space; got {space}")
        self.n_envs = config["n_envs"]
        self.obs_dim, self.act_dim = int(obs_space.shape[0]), int(act_space.shape[0])
        self.action_low = act_space.low.astype(np.float64)
        self.action_high = act_space.high.astype(np.float64)
        self.action_dtype = act_space.dtype
        self.action_mode = config["action_mode"]
        self.noise_beta = config["noise_beta"]
        self.obs_rms = RunningMeanStd(self.obs_dim, clip=config["obs_clip"]) if config["normalize_obs"] else None
        self.env_seed = env_seed
        self.episodes: deque[dict] = deque(maxlen=config["stats_window"])
        """The last ``stats_window`` finished episodes: return, length and reward-term sums."""
        self.envs = None

    @property
    def closed(self) -> bool:
        return self.envs is None

    def close(self) -> None:
        """Close the environments (worker processes or actors)."""
        if self.envs is not None:
            self.envs.close()
            self.envs = None

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Observations normalized by the running statistics (unchanged without ``normalize_obs``)."""
        return obs if self.obs_rms is None else self.obs_rms.normalize(obs)

    def env_action(self, u: np.ndarray) -> np.ndarray:
        """Gaussian samples ``u`` mapped into the action Box (``action_mode``), in the space's dtype."""
        return to_env_action(u.astype(np.float64), self.action_low, self.action_high,
                             self.action_mode).astype(self.action_dtype)

    def episode_stats(self) -> dict:
        """Mean return, length and reward terms over :attr:`episodes` (NaN before the first one ends)."""
        if not self.episodes:
            return {"ep_return_mean": float("nan"), "ep_length_mean": float("nan")}
        out = {"ep_return_mean": float(np.mean([e["return"] for e in self.episodes])),
               "ep_length_mean": float(np.mean([e["length"] for e in self.episodes]))}
        names = sorted({k for e in self.episodes for k in e} - {"return", "length"})
        for name in names:
            out[f"{REWARD_TERMS_KEY}/{name}"] = float(np.mean([e.get(name, 0.0) for e in self.episodes]))
        return out


class Rollouts(RolloutsBase):
    """The gymnasium vector env of a PPO run (``n_envs``, ``vectorization`` of ``config``), see the module notes.

    ``shard=(first, total)``: these envs are numbers ``first ...`` of ``total`` for the exploration
    noise (default ``(0, n_envs)``); the caller seeds them through ``env_seed`` (env ``k`` is reset
    with ``env_seed + k``, as gymnasium's vector envs do).
    """

    def __init__(self, env_fn: Callable, config: dict, env_seed: int, shard: tuple[int, int] | None = None):
        envs = make_vector_env(env_fn, config["n_envs"], config["vectorization"], config["async_context"])
        try:
            super().__init__(envs.single_observation_space, envs.single_action_space, config, env_seed)
        except TypeError:
            envs.close()
            raise
        first, total = (0, self.n_envs) if shard is None else shard
        if not 0 <= first <= total - self.n_envs:
            envs.close()
            raise ValueError(f"shard must be (first, total) with 0 <= first <= total - n_envs ({self.n_envs}); got {shard}")
        self.shard = (int(first), int(total))
        self.envs = envs
        self._obs = None  # current observations of the vector env (None: reset needed)

    def _obs_tensor(self, obs: np.ndarray, update: RunningMeanStd | None) -> tuple[np.ndarray, torch.Tensor]:
        if self.obs_rms is not None and update is not None:
            self.obs_rms.update(obs)
            update.update(obs)
        o = self.normalize(obs).astype(np.float32)
        return o, torch.from_numpy(o)

    def collect(self, policy, value, noise: torch.Generator, n_steps: int) -> dict:
        """``n_steps`` steps of every env with ``policy`` (noise drawn from ``noise``), no autograd.

        Returns arrays of shape (n_steps, n_envs[, dim]): normalized ``obs``, Gaussian samples ``u``,
        policy ``mean``, ``logp`` of the samples, ``values``, ``rewards``, ``terminated``,
        ``truncated``, ``final_values`` (V of the final observation of truncated episodes, else 0),
        plus ``last_value`` (V of the observation after the last step), ``episodes`` (how many
        finished), ``episode_log`` (``(t, k, episode)`` for each episode that env ``k`` of this
        shard finished at step ``t``, in the order they entered :attr:`episodes`) and ``obs_stats``
        (a :class:`RunningMeanStd` of the raw observations this rollout added to the running
        statistics; ``None`` without ``normalize_obs``).
        """
        T, n = n_steps, self.n_envs
        buf = {
            "obs": np.empty((T, n, self.obs_dim), np.float32),
            "u": np.empty((T, n, self.act_dim), np.float32),
            "mean": np.empty((T, n, self.act_dim), np.float32),
            "logp": np.empty((T, n), np.float32),
            "values": np.empty((T, n), np.float32),
            "rewards": np.empty((T, n), np.float64),
            "terminated": np.empty((T, n), bool),
            "truncated": np.empty((T, n), bool),
            "final_values": np.zeros((T, n), np.float32),
        }
        if self._obs is None:
            self._obs, _ = self.envs.reset(seed=self.env_seed)
            self._ep_ret = np.zeros(n)
            self._ep_len = np.zeros(n, int)
            self._ep_terms: dict[str, np.ndarray] = {}
        episode_log = []
        obs_stats = None if self.obs_rms is None else RunningMeanStd(self.obs_dim, clip=self.obs_rms.clip)
        first, total = self.shard
        log_std = policy.log_std.detach()
        std = log_std.exp()
        colored = None
        if self.noise_beta > 0 and T > 1:  # one sequence per env and action over the rollout (1 step: white)
            colored = colored_noise(self.noise_beta, total * self.act_dim, T, noise).reshape(total, self.act_dim, T)
            colored = colored[first:first + n].permute(2, 0, 1)
        with torch.no_grad():
            for t in range(T):
                o, ot = self._obs_tensor(np.asarray(self._obs, dtype=np.float64), update=obs_stats)
                mean = policy(ot)
                eps = torch.randn((total, self.act_dim), generator=noise)[first:first + n] if colored is None else colored[t]
                u = mean + std * eps
                buf["obs"][t] = o
                buf["u"][t] = u.numpy()
                buf["mean"][t] = mean.numpy()
                buf["values"][t] = value(ot).numpy()
                action = self.env_action(u.numpy())
                self._obs, r, term, trunc, info = self.envs.step(action)
                r = np.asarray(r, np.float64)
                term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
                buf["rewards"][t], buf["terminated"][t], buf["truncated"][t] = r, term, trunc
                boot = trunc & ~term
                if boot.any():
                    idx = np.flatnonzero(boot)
                    final = np.stack([np.asarray(info["final_obs"][i], np.float64) for i in idx])
                    _, ft = self._obs_tensor(final, update=None)
                    buf["final_values"][t, idx] = value(ft).numpy()
                episode_log += [(t, k, ep) for k, ep in self._track_episodes(r, term | trunc, info)]
            _, ot = self._obs_tensor(np.asarray(self._obs, dtype=np.float64), update=None)
            last_value = value(ot).numpy()
            # log pi_old of all actions in one batched call (log_std is constant during a rollout)
            buf["logp"][:] = gaussian_log_prob(torch.from_numpy(buf["u"]), torch.from_numpy(buf["mean"]), log_std).numpy()
        buf["last_value"] = last_value
        buf["episodes"] = len(episode_log)
        buf["episode_log"] = episode_log
        buf["obs_stats"] = obs_stats
        return buf

    def _track_episodes(self, r: np.ndarray, done: np.ndarray, info: dict) -> list[tuple[int, dict]]:
        """Accumulate one step; returns ``(k, episode)`` for each env ``k`` whose episode ended."""
        self._ep_ret += r
        self._ep_len += 1
        for name, vals in _reward_terms(info, done, r.shape[0]).items():
            self._ep_terms.setdefault(name, np.zeros(r.shape[0]))
            self._ep_terms[name] += vals
        ended = []
        for i in np.flatnonzero(done):
            ended.append((int(i), {"return": float(self._ep_ret[i]), "length": int(self._ep_len[i]),
                                   **{name: float(v[i]) for name, v in self._ep_terms.items()}}))
            self.episodes.append(ended[-1][1])
            self._ep_ret[i] = 0.0
            self._ep_len[i] = 0
            for v in self._ep_terms.values():
                v[i] = 0.0
        return ended

def evaluate_policy(env_fn: Callable, act: Callable, n_episodes: int = 10, seed: int = 12345) -> dict:
    """Run ``n_episodes`` episodes of ``act(obs) -> action`` on a fresh ``env_fn()`` (seeded ``seed``, ``seed+1``, ...).

    Returns ``{"mean": ..., "std": ..., "returns": array, "lengths": array}`` of undiscounted returns.
    """
    n_episodes = as_count(n_episodes, "n_episodes")
    env = env_fn()
    returns, lengths = [], []
    try:
        for k in range(n_episodes):
            obs, _ = env.reset(seed=int(seed) + k)
            total, n, done = 0.0, 0, False
            while not done:
                obs, r, term, trunc, _ = env.step(act(obs))
                total += float(r)
                n += 1
                done = term or trunc
            returns.append(total)
            lengths.append(n)
    finally:
        env.close()
    returns = np.array(returns)
    return {"mean": float(returns.mean()), "std": float(returns.std()), "returns": returns,
            "lengths": np.array(lengths)}


def _reward_terms(info: dict, done: np.ndarray, n: int) -> dict[str, np.ndarray]:
    """Per-env values of ``info["reward_terms"]`` at this step, from the step info or (episode end) final_info."""
    out: dict[str, np.ndarray] = {}
    sources = [(info.get(REWARD_TERMS_KEY), ~done)]
    if "final_info" in info:
        sources.append((info["final_info"].get(REWARD_TERMS_KEY), done))
    for terms, rows in sources:
        if not isinstance(terms, dict):
            continue
        for name, vals in terms.items():
            if name.startswith("_"):
                continue
            mask = np.asarray(terms.get("_" + name, np.ones(n, bool)), bool) & rows
            acc = out.setdefault(name, np.zeros(n))
            acc[mask] += np.asarray(vals, np.float64)[mask]
    return out
