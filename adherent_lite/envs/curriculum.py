"""An adaptive difficulty curriculum for push-recovery training (ours; the thesis trains without one).

The thesis samples every episode from the full distribution of §4.1.3 from the first step: initial
joint positions N(s_bar_0, 10 deg), velocities N(0, 90 deg/s), and 200 N pushes. With the bare joint
PD that start topples the robot within about 1 s (measured: 8 of 8 seeds fall within 1.7 s, with
or without a posture-return controller), so on this project's budget (about 2.5 million agent
steps per 3-hour session on 2 cores at ~240 steps/s, against the thesis' 20 million per run) an untrained policy
sees almost nothing but falls.

:class:`Curriculum` scales the three difficulty knobs together by a *level* in [0, 1]::

    joint_position_std = level * target joint_position_std      (10 deg at level 1)
    joint_velocity_std = level * target joint_velocity_std      (90 deg/s)
    push_magnitude     = level * target push_magnitude          (200 N; level 0: no pushes)

Everything else (domain randomization, the raised initial base, episode length) stays at the
target configuration. The level starts at ``start`` and rises by ``step`` whenever the mean
training episode (PPO's window of recent episodes) lasts at least ``promote_length`` seconds and
the level has not changed for ``patience`` iterations; it never falls. At level 1 the episodes are
exactly the thesis' ones, so a policy evaluated there is evaluated on the real task.

Measured outcome so far (chapter 6, one seed, not the shipped policy): with an initial policy std of
0.1 rad/s the level stayed at its start of 0.25 for 240 k agent steps, episodes lasting ~4 s
throughout; small exploration noise alone already topples the robot at that level.

Each PPO iteration's log row gets ``curriculum_level``: the level in force *after* that iteration (the
level of the episodes the next one collects), which is how a resumed run finds it again.

>>> Curriculum().settings(0.5)["push_magnitude"]
100.0
"""

from __future__ import annotations

import dataclasses

import numpy as np

from adherent_lite.checks import as_count, as_real
from adherent_lite.envs.push_recovery import AGENT_DT, PushRecoveryConfig

LEVEL_KEY = "curriculum_level"
SCALED_FIELDS = ("joint_position_std", "joint_velocity_std", "push_magnitude")
"""The config fields the level scales (from 0 at level 0 to their target value at level 1)."""


class Curriculum:
    """Difficulty level in [0, 1] over initial-state noise and push magnitude (see the module notes).

    ``target``: the config the level-1 episodes use (default: the thesis' :class:`PushRecoveryConfig`).
    Use it as ``PPO.learn(..., callback=curriculum)`` after :meth:`apply` (or through
    :func:`~adherent_lite.envs.training.train_push_recovery`'s ``curriculum=``).
    """

    def __init__(self, start: float = 0.25, step: float = 0.125, promote_length: float = 8.0, patience: int = 3,
                 target: PushRecoveryConfig | None = None):
        self.start = self._level(start, "start")
        self.step = as_real(step, "step")
        if not 0 < self.step <= 1:
            raise ValueError(f"step must be in (0, 1]; got {step}")
        self.promote_length = as_real(promote_length, "promote_length")
        if self.promote_length <= 0:
            raise ValueError(f"promote_length must be > 0 seconds; got {promote_length}")
        self.patience = as_count(patience, "patience")
        if target is not None and not isinstance(target, PushRecoveryConfig):
            raise TypeError(f"target must be a PushRecoveryConfig; got {type(target).__name__}")
        self.target = target or PushRecoveryConfig()
        self.level, self.iterations_at_level = self.start, 0

    @staticmethod
    def _level(value, name="level") -> float:
        value = as_real(value, name)
        if not 0 <= value <= 1:
            raise ValueError(f"{name} must be in [0, 1]; got {value}")
        return value

    def settings(self, level: float) -> dict:
        """The :meth:`PushRecoveryEnv.configure` arguments of ``level``."""
        level = self._level(level)
        return {name: level * float(getattr(self.target, name)) for name in SCALED_FIELDS}

    def restore(self, history: list[dict]) -> float:
        """Take the level (and the iterations spent at it) from a PPO log; returns the level."""
        levels = [row[LEVEL_KEY] for row in history if LEVEL_KEY in row]
        if levels:
            self.level = self._level(levels[-1])
            self.iterations_at_level = next((i for i, x in enumerate(reversed(levels)) if x != levels[-1]), len(levels))
        return self.level

    def apply(self, ppo) -> None:
        """Set the current level on every environment of ``ppo`` (from their next reset on)."""
        ppo.rollouts.envs.call("configure", **self.settings(self.level))

    def __call__(self, ppo, row: dict) -> dict:
        """PPO callback: promote the level when the episodes are long enough; returns the level to log."""
        self.iterations_at_level += 1
        length = row.get("ep_length_mean", float("nan"))
        long_enough = np.isfinite(length) and length * AGENT_DT >= self.promote_length
        if self.level < 1 and long_enough and self.iterations_at_level >= self.patience:
            self.level = min(1.0, round(self.level + self.step, 9))
            self.iterations_at_level = 0
            self.apply(ppo)
        return {LEVEL_KEY: self.level}

    def __repr__(self) -> str:
        fields = {k: getattr(self, k) for k in ("level", "start", "step", "promote_length", "patience")}
        return f"Curriculum({', '.join(f'{k}={v}' for k, v in fields.items())})"


def target_config(env_kwargs: dict | None) -> PushRecoveryConfig:
    """The :class:`PushRecoveryConfig` that ``PushRecoveryEnv(**env_kwargs)`` would use."""
    names = {f.name for f in dataclasses.fields(PushRecoveryConfig)}
    unknown = set(env_kwargs or {}) - names
    if unknown:
        raise TypeError(f"unknown PushRecoveryEnv options {sorted(unknown)}")
    return PushRecoveryConfig(**(env_kwargs or {}))
