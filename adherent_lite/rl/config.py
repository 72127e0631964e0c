"""Hyperparameters of the PPO trainer: defaults, named presets, validation (thesis Table 4.3, §4.2.2).

Taught in ``book/05_policy_gradients_ppo.ipynb`` (the ``pendulum`` preset) and
``book/06_push_recovery.ipynb`` (the ``thesis_push_recovery`` preset of Table 4.3). The trainer
itself is :class:`adherent_lite.rl.ppo.PPO`; its module docstring says what every option does.
"""

from __future__ import annotations

from contextlib import contextmanager
from types import MappingProxyType

import torch

from adherent_lite.checks import as_choice, as_count, as_real
from adherent_lite.rl.exploration import MAX_BETA
from adherent_lite.rl.policies import ACTION_MODES, ACTIVATIONS, check_sizes

OBJECTIVES = ("pg", "is", "clip", "kl", "clip_kl")
"""Policy objectives accepted by :class:`~adherent_lite.rl.ppo.PPO` (see the table in its module)."""
LR_SCHEDULES = ("constant", "linear")
"""Learning-rate schedules: constant, or linear decay to 0 at ``total_timesteps``."""

DEFAULTS = MappingProxyType(dict(
    n_envs=4, vectorization="sync", async_context=None,
    batch_size=2048, minibatch_size=64, n_epochs=10, lr=3e-4, lr_schedule="constant",
    gamma=0.99, lam=0.95, objective="clip", clip=0.2, kl_coef=0.2, kl_target=0.01,
    vf_coef=0.5, ent_coef=0.0, max_grad_norm=0.5, normalize_advantage=True,
    normalize_obs=False, obs_clip=10.0,
    hidden=(64, 64), value_hidden=None, activation="tanh", log_std_init=0.0, learn_std=True,
    action_mode="clip", noise_beta=0.0, stats_window=100, torch_threads=1,
))
"""Default hyperparameters of :class:`~adherent_lite.rl.ppo.PPO` (SB3-like; ``value_hidden=None`` means ``hidden``)."""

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


def check_config(cfg: dict) -> dict:
    """Validate every hyperparameter of ``cfg`` (names from :data:`DEFAULTS`); returns a complete, normalized copy."""
    unknown = set(cfg) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown PPO hyperparameter(s) {sorted(unknown)}; valid names: {sorted(DEFAULTS)}")
    c = dict(DEFAULTS)
    c.update(cfg)
    for k in ("n_envs", "batch_size", "minibatch_size", "n_epochs", "stats_window"):
        c[k] = as_count(c[k], k)
    if c["torch_threads"] is not None:
        c["torch_threads"] = as_count(c["torch_threads"], "torch_threads")
    for k, choices in (("vectorization", ("sync", "async")), ("objective", OBJECTIVES), ("lr_schedule", LR_SCHEDULES),
                       ("action_mode", ACTION_MODES), ("activation", tuple(sorted(ACTIVATIONS)))):
        as_choice(c[k], k, choices)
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
    c["noise_beta"] = as_real(c["noise_beta"], "noise_beta", 0.0, MAX_BETA)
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


@contextmanager
def torch_threads(n: int | None):
    """Run a block with ``torch.set_num_threads(n)`` (``None``: unchanged), restoring the old count.

    How the ``torch_threads`` hyperparameter is applied: while building the networks (the QR of the
    orthogonal initialization depends on the thread count) and during ``learn``.
    """
    prev = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(prev)
