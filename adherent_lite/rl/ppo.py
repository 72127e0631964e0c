"""Proximal Policy Optimization: the update and the training loop (thesis §2.2.3 and §4.2.2).

Taught in ``book/05_policy_gradients_ppo.ipynb`` (Pendulum-v1) and used by
``book/06_push_recovery.ipynb``. This file is the algorithm alone, to read side by side with
CleanRL's single-file ``ppo_continuous_action.py``; what surrounds it lives beside it:
:mod:`~adherent_lite.rl.config` (hyperparameters, presets), :mod:`~adherent_lite.rl.rollout`
(vector environments, collecting a batch, episode statistics) and :mod:`~adherent_lite.rl.checkpoint`
(CSV log and checkpoint files).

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
before and after the update (Eq. 2.2.40). A run stops at the first whole batch past ``total_timesteps``.

Optimization details: one Adam optimizer over both networks (eps 1e-5); advantages normalized per
minibatch (``normalize_advantage``); gradient norms clipped to ``max_grad_norm`` *separately* for
the policy and the value network (they share no parameter, so one's large value-loss gradient does
not shrink the other's step; SB3 clips the two together); optional linear learning-rate decay.
Exploration noise is white unless ``noise_beta > 0`` (colored noise, :mod:`~adherent_lite.rl.exploration`).
``torch_threads`` (default 1, the fastest for small networks on a shared 2-core machine) is applied
while building the networks and during :meth:`PPO.learn`, and the caller's setting is restored after.
Raise it on a dedicated multi-core machine for the 512-128 networks of Table 4.3.

Logged per iteration (:attr:`PPO.history`, and a CSV file when ``learn(log_csv=...)``):
``iteration, timesteps, time_s, fps, episodes, ep_return_mean, ep_length_mean`` (over the last
``stats_window`` finished episodes), ``policy_objective, value_loss, entropy, approx_kl``
(minibatch means), ``kl`` (exact, after the update), ``kl_coef`` (beta used), ``clip_fraction,
explained_variance, lr, action_std``, the reward terms and whatever the backend reports for the
iteration in the batch's ``"log"`` dict (the Ray backend: ``workers, workers_lost, ray_overhead_s``).

Checkpoints (:meth:`PPO.save`, :meth:`PPO.load`) hold the networks, the optimizer, the observation
statistics, beta, counters, the log and the random states. ``learn(total_timesteps)`` trains until
:attr:`PPO.num_timesteps` reaches ``total_timesteps``, so calling it on a loaded checkpoint resumes the
run (the environments restart from fresh episodes, so a resumed run is statistically, not bitwise,
the same as an uninterrupted one). Same ``seed`` and settings give the same run, bit for bit (CPU,
same thread count).

Peer equivalents: ``stable_baselines3.PPO`` (``objective="clip"``; SB3's ``n_steps`` is our
``batch_size / n_envs`` and its ``batch_size`` our ``minibatch_size``) and RLlib's ``PPO``
(``objective="clip_kl"``, the trainer used in §4.3).
"""

from __future__ import annotations

import math
import os
import time
from typing import Callable

import numpy as np
import torch

from adherent_lite.checks import as_array, as_count
from adherent_lite.rl import checkpoint, losses
from adherent_lite.rl.config import DEFAULTS, OBJECTIVES, PRESETS, check_config, torch_threads
from adherent_lite.rl.policies import GaussianPolicy, ValueNet, gaussian_log_prob
from adherent_lite.rl.returns import gae
from adherent_lite.rl.rollout import REWARD_TERMS_KEY, Rollouts, evaluate_policy

__all__ = ["PPO", "DEFAULTS", "PRESETS", "OBJECTIVES", "REWARD_TERMS_KEY"]


class PPO:
    """PPO trainer (thesis Eqs. 2.2.38-2.2.42, Table 4.3); see the module docstring for every option.

    ``env_fn``: a zero-argument callable returning a ``gymnasium.Env`` with 1-D Box observation and
    action spaces (a registered id string is also accepted). All other arguments are keywords with
    the defaults of :data:`DEFAULTS`; ``seed`` seeds the networks, the action noise, the minibatch
    order and the environments (``None``: fresh entropy). ``backend`` builds the rollouts,
    ``backend(env_fn, config, env_seed)`` (default :class:`~adherent_lite.rl.rollout.Rollouts`, the
    gymnasium vector env; :func:`adherent_lite.rl.ray_rollout.ray_backend` runs them on Ray actors).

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

    def __init__(self, env_fn: Callable | str, seed: int | None = 0, backend: Callable | None = None,
                 **hyperparameters):
        import gymnasium

        if isinstance(env_fn, str):
            env_id = env_fn
            env_fn = lambda: gymnasium.make(env_id)  # noqa: E731
        if not callable(env_fn):
            raise TypeError(f"env_fn must be a callable returning a gymnasium.Env (or an env id); got {type(env_fn).__name__}")
        self.seed = None if seed is None else as_count(seed, "seed", minimum=0)
        self.config = check_config(hyperparameters)
        self.env_fn = env_fn
        c = self.config

        seq = np.random.SeedSequence(self.seed)
        s_pi, s_vf, s_noise, s_np, s_env = (int(s.generate_state(1)[0]) for s in seq.spawn(5))
        self._rng = np.random.default_rng(s_np)  # minibatch order
        self._noise = torch.Generator().manual_seed(s_noise)  # exploration noise of the rollouts
        if backend is not None and not callable(backend):
            raise TypeError(f"backend must be a callable (env_fn, config, env_seed) -> rollouts; got {type(backend).__name__}")
        self.rollouts = (backend or Rollouts)(env_fn, c, env_seed=s_env % (2**31 - c["n_envs"]))
        self.obs_dim, self.act_dim = self.rollouts.obs_dim, self.rollouts.act_dim
        self.obs_rms = self.rollouts.obs_rms  # the running observation statistics (None: not normalized)

        with torch_threads(c["torch_threads"]):  # the QR of the orthogonal init depends on the thread count
            self.policy = GaussianPolicy(self.obs_dim, self.act_dim, c["hidden"], c["activation"],
                                         c["log_std_init"], c["learn_std"], seed=s_pi)
            self.value = ValueNet(self.obs_dim, c["value_hidden"], c["activation"], seed=s_vf)
        params = [*self.policy.parameters(), *self.value.parameters()]
        try:  # the fused CPU kernel (torch >= 2.4) is ~20% faster for these small networks
            self.optimizer = torch.optim.Adam(params, lr=c["lr"], eps=1e-5, fused=True)
        except (RuntimeError, TypeError):
            self.optimizer = torch.optim.Adam(params, lr=c["lr"], eps=1e-5)
        self.kl_coef = c["kl_coef"]
        self.num_timesteps = 0
        self.iteration = 0
        self.history: list[dict] = []

    @classmethod
    def from_preset(cls, name: str, env_fn, seed: int | None = 0, backend: Callable | None = None,
                    **overrides) -> "PPO":
        """A PPO with the hyperparameters of ``PRESETS[name]`` updated by ``overrides``."""
        if name not in PRESETS:
            raise ValueError(f"unknown preset {name!r}; available: {sorted(PRESETS)}")
        return cls(env_fn, seed=seed, backend=backend, **{**PRESETS[name], **overrides})

    def close(self) -> None:
        """Close the vector environment (worker processes in async mode)."""
        self.rollouts.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ acting
    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        """Action(s) for observation(s) ``obs`` of shape (obs_dim,) or (N, obs_dim), in the env's action space.

        ``deterministic=True`` returns the Gaussian mean (mapped by ``action_mode``); otherwise a
        sample (from a generator separate from training's, so predicting does not change a run).
        The observation statistics are used frozen.
        """
        x = as_array(obs, [(self.obs_dim,), ("N", self.obs_dim)], "obs")
        single = x.ndim == 1
        xt = torch.as_tensor(self.rollouts.normalize(np.atleast_2d(x)), dtype=torch.float32)
        with torch.no_grad():
            mean = self.policy(xt)
            if deterministic:
                u = mean
            else:
                if not hasattr(self, "_predict_gen"):
                    self._predict_gen = torch.Generator().manual_seed(0 if self.seed is None else self.seed + 1)
                u = mean + self.policy.log_std.exp() * torch.randn(mean.shape, generator=self._predict_gen)
        a = self.rollouts.env_action(u.numpy())
        return a[0] if single else a

    def evaluate(self, n_episodes: int = 10, seed: int = 12345, deterministic: bool = True) -> dict:
        """Run ``n_episodes`` episodes on a fresh ``env_fn()`` (seeded ``seed``, ``seed+1``, ...).

        Returns ``{"mean": ..., "std": ..., "returns": array, "lengths": array}`` of undiscounted returns.
        """
        return evaluate_policy(self.env_fn, lambda obs: self.predict(obs, deterministic), n_episodes, seed)

    # ------------------------------------------------------------------ training
    @property
    def steps_per_env(self) -> int:
        """Rollout length per environment: ceil(batch_size / n_envs)."""
        return math.ceil(self.config["batch_size"] / self.config["n_envs"])

    def _collect(self) -> dict:
        """One rollout of :attr:`steps_per_env` steps of every env (see :meth:`Rollouts.collect`)."""
        return self.rollouts.collect(self.policy, self.value, self._noise, self.steps_per_env)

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
        if self.rollouts.closed:
            raise RuntimeError("this PPO was closed; create or load a new one")
        bar = tqdm(total=total_timesteps, initial=min(self.num_timesteps, total_timesteps), unit="step",
                   disable=None if progress is None else not progress, leave=False)
        with bar, torch_threads(self.config["torch_threads"]):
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
                       "fps": n_new / dt, "episodes": buf["episodes"], **buf.get("log", {}),
                       **self.rollouts.episode_stats(), **stats,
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

    # ------------------------------------------------------------------ logging and checkpoints
    def write_csv(self, path: str | os.PathLike) -> None:
        """Write :attr:`history` to ``path`` as CSV (all columns ever logged), atomically."""
        checkpoint.write_history_csv(self.history, path)

    def state_dict(self) -> dict:
        """Everything a checkpoint holds (tensors, numbers, strings, lists and dicts only)."""
        r = self.rollouts
        return {
            "format": checkpoint.FORMAT,
            "config": dict(self.config), "seed": self.seed,
            "obs_dim": self.obs_dim, "act_dim": self.act_dim,
            "action_low": torch.from_numpy(r.action_low.copy()), "action_high": torch.from_numpy(r.action_high.copy()),
            "policy": self.policy.state_dict(), "value": self.value.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "obs_rms": None if self.obs_rms is None else self.obs_rms.state_dict(),
            "kl_coef": self.kl_coef, "num_timesteps": self.num_timesteps, "iteration": self.iteration,
            "history": list(self.history), "episode_window": list(r.episodes),
            "numpy_rng": self._rng.bit_generator.state, "torch_rng": self._noise.get_state(),
        }

    def save(self, path: str | os.PathLike):
        """Write a checkpoint to ``path`` atomically (temporary file, then ``os.replace``); returns the path."""
        return checkpoint.save_state(self.state_dict(), path)

    @classmethod
    def load(cls, path: str | os.PathLike, env_fn, backend: Callable | None = None, **overrides) -> "PPO":
        """Rebuild a PPO from a checkpoint written by :meth:`save`, on new environments from ``env_fn``.

        ``backend`` as in :class:`PPO`: a run may continue on another backend than the one that wrote
        the checkpoint (vector envs, Ray), which holds nothing backend-specific.

        ``overrides`` may change hyperparameters that do not alter the network shapes (e.g. ``n_envs``,
        ``vectorization``, ``lr``); the environments restart, reset with a seed drawn from the saved
        random state, so resuming is deterministic.
        """
        state = checkpoint.read_state(path)
        for k in ("hidden", "value_hidden", "activation", "learn_std", "normalize_obs"):
            if k in overrides and overrides[k] != state["config"][k]:
                raise ValueError(f"{k} cannot be overridden when loading (the saved networks fix it)")
        ppo = cls(env_fn, seed=state["seed"], backend=backend, **{**state["config"], **overrides})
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
        ppo.rollouts.episodes.extend(state["episode_window"])
        ppo._rng.bit_generator.state = state["numpy_rng"]
        ppo._noise.set_state(state["torch_rng"])
        ppo.rollouts.env_seed = int(ppo._rng.integers(2**31 - ppo.config["n_envs"]))
        return ppo
