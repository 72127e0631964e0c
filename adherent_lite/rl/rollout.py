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
  :func:`~adherent_lite.rl.policies.to_env_action`).
* Reward components: if the environment's ``info`` holds ``info["reward_terms"]`` (the key is
  :data:`REWARD_TERMS_KEY`), a dict of per-step scalar reward terms, their per-episode sums are
  logged as ``reward_terms/<name>`` (mean over the last ``stats_window`` episodes), as in the
  component-wise curves of Fig. 4.3.
* Observations can be normalized by running mean and std (``normalize_obs``); the statistics are
  updated during rollouts and frozen when acting outside them.

The rollout runs under ``torch.no_grad``, each network evaluated once per vector step on all envs.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np
import torch

from adherent_lite.checks import as_count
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


class Rollouts:
    """The vector environments of a PPO run, its observation statistics and its episode bookkeeping.

    ``config`` is a checked PPO configuration (:func:`~adherent_lite.rl.config.check_config`);
    ``env_seed`` seeds the first reset (and every reset after :attr:`env_seed` is changed and the
    environments restarted, as when resuming). Raises TypeError unless both spaces are 1-D Boxes.
    """

    def __init__(self, env_fn: Callable, config: dict, env_seed: int):
        import gymnasium

        self.envs = make_vector_env(env_fn, config["n_envs"], config["vectorization"], config["async_context"])
        obs_space, act_space = self.envs.single_observation_space, self.envs.single_action_space
        for name, space in (("observation", obs_space), ("action", act_space)):
            if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
                self.envs.close()
                raise TypeError(f"PPO needs a 1-D Box {name} space; got {space}")
        self.n_envs = config["n_envs"]
        self.obs_dim, self.act_dim = int(obs_space.shape[0]), int(act_space.shape[0])
        self.action_low = act_space.low.astype(np.float64)
        self.action_high = act_space.high.astype(np.float64)
        self.action_dtype = act_space.dtype
        self.action_mode = config["action_mode"]
        self.obs_rms = RunningMeanStd(self.obs_dim, clip=config["obs_clip"]) if config["normalize_obs"] else None
        self.env_seed = env_seed
        self.episodes: deque[dict] = deque(maxlen=config["stats_window"])
        """The last ``stats_window`` finished episodes: return, length and reward-term sums."""
        self._obs = None  # current observations of the vector env (None: reset needed)

    @property
    def closed(self) -> bool:
        return self.envs is None

    def close(self) -> None:
        """Close the vector environment (worker processes in async mode)."""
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

    def _obs_tensor(self, obs: np.ndarray, update: bool) -> tuple[np.ndarray, torch.Tensor]:
        if self.obs_rms is not None and update:
            self.obs_rms.update(obs)
        o = self.normalize(obs).astype(np.float32)
        return o, torch.from_numpy(o)

    def collect(self, policy, value, noise: torch.Generator, n_steps: int) -> dict:
        """``n_steps`` steps of every env with ``policy`` (noise drawn from ``noise``), no autograd.

        Returns arrays of shape (n_steps, n_envs[, dim]): normalized ``obs``, Gaussian samples ``u``,
        policy ``mean``, ``logp`` of the samples, ``values``, ``rewards``, ``terminated``,
        ``truncated``, ``final_values`` (V of the final observation of truncated episodes, else 0),
        plus ``last_value`` (V of the observation after the last step) and ``episodes`` (how many
        finished).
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
        finished = 0
        log_std = policy.log_std.detach()
        std = log_std.exp()
        with torch.no_grad():
            for t in range(T):
                o, ot = self._obs_tensor(np.asarray(self._obs, dtype=np.float64), update=True)
                mean = policy(ot)
                u = mean + std * torch.randn(mean.shape, generator=noise)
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
                    _, ft = self._obs_tensor(final, update=False)
                    buf["final_values"][t, idx] = value(ft).numpy()
                self._track_episodes(r, term | trunc, info)
                finished += int((term | trunc).sum())
            _, ot = self._obs_tensor(np.asarray(self._obs, dtype=np.float64), update=False)
            last_value = value(ot).numpy()
            # log pi_old of all actions in one batched call (log_std is constant during a rollout)
            buf["logp"][:] = gaussian_log_prob(torch.from_numpy(buf["u"]), torch.from_numpy(buf["mean"]), log_std).numpy()
        buf["last_value"] = last_value
        buf["episodes"] = finished
        return buf

    def _track_episodes(self, r: np.ndarray, done: np.ndarray, info: dict) -> None:
        self._ep_ret += r
        self._ep_len += 1
        for name, vals in _reward_terms(info, done, r.shape[0]).items():
            self._ep_terms.setdefault(name, np.zeros(r.shape[0]))
            self._ep_terms[name] += vals
        for i in np.flatnonzero(done):
            self.episodes.append({"return": float(self._ep_ret[i]), "length": int(self._ep_len[i]),
                                  **{name: float(v[i]) for name, v in self._ep_terms.items()}})
            self._ep_ret[i] = 0.0
            self._ep_len[i] = 0
            for v in self._ep_terms.values():
                v[i] = 0.0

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
