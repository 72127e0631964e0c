"""Proximal Policy Optimization on ``gymnasium.vector`` environments (thesis §2.2.3 and §4.2.2).

:class:`PPO` is an actor-critic trainer: a :class:`~adherent_lite.rl.policies.GaussianPolicy` and a
separate :class:`~adherent_lite.rl.policies.ValueNet` (no shared layers, §4.2.2), advantages from
:func:`~adherent_lite.rl.returns.gae`, and one of the objectives of :mod:`adherent_lite.rl.losses`:

==============  ===============================================================  ===============
``objective``   maximized per minibatch                                           thesis
==============  ===============================================================  ===============
``"pg"``        ``L^PG`` (REINFORCE with a learned baseline when lam = 1)          Eq. (2.2.35)
``"is"``        ``L^IS``, importance-sampled surrogate                            Eq. (2.2.36)
``"clip"``      ``L^CLIP`` (default; what SB3's PPO does)                          Eq. (2.2.38)
``"kl"``        ``L^KLPEN`` with the adaptive beta of Eq. (2.2.41)                 Eq. (2.2.39)
``"clip_kl"``   ``L^CLIP+KLPEN``, the push-recovery variant (RLlib's PPO)          Eq. (2.2.42)
==============  ===============================================================  ===============

plus ``vf_coef *`` the value loss and ``- ent_coef *`` the policy entropy.

One **iteration** collects ``batch_size`` transitions (``ceil(batch_size / n_envs)`` steps of every
environment), computes GAE, then runs ``n_epochs`` passes of minibatch Adam steps over the batch
(``minibatch_size`` samples each, the last one possibly smaller). With a KL objective, beta is
updated once per iteration by Eq. (2.2.41) from the exact mean Gaussian KL between the policy
before and after the update (Eq. 2.2.40).

Environment handling:

* the vector env is built from ``env_fn`` with ``vectorization="sync"`` (one process) or
  ``"async"`` (one subprocess per environment, for expensive simulators such as PyBullet);
* it is created with ``autoreset_mode=SAME_STEP``: when an episode ends, ``step`` already returns the
  first observation of the next one and hands the final observation in ``info["final_obs"]``;
  the rollout evaluates V on it to bootstrap truncated episodes (``final_values`` of :func:`gae`),
  and terminated episodes are not bootstrapped;
* actions are Gaussian samples mapped into the Box by ``action_mode`` ("clip" or "squash", see
  :func:`~adherent_lite.rl.policies.to_env_action`);
* reward components: if the environment's ``info`` holds ``info["reward_terms"]`` (the key is
  :data:`REWARD_TERMS_KEY`), a dict of per-step scalar reward terms, their per-episode sums are
  logged as ``reward_terms/<name>`` (mean over the last ``stats_window`` episodes), as in the
  component-wise curves of Fig. 4.3;
* observations can be normalized by running mean and std (``normalize_obs``); the statistics are
  updated during rollouts, frozen in :meth:`predict`, and saved with checkpoints.

Optimization details: one Adam optimizer over both networks (eps 1e-5); advantages normalized per
minibatch (``normalize_advantage``); gradient norms clipped to ``max_grad_norm`` *separately* for
the policy and the value network (they share no parameter, so one's large value-loss gradient does
not shrink the other's step; SB3 clips the two together); optional linear learning-rate decay.
Performance: the rollout runs under ``torch.no_grad``, each network evaluated once per vector step on all envs;
``torch_threads`` (default 1, the fastest for small networks on a shared 2-core machine) is applied
while building the networks and during :meth:`learn`, and the caller's setting is restored after.
Raise it on a dedicated multi-core machine for the 512-128 networks of Table 4.3. A run stops at
the first whole batch past ``total_timesteps``.

Logged per iteration (:attr:`PPO.history`, and a CSV file when ``learn(log_csv=...)``):
``iteration, timesteps, time_s, fps, episodes, ep_return_mean, ep_length_mean`` (over the last
``stats_window`` finished episodes), ``policy_objective, value_loss, entropy, approx_kl``
(minibatch means), ``kl`` (exact, after the update), ``kl_coef`` (beta used), ``clip_fraction,
explained_variance, lr, action_std`` and the reward terms.

Checkpoints (:meth:`save`, :meth:`load`) hold the networks, the optimizer, the observation
statistics, beta, counters, the log and the random states; files are written atomically (temporary
file then ``os.replace``). ``learn(total_timesteps)`` trains until :attr:`num_timesteps` reaches
``total_timesteps``, so calling it on a loaded checkpoint resumes the run (the environments restart
from fresh episodes, so a resumed run is statistically, not bitwise, the same as an uninterrupted one).
Same ``seed`` and settings give the same run, bit for bit (CPU, same thread count).

Peer equivalents: ``stable_baselines3.PPO`` (``objective="clip"``; SB3's ``n_steps`` is our
``batch_size / n_envs`` and its ``batch_size`` our ``minibatch_size``) and RLlib's ``PPO``
(``objective="clip_kl"``, the trainer used in §4.3).
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from collections import deque
from contextlib import contextmanager
from pathlib import Path
from types import MappingProxyType
from typing import Callable

import numpy as np
import torch

from adherent_lite.rl import losses
from adherent_lite.checks import as_count, as_real
from adherent_lite.rl.policies import (
    ACTION_MODES, ACTIVATIONS, GaussianPolicy, RunningMeanStd, ValueNet, check_sizes, gaussian_log_prob, to_env_action,
)
from adherent_lite.rl.returns import gae

OBJECTIVES = ("pg", "is", "clip", "kl", "clip_kl")
"""Policy objectives accepted by :class:`PPO` (see the module table)."""
REWARD_TERMS_KEY = "reward_terms"
"""``info`` key under which an environment may report a dict of per-step reward components."""
LR_SCHEDULES = ("constant", "linear")

DEFAULTS = MappingProxyType(dict(
    n_envs=4, vectorization="sync", async_context=None,
    batch_size=2048, minibatch_size=64, n_epochs=10, lr=3e-4, lr_schedule="constant",
    gamma=0.99, lam=0.95, objective="clip", clip=0.2, kl_coef=0.2, kl_target=0.01,
    vf_coef=0.5, ent_coef=0.0, max_grad_norm=0.5, normalize_advantage=True,
    normalize_obs=False, obs_clip=10.0,
    hidden=(64, 64), value_hidden=None, activation="tanh", log_std_init=0.0, learn_std=True,
    action_mode="clip", stats_window=100, torch_threads=1,
))
"""Default hyperparameters of :class:`PPO` (SB3-like; ``value_hidden=None`` means ``hidden``)."""

PRESETS = MappingProxyType({
    # Thesis Table 4.3 and §4.2.2. The thesis trained with RLlib; beta_0 = 0.2 and d* = 0.01 are
    # RLlib's defaults (the thesis does not print them), as are vf_coef 1 and no gradient clipping;
    # RLlib's clipping of the value loss at 10 (vf_clip_param) has no counterpart here.
    "thesis_push_recovery": MappingProxyType(dict(
        n_envs=32, batch_size=10_000, minibatch_size=512, n_epochs=32, lr=1e-4,
        gamma=0.95, lam=1.0, objective="clip_kl", clip=0.3, kl_coef=0.2, kl_target=0.01,
        hidden=(512, 128), activation="relu", vf_coef=1.0, max_grad_norm=None,
    )),
    # A configuration for gymnasium Pendulum-v1 found in this project's runs (see the chapter).
    "pendulum": MappingProxyType(dict(
        n_envs=4, batch_size=4096, minibatch_size=256, n_epochs=10, lr=1e-3, lr_schedule="linear",
        gamma=0.9, lam=0.95, objective="clip", clip=0.2, normalize_obs=True,
    )),
})
"""Named hyperparameter sets for ``PPO.from_preset(name, env_fn, **overrides)``."""


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _check_config(cfg: dict) -> dict:
    """Validate every hyperparameter; returns a normalized copy."""
    unknown = set(cfg) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown PPO hyperparameter(s) {sorted(unknown)}; valid names: {sorted(DEFAULTS)}")
    c = dict(DEFAULTS)
    c.update(cfg)
    for k in ("n_envs", "batch_size", "minibatch_size", "n_epochs", "stats_window"):
        c[k] = as_count(c[k], k)
    if c["torch_threads"] is not None:
        c["torch_threads"] = as_count(c["torch_threads"], "torch_threads")
    if c["vectorization"] not in ("sync", "async"):
        raise ValueError(f"vectorization must be 'sync' or 'async'; got {c['vectorization']!r}")
    if c["objective"] not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}; got {c['objective']!r}")
    if c["lr_schedule"] not in LR_SCHEDULES:
        raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}; got {c['lr_schedule']!r}")
    if c["action_mode"] not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}; got {c['action_mode']!r}")
    if c["activation"] not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}; got {c['activation']!r}")
    c["lr"] = as_real(c["lr"], "lr", 0.0, low_open=True)
    c["gamma"] = as_real(c["gamma"], "gamma", 0.0, 1.0)
    c["lam"] = as_real(c["lam"], "lam", 0.0, 1.0)
    c["clip"] = as_real(c["clip"], "clip", 0.0, 1.0, low_open=True, high_open=True)
    c["kl_coef"] = as_real(c["kl_coef"], "kl_coef", 0.0)
    c["kl_target"] = as_real(c["kl_target"], "kl_target", 0.0, low_open=True)
    c["vf_coef"] = as_real(c["vf_coef"], "vf_coef", 0.0)
    c["ent_coef"] = as_real(c["ent_coef"], "ent_coef")
    if c["max_grad_norm"] is not None:
        c["max_grad_norm"] = as_real(c["max_grad_norm"], "max_grad_norm", 0.0, low_open=True)
    c["obs_clip"] = as_real(c["obs_clip"], "obs_clip", 0.0, low_open=True)
    c["log_std_init"] = as_real(c["log_std_init"], "log_std_init", -20.0, 5.0)
    c["hidden"] = check_sizes(c["hidden"], "hidden")
    c["value_hidden"] = c["hidden"] if c["value_hidden"] is None else check_sizes(c["value_hidden"], "value_hidden")
    for k in ("normalize_advantage", "normalize_obs", "learn_std"):
        if not isinstance(c[k], bool):
            raise TypeError(f"{k} must be True or False; got {c[k]!r}")
    if c["minibatch_size"] > c["batch_size"]:
        raise ValueError(f"minibatch_size ({c['minibatch_size']}) must not exceed batch_size ({c['batch_size']})")
    if c["batch_size"] < c["n_envs"]:
        raise ValueError(f"batch_size ({c['batch_size']}) must be at least n_envs ({c['n_envs']})")
    return c


class PPO:
    """PPO trainer (thesis Eqs. 2.2.38-2.2.42, Table 4.3); see the module docstring for every option.

    ``env_fn``: a zero-argument callable returning a ``gymnasium.Env`` with 1-D Box observation and
    action spaces (a registered id string is also accepted). All other arguments are keywords with
    the defaults of :data:`DEFAULTS`; ``seed`` seeds the networks, the action noise, the minibatch
    order and the environments (``None``: fresh entropy).

    >>> import gymnasium
    >>> ppo = PPO(lambda: gymnasium.make("Pendulum-v1"), n_envs=2, batch_size=64, minibatch_size=32, seed=0)
    >>> _ = ppo.learn(total_timesteps=128, progress=False)
    >>> ppo.num_timesteps, ppo.predict([1.0, 0.0, 0.0]).shape
    (128, (1,))
    >>> ppo.close()
    """

    DEFAULTS = DEFAULTS
    PRESETS = PRESETS
    THESIS_PUSH_RECOVERY = PRESETS["thesis_push_recovery"]

    def __init__(self, env_fn: Callable | str, seed: int | None = 0, **hyperparameters):
        import gymnasium

        if isinstance(env_fn, str):
            env_id = env_fn
            env_fn = lambda: gymnasium.make(env_id)  # noqa: E731
        if not callable(env_fn):
            raise TypeError(f"env_fn must be a callable returning a gymnasium.Env (or an env id); got {type(env_fn).__name__}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise TypeError(f"seed must be an int or None; got {type(seed).__name__}")
        self.config = _check_config(hyperparameters)
        self.seed = None if seed is None else int(seed)
        self.env_fn = env_fn
        c = self.config

        seq = np.random.SeedSequence(self.seed)
        s_pi, s_vf, s_noise, s_np, s_env = (int(s.generate_state(1)[0]) for s in seq.spawn(5))
        self._rng = np.random.default_rng(s_np)
        self._noise = torch.Generator().manual_seed(s_noise)
        self._env_seed = s_env % (2**31 - c["n_envs"])

        self.envs = self._make_envs()
        obs_space, act_space = self.envs.single_observation_space, self.envs.single_action_space
        for name, space in (("observation", obs_space), ("action", act_space)):
            if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
                self.envs.close()
                raise TypeError(f"PPO needs a 1-D Box {name} space; got {space}")
        self.obs_dim, self.act_dim = int(obs_space.shape[0]), int(act_space.shape[0])
        self.action_low = act_space.low.astype(np.float64)
        self.action_high = act_space.high.astype(np.float64)
        self._action_dtype = act_space.dtype

        with _torch_threads(c["torch_threads"]):  # the QR of the orthogonal init depends on the thread count
            self.policy = GaussianPolicy(self.obs_dim, self.act_dim, c["hidden"], c["activation"],
                                         c["log_std_init"], c["learn_std"], seed=s_pi)
            self.value = ValueNet(self.obs_dim, c["value_hidden"], c["activation"], seed=s_vf)
        params = [*self.policy.parameters(), *self.value.parameters()]
        try:  # the fused CPU kernel (torch >= 2.4) is ~20% faster for these small networks
            self.optimizer = torch.optim.Adam(params, lr=c["lr"], eps=1e-5, fused=True)
        except (RuntimeError, TypeError):
            self.optimizer = torch.optim.Adam(params, lr=c["lr"], eps=1e-5)
        self.obs_rms = RunningMeanStd(self.obs_dim, clip=c["obs_clip"]) if c["normalize_obs"] else None
        self.kl_coef = c["kl_coef"]
        self.num_timesteps = 0
        self.iteration = 0
        self.history: list[dict] = []
        self._obs = None  # current observations of the vector env (None: reset needed)
        self._ep_window = deque(maxlen=c["stats_window"])

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_preset(cls, name: str, env_fn, seed: int | None = 0, **overrides) -> "PPO":
        """A PPO with the hyperparameters of ``PRESETS[name]`` updated by ``overrides``."""
        if name not in PRESETS:
            raise ValueError(f"unknown preset {name!r}; available: {sorted(PRESETS)}")
        return cls(env_fn, seed=seed, **{**PRESETS[name], **overrides})

    def _make_envs(self):
        from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

        fns = [self.env_fn] * self.config["n_envs"]
        if self.config["vectorization"] == "sync":
            return SyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
        return AsyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP, context=self.config["async_context"])

    def close(self) -> None:
        """Close the vector environment (worker processes in async mode)."""
        if self.envs is not None:
            self.envs.close()
            self.envs = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ acting
    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        return obs if self.obs_rms is None else self.obs_rms.normalize(obs)

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        """Action(s) for observation(s) ``obs`` of shape (obs_dim,) or (N, obs_dim), in the env's action space.

        ``deterministic=True`` returns the Gaussian mean (mapped by ``action_mode``); otherwise a
        sample (from a generator separate from training's, so predicting does not change a run).
        """
        x = np.asarray(obs, dtype=np.float64)
        single = x.ndim == 1
        if x.ndim not in (1, 2) or x.shape[-1] != self.obs_dim:
            raise ValueError(f"obs must have shape ({self.obs_dim},) or (N, {self.obs_dim}); got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("obs must be finite")
        xt = torch.as_tensor(self._normalize(np.atleast_2d(x)), dtype=torch.float32)
        with torch.no_grad():
            mean = self.policy(xt)
            if deterministic:
                u = mean
            else:
                if not hasattr(self, "_predict_gen"):
                    self._predict_gen = torch.Generator().manual_seed(0 if self.seed is None else self.seed + 1)
                u = mean + self.policy.log_std.exp() * torch.randn(mean.shape, generator=self._predict_gen)
        a = to_env_action(u.numpy().astype(np.float64), self.action_low, self.action_high,
                          self.config["action_mode"]).astype(self._action_dtype)
        return a[0] if single else a

    def evaluate(self, n_episodes: int = 10, seed: int = 12345, deterministic: bool = True) -> dict:
        """Run ``n_episodes`` episodes on a fresh ``env_fn()`` (seeded ``seed``, ``seed+1``, ...).

        Returns ``{"mean": ..., "std": ..., "returns": array, "lengths": array}`` of undiscounted returns.
        """
        n_episodes = as_count(n_episodes, "n_episodes")
        env = self.env_fn()
        returns, lengths = [], []
        try:
            for k in range(n_episodes):
                obs, _ = env.reset(seed=int(seed) + k)
                total, n, done = 0.0, 0, False
                while not done:
                    obs, r, term, trunc, _ = env.step(self.predict(obs, deterministic))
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

    # ------------------------------------------------------------------ training
    @property
    def steps_per_env(self) -> int:
        """Rollout length per environment: ceil(batch_size / n_envs)."""
        return math.ceil(self.config["batch_size"] / self.config["n_envs"])

    def _obs_tensor(self, obs: np.ndarray, update: bool) -> tuple[np.ndarray, torch.Tensor]:
        if self.obs_rms is not None and update:
            self.obs_rms.update(obs)
        o = self._normalize(obs).astype(np.float32)
        return o, torch.from_numpy(o)

    def _collect(self) -> dict:
        """One rollout of steps_per_env steps of every env (no autograd)."""
        T, n = self.steps_per_env, self.config["n_envs"]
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
            self._obs, _ = self.envs.reset(seed=self._env_seed)
            self._ep_ret = np.zeros(n)
            self._ep_len = np.zeros(n, int)
            self._ep_terms: dict[str, np.ndarray] = {}
        finished = 0
        log_std = self.policy.log_std.detach()
        std = log_std.exp()
        with torch.no_grad():
            for t in range(T):
                o, ot = self._obs_tensor(np.asarray(self._obs, dtype=np.float64), update=True)
                mean = self.policy(ot)
                u = mean + std * torch.randn(mean.shape, generator=self._noise)
                buf["obs"][t] = o
                buf["u"][t] = u.numpy()
                buf["mean"][t] = mean.numpy()
                buf["values"][t] = self.value(ot).numpy()
                action = to_env_action(u.numpy().astype(np.float64), self.action_low, self.action_high,
                                       self.config["action_mode"]).astype(self._action_dtype)
                self._obs, r, term, trunc, info = self.envs.step(action)
                r = np.asarray(r, np.float64)
                term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
                buf["rewards"][t], buf["terminated"][t], buf["truncated"][t] = r, term, trunc
                boot = trunc & ~term
                if boot.any():
                    idx = np.flatnonzero(boot)
                    final = np.stack([np.asarray(info["final_obs"][i], np.float64) for i in idx])
                    _, ft = self._obs_tensor(final, update=False)
                    buf["final_values"][t, idx] = self.value(ft).numpy()
                self._track_episodes(r, term | trunc, info)
                finished += int((term | trunc).sum())
            _, ot = self._obs_tensor(np.asarray(self._obs, dtype=np.float64), update=False)
            last_value = self.value(ot).numpy()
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
            self._ep_window.append({"return": float(self._ep_ret[i]), "length": int(self._ep_len[i]),
                                    **{name: float(v[i]) for name, v in self._ep_terms.items()}})
            self._ep_ret[i] = 0.0
            self._ep_len[i] = 0
            for v in self._ep_terms.values():
                v[i] = 0.0

    def _update(self, buf: dict, adv: np.ndarray, ret: np.ndarray) -> dict:
        c = self.config
        N = adv.size
        flat = lambda x: torch.from_numpy(np.ascontiguousarray(x.reshape(N, *x.shape[2:])))  # noqa: E731
        obs, u, mean_old = flat(buf["obs"]), flat(buf["u"]), flat(buf["mean"])
        logp_old = flat(buf["logp"])
        adv_t = flat(adv.astype(np.float32))
        ret_t = flat(ret.astype(np.float32))
        log_std_old = self.policy.log_std.detach().clone()
        objective, uses_kl = c["objective"], c["objective"] in ("kl", "clip_kl")
        beta = self.kl_coef
        sums = {"policy_objective": 0.0, "value_loss": 0.0, "approx_kl": 0.0, "clip_fraction": 0.0}
        n_mb = 0
        for _ in range(c["n_epochs"]):
            perm = torch.from_numpy(self._rng.permutation(N))
            for start in range(0, N, c["minibatch_size"]):
                idx = perm[start:start + c["minibatch_size"]]
                mean = self.policy(obs[idx])
                log_std = self.policy.log_std
                logp = gaussian_log_prob(u[idx], mean, log_std)
                a = adv_t[idx]
                if c["normalize_advantage"] and a.numel() > 1:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                ratio = torch.exp(logp - logp_old[idx])
                if objective == "pg":
                    obj = losses.policy_gradient_objective(logp, a)
                elif objective == "is":
                    obj = losses.surrogate_objective(ratio, a)
                elif objective == "clip":
                    obj = losses.clipped_surrogate_objective(ratio, a, c["clip"])
                else:
                    kl = losses.gaussian_kl(mean_old[idx], log_std_old, mean, log_std)
                    obj = (losses.kl_penalty_objective(ratio, a, kl, beta) if objective == "kl"
                           else losses.clipped_kl_objective(ratio, a, kl, c["clip"], beta))
                v_loss = losses.value_loss(self.value(obs[idx]), ret_t[idx])
                loss = -obj + c["vf_coef"] * v_loss - c["ent_coef"] * self.policy.entropy()
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if c["max_grad_norm"] is not None:  # separate networks: clip each one's gradient separately
                    torch.nn.utils.clip_grad_norm_(self.policy.parameters(), c["max_grad_norm"])
                    torch.nn.utils.clip_grad_norm_(self.value.parameters(), c["max_grad_norm"])
                self.optimizer.step()
                with torch.no_grad():
                    sums["policy_objective"] += float(obj)
                    sums["value_loss"] += float(v_loss)
                    sums["approx_kl"] += float(losses.approx_kl(logp, logp_old[idx]))
                    sums["clip_fraction"] += float(losses.clip_fraction(ratio, c["clip"]))
                n_mb += 1
        with torch.no_grad():  # exact mean KL[pi_old, pi_new] over the batch (Eq. 2.2.40)
            d = float(losses.gaussian_kl(mean_old, log_std_old, self.policy(obs), self.policy.log_std).mean())
        if uses_kl:
            self.kl_coef = losses.update_kl_coef(beta, d, c["kl_target"])
        stats = {k: v / n_mb for k, v in sums.items()}
        stats.update(kl=d, kl_coef=beta, entropy=float(self.policy.entropy().detach()))
        return stats

    def _set_lr(self, total_timesteps: int) -> float:
        lr = self.config["lr"]
        if self.config["lr_schedule"] == "linear":
            lr = lr * max(0.0, 1.0 - self.num_timesteps / total_timesteps)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        return lr

    def learn(self, total_timesteps: int, log_csv: str | os.PathLike | None = None,
              checkpoint_path: str | os.PathLike | None = None, checkpoint_every: int | None = 10,
              progress: bool | None = None, callback: Callable | None = None) -> "PPO":
        """Train until :attr:`num_timesteps` >= ``total_timesteps``; returns ``self``.

        ``log_csv``: rewrite this CSV (atomically) with :attr:`history` after every iteration.
        ``checkpoint_path``: :meth:`save` there every ``checkpoint_every`` iterations (``None``: only
        at the end) and at the end.
        ``progress``: tqdm bar; ``None`` shows it only on a terminal (tqdm ``disable=None``).
        With ``lr_schedule="linear"`` the learning rate decays to 0 at ``total_timesteps``.
        ``callback(ppo, row)`` runs after every iteration, before logging; a dict it returns is added
        to that iteration's log row (e.g. a curriculum's level, so a resumed run can restore it).
        """
        from tqdm import tqdm

        total_timesteps = as_count(total_timesteps, "total_timesteps")
        if checkpoint_every is not None:
            checkpoint_every = as_count(checkpoint_every, "checkpoint_every")
        if self.envs is None:
            raise RuntimeError("this PPO was closed; create or load a new one")
        bar = tqdm(total=total_timesteps, initial=min(self.num_timesteps, total_timesteps), unit="step",
                   disable=None if progress is None else not progress, leave=False)
        with bar, _torch_threads(self.config["torch_threads"]):
            while self.num_timesteps < total_timesteps:
                t0 = time.perf_counter()
                lr = self._set_lr(total_timesteps)
                buf = self._collect()
                adv, ret = gae(buf["rewards"], buf["values"], buf["last_value"], buf["terminated"],
                               buf["truncated"], self.config["gamma"], self.config["lam"],
                               final_values=buf["final_values"])
                stats = self._update(buf, adv, ret)
                n_new = adv.size
                self.num_timesteps += n_new
                self.iteration += 1
                dt = time.perf_counter() - t0
                row = {"iteration": self.iteration, "timesteps": self.num_timesteps,
                       "time_s": (self.history[-1]["time_s"] if self.history else 0.0) + dt,
                       "fps": n_new / dt, "episodes": buf["episodes"], **self._episode_stats(), **stats,
                       "explained_variance": losses.explained_variance(buf["values"], ret), "lr": lr,
                       "action_std": float(self.policy.log_std.detach().exp().mean())}
                if callback is not None:
                    row.update(callback(self, row) or {})
                self.history.append(row)
                if log_csv is not None:
                    self.write_csv(log_csv)
                if checkpoint_path is not None and checkpoint_every and self.iteration % checkpoint_every == 0:
                    self.save(checkpoint_path)
                bar.update(min(n_new, max(0, total_timesteps - bar.n)))
                bar.set_postfix(ep_return=f"{row['ep_return_mean']:.1f}")
            if checkpoint_path is not None:
                self.save(checkpoint_path)
        return self

    def _episode_stats(self) -> dict:
        if not self._ep_window:
            return {"ep_return_mean": float("nan"), "ep_length_mean": float("nan")}
        out = {"ep_return_mean": float(np.mean([e["return"] for e in self._ep_window])),
               "ep_length_mean": float(np.mean([e["length"] for e in self._ep_window]))}
        names = sorted({k for e in self._ep_window for k in e} - {"return", "length"})
        for name in names:
            out[f"{REWARD_TERMS_KEY}/{name}"] = float(np.mean([e.get(name, 0.0) for e in self._ep_window]))
        return out

    # ------------------------------------------------------------------ logging and checkpoints
    def write_csv(self, path: str | os.PathLike) -> None:
        """Write :attr:`history` to ``path`` as CSV (all columns ever logged), atomically."""
        columns: list[str] = []
        for row in self.history:
            columns += [k for k in row if k not in columns]
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(self.history)
        _atomic_write_bytes(Path(path), text.getvalue().encode())

    def state_dict(self) -> dict:
        """Everything a checkpoint holds (tensors, numbers, strings, lists and dicts only)."""
        return {
            "format": "adherent_lite.rl.PPO/1",
            "config": dict(self.config), "seed": self.seed,
            "obs_dim": self.obs_dim, "act_dim": self.act_dim,
            "action_low": torch.from_numpy(self.action_low.copy()), "action_high": torch.from_numpy(self.action_high.copy()),
            "policy": self.policy.state_dict(), "value": self.value.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "obs_rms": None if self.obs_rms is None else self.obs_rms.state_dict(),
            "kl_coef": self.kl_coef, "num_timesteps": self.num_timesteps, "iteration": self.iteration,
            "history": list(self.history), "episode_window": list(self._ep_window),
            "numpy_rng": self._rng.bit_generator.state, "torch_rng": self._noise.get_state(),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write a checkpoint to ``path`` atomically (temporary file, then ``os.replace``)."""
        data = io.BytesIO()
        torch.save(self.state_dict(), data)
        path = Path(path)
        _atomic_write_bytes(path, data.getvalue())
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, env_fn, **overrides) -> "PPO":
        """Rebuild a PPO from a checkpoint written by :meth:`save`, on new environments from ``env_fn``.

        ``overrides`` may change hyperparameters that do not alter the network shapes (e.g. ``n_envs``,
        ``vectorization``, ``lr``); the environments restart, reset with a seed drawn from the saved
        random state, so resuming is deterministic.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"checkpoint {path} does not exist")
        state = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(state, dict) or state.get("format") != "adherent_lite.rl.PPO/1":
            raise ValueError(f"{path} is not a PPO checkpoint written by adherent_lite.rl.PPO.save")
        for k in ("hidden", "value_hidden", "activation", "learn_std", "normalize_obs"):
            if k in overrides and overrides[k] != state["config"][k]:
                raise ValueError(f"{k} cannot be overridden when loading (the saved networks fix it)")
        cfg = {**state["config"], **overrides}
        ppo = cls(env_fn, seed=state["seed"], **cfg)
        if (ppo.obs_dim, ppo.act_dim) != (state["obs_dim"], state["act_dim"]):
            ppo.close()
            raise ValueError(f"env_fn spaces ({ppo.obs_dim}, {ppo.act_dim}) differ from the checkpoint's "
                             f"({state['obs_dim']}, {state['act_dim']})")
        ppo.policy.load_state_dict(state["policy"])
        ppo.value.load_state_dict(state["value"])
        ppo.optimizer.load_state_dict(state["optimizer"])
        if ppo.obs_rms is not None:
            ppo.obs_rms.load_state_dict(state["obs_rms"])
        ppo.kl_coef = float(state["kl_coef"])
        ppo.num_timesteps, ppo.iteration = int(state["num_timesteps"]), int(state["iteration"])
        ppo.history = list(state["history"])
        ppo._ep_window.extend(state["episode_window"])
        ppo._rng.bit_generator.state = state["numpy_rng"]
        ppo._noise.set_state(state["torch_rng"])
        ppo._env_seed = int(ppo._rng.integers(2**31 - ppo.config["n_envs"]))
        return ppo


@contextmanager
def _torch_threads(n: int | None):
    """Run a block with ``torch.set_num_threads(n)`` (``None``: unchanged), restoring the old count."""
    prev = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(prev)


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
