"""The planar-push protocol as the recovery searches run it (ours, not in the thesis).

:mod:`adherent_lite.envs.recovery_search` searches from the onset of a push and
:mod:`adherent_lite.envs.recovery_demos` records and replays what it found; both start from the same
place, built here: the §4.3.3 planar-push protocol (exact postural unless ``joint_noise_deg``,
friction ``friction``, one push on the base) with a posture-return controller (:data:`PRE_PUSH_GAIN`)
holding the robot until the push (:func:`onset_env`). :class:`ProtocolTrace` records what every
executed agent step observed; :func:`replay_recovery` replays an action sequence open loop (with
optional noise: how knife-edge is a found recovery?) and :func:`policy_recovery` runs a feedback
policy in the same protocol, for comparison. Their result is a :class:`RecoverySearchResult`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_count, as_positive, as_real, as_rng
from adherent_lite.envs.config import AGENT_DT, MAX_JOINT_VELOCITY
from adherent_lite.envs.evaluation import as_policy, protocol_env
from adherent_lite.envs.observation import N_CONTROLLED
from adherent_lite.envs.policies import PostureReturnPolicy
from adherent_lite.envs.pushes import Push

__all__ = ["PRE_PUSH_GAIN", "check_actions", "RecoverySearchResult", "ProtocolTrace", "onset_env", "run_out",
           "replay_recovery", "policy_recovery"]


PRE_PUSH_GAIN = 10.0
"""Gain (1/s) of the posture-return controller that holds the robot until the push (zero action falls
from some of the protocol's 2 deg initial states before 3 s; this one stood 12 of 12)."""


def check_actions(actions) -> np.ndarray:
    """``actions`` as a float array of reference velocities, shape (steps, 23), all finite (a copy)."""
    actions = np.array(actions, float)
    if actions.ndim != 2 or actions.shape[1] != N_CONTROLLED or not np.all(np.isfinite(actions)):
        raise ValueError(f"actions must be a finite array of shape (steps, {N_CONTROLLED}); got {actions.shape}")
    return actions


@dataclass
class RecoverySearchResult:
    """A searched recovery from one planar push, replayed in the protocol."""

    magnitude: float
    angle: float
    success: bool  # the replayed actions stood until check_time
    fall_time: float | None
    actions: np.ndarray  # (steps, 23) reference velocities from the push onset
    rollouts: int
    searches: list  # the CEMResult of each plan
    feet: np.ndarray  # (agent steps from the onset, 2) bool: left, right foot touching the ground
    base_positions: np.ndarray  # (agent steps from the onset, 3) world position of root_link
    observations: np.ndarray  # (agent steps from the onset + 1, 62): [k] is what the agent saw before step k
    planned: np.ndarray  # like ``actions``: the searched plan's action at each step (differs where an executor acted)

    @property
    def liftoffs(self) -> int:
        """How many times a foot left the ground after the push (a step or a hop)."""
        up = ~self.feet
        return int(np.sum(up[1:] & ~up[:-1])) + int(np.sum(up[0]))


class ProtocolTrace:
    """The observations, feet contacts and base position after every executed agent step."""

    def __init__(self, obs):
        self.feet, self.base, self.obs = [], [], [np.asarray(obs, float)]

    def step(self, env, action):
        out = env.step(action)
        m = env.measurements
        self.obs.append(np.asarray(out[0], float))
        self.feet.append((m.contact_left, m.contact_right))
        self.base.append(env.sim.base_pose()[:3, 3])
        return out

    def arrays(self):
        return np.array(self.feet, bool).reshape(-1, 2), np.array(self.base, float).reshape(-1, 3), np.array(self.obs)


def onset_env(magnitude, angle, friction, joint_noise_deg, push_time, check_time, duration, seed):
    """The protocol's environment at the onset of a ``magnitude`` N push towards ``angle`` rad (0 = forward):
    ``(env, magnitude, angle, obs)`` after the hold controller has acted until ``push_time``; the episode
    ends at ``check_time``. Raises RuntimeError if the robot falls before the push (the caller owns ``env``
    otherwise and closes it)."""
    magnitude = as_positive(magnitude, "magnitude", allow_zero=True)
    angle = as_real(angle, "angle")
    push_time = as_positive(push_time, "push_time", allow_zero=True)
    check_time = as_positive(check_time, "check_time")
    if check_time <= push_time:
        raise ValueError(f"need push_time < check_time; got {push_time}, {check_time}")
    env = protocol_env(friction, joint_noise_deg, check_time, None)
    push = Push(push_time, as_positive(duration, "duration"), (magnitude * np.cos(angle), magnitude * np.sin(angle), 0.0),
                "root_link")
    obs, _ = env.reset(seed=seed, options={"pushes": [push] if magnitude > 0 else []})
    hold = PostureReturnPolicy(PRE_PUSH_GAIN)
    for _ in range(int(round(push_time / AGENT_DT))):
        obs, _, terminated, _, info = env.step(hold.predict(obs))
        if terminated:
            env.close()
            raise RuntimeError(f"the robot fell at {info['time']:.2f} s before the push (initial state of seed {seed})")
    return env, magnitude, angle, obs


def run_out(env, actions: np.ndarray, trace: ProtocolTrace) -> tuple[bool, float | None]:
    """Execute ``actions`` then hold the references (zero action) until the episode ends; ``(stood, fall_time)``."""
    zero = np.zeros(N_CONTROLLED)
    k = 0
    while True:
        _, _, terminated, truncated, info = trace.step(env, actions[k] if k < len(actions) else zero)
        k += 1
        if terminated:
            return False, info["time"]
        if truncated:
            return True, None


def replay_recovery(magnitude: float, angle: float, actions: np.ndarray, action_noise: float = 0.0,
                    noise_steps: int | None = None, noise_seed: int = 0, friction: float = 1.0,
                    joint_noise_deg: float = 0.0, push_time: float = 3.0, check_time: float = 7.0,
                    duration: float = 0.2, seed: int = 0) -> tuple[bool, float | None]:
    """Replay searched ``actions`` (steps, 23) open loop from the push onset of the same protocol and seed.

    ``action_noise`` (rad/s): std of Gaussian noise on the first ``noise_steps`` actions (default all),
    drawn from ``noise_seed``; after the actions the references are held. Returns ``(stood, fall_time)``:
    how sensitive a found recovery is to an imitation error.
    """
    actions = check_actions(actions)
    noise = as_positive(action_noise, "action_noise", allow_zero=True)
    n = len(actions) if noise_steps is None else as_count(noise_steps, "noise_steps", minimum=0)
    noisy = actions[:n] + noise * as_rng(noise_seed).standard_normal(actions[:n].shape)
    actions[:n] = np.clip(noisy, -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY)
    env, *_, obs = onset_env(magnitude, angle, friction, joint_noise_deg, push_time, check_time, duration, seed)
    try:
        return run_out(env, actions, ProtocolTrace(obs))
    finally:
        env.close()


def policy_recovery(policy, magnitude: float, angle: float, friction: float = 1.0, joint_noise_deg: float = 0.0,
                    push_time: float = 3.0, check_time: float = 7.0, duration: float = 0.2,
                    seed: int = 0) -> RecoverySearchResult:
    """A feedback ``policy`` (``predict(obs) -> action``) in the same push protocol as the searches, for comparison.

    The hold controller acts until the push, then ``policy`` until ``check_time``; nothing is searched.
    """
    act = as_policy(policy)
    env, magnitude, angle, obs = onset_env(magnitude, angle, friction, joint_noise_deg, push_time, check_time, duration, seed)
    trace, executed = ProtocolTrace(obs), []
    try:
        while True:
            executed.append(np.clip(np.asarray(act(trace.obs[-1]), float), -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY))
            _, _, terminated, truncated, info = trace.step(env, executed[-1])
            if terminated or truncated:
                break
    finally:
        env.close()
    actions = np.array(executed)
    return RecoverySearchResult(magnitude, angle, not terminated, info["time"] if terminated else None, actions, 0, [],
                                *trace.arrays(), actions)
