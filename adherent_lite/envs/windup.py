"""The references a policy cannot see: how they wind up while the robot stands (ours, not in the thesis).

Taught in book/06_push_recovery.ipynb, next to the standing results of Fig. 4.2. The agent commands
joint *velocities*; the environment integrates them into the position references of the joint
control (Fig. 4.1, §4.2.1), and the observation (Table 4.1) holds the measured joints, not those
references. With both feet on the ground the legs close a kinematic loop, so a joint often cannot
follow its reference, and the torque-limited motors saturate. A small steady action then moves the
reference away from the joint, step after step, by tens of degrees that the policy never observes,
until the stance gives way. The thesis' stiff 1 kHz PIDs keep references and joints together; our
well-damped motors do not. :attr:`~adherent_lite.envs.PushRecoveryConfig.reference_window` bounds
the gap (an anti-windup, ours).

:func:`reference_gaps` records the gap ``s_ref - s`` of the 23 controlled joints at every agent step
of one :func:`~adherent_lite.envs.evaluate_standing` episode; :func:`steady_command_gaps` does so for
the nominal robot, started at the postural, under one constant joint velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_count, as_positive, as_real
from adherent_lite.envs.evaluation import run_episode, standing_env, trial_seeds
from adherent_lite.robots import icub

__all__ = ["ReferenceGaps", "reference_gaps", "steady_command_gaps"]


@dataclass
class ReferenceGaps:
    """``gaps[i, j]`` [rad]: reference minus measured position of controlled joint ``joint_names[j]``
    after agent step ``i`` (at ``times[i]`` s); ``fell``: the episode ended in a fall."""

    times: np.ndarray
    gaps: np.ndarray
    joint_names: tuple
    fell: bool

    @property
    def max_gap(self) -> np.ndarray:
        """(steps,) the largest |gap| over the joints [rad]."""
        return np.abs(self.gaps).max(axis=1)

    def worst_joint(self, step: int = -1) -> str:
        """The joint with the largest |gap| after agent step ``step``."""
        return self.joint_names[int(np.argmax(np.abs(self.gaps[step])))]


def reference_gaps(policy, episode_length: float = 20.0, seed: int = 0, episode: int = 0,
                   env_kwargs: dict | None = None) -> ReferenceGaps:
    """The reference gaps of ``policy`` in episode ``episode`` of
    ``evaluate_standing(policy, episodes > episode, episode_length, seed, env_kwargs=env_kwargs)``
    (the same reset), until it falls or ``episode_length`` s."""
    episode = as_count(episode, "episode", minimum=0)
    env = standing_env(episode_length, env_kwargs)
    ctrl = env.robot.joint_indices("controlled")
    times, gaps = [], []

    def record(env, obs, info):
        _, s, _, s_ref = env.state()
        times.append(info["time"])
        gaps.append((s_ref - s)[ctrl])

    try:
        out = run_episode(env, policy, seed=trial_seeds(seed, episode + 1)[episode], callback=record)
    finally:
        env.close()
    names = tuple(env.robot.joint_names[i] for i in ctrl)
    return ReferenceGaps(np.array(times), np.array(gaps), names, bool(out["fell"]))


class _SteadyCommand:
    """Zero action but one controlled joint at a constant velocity [rad/s]."""

    def __init__(self, index: int, velocity: float, size: int):
        self.action = np.zeros(size)
        self.action[index] = velocity

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        return self.action.copy()


def steady_command_gaps(joint: str, velocity: float, duration: float = 4.0,
                        reference_window: float | None = None) -> ReferenceGaps:
    """Reference gaps of the nominal robot (no randomization, started exactly at the postural, feet
    on the ground) under zero action except ``velocity`` rad/s on controlled joint ``joint``, for
    ``duration`` s, with the environment's ``reference_window``."""
    velocity = as_real(velocity, "velocity")
    duration = as_positive(duration, "duration")
    kw = dict(randomize=False, joint_position_std=0.0, joint_velocity_std=0.0, initial_clearance=0.0,
              reference_window=reference_window)
    robot = icub()
    names = [robot.joint_names[i] for i in robot.joint_indices("controlled")]
    if joint not in names:
        raise ValueError(f"unknown controlled joint {joint!r}; controlled joints: {names}")
    return reference_gaps(_SteadyCommand(names.index(joint), velocity, len(names)), duration, env_kwargs=kw)
