"""The thrown-sphere protocol of thesis §4.3.3 (Fig. 4.4): a 4 kg sphere thrown horizontally at
1.5 m/s at the standing robot, from evenly spaced horizontal directions; a trial succeeds if the robot
still stands at ``check_time``. The policy, seeding and initial state are those of the other
protocols (:mod:`adherent_lite.envs.evaluation`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_count
from adherent_lite.envs.evaluation import progress_bar, protocol_env, run_episode, trial_seeds
from adherent_lite.envs.pushes import PUSH_LINKS
from adherent_lite.envs.push_recovery import PushRecoveryEnv


@dataclass
class ThrownSphereResult:
    """Fig. 4.4 scenario: ``success[j, k]`` for throw direction ``angles[j]`` and trial ``k``."""

    angles: np.ndarray
    success: np.ndarray
    fall_times: np.ndarray
    mass: float
    speed: float
    target_link: str
    hit: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # did the sphere touch the robot

    @property
    def success_rate(self) -> np.ndarray:
        return self.success.mean(axis=-1)


def throw_sphere(env: PushRecoveryEnv, direction, mass: float = 4.0, speed: float = 1.5, radius: float = 0.1,
                 target_link: str = "root_link", gap: float = 0.02) -> int:
    """Create a sphere next to ``target_link`` moving horizontally along ``direction`` at ``speed``.

    A horizontal ray towards the link origin finds the robot's surface; the sphere starts ``gap``
    before it, so gravity bends its path by under a millimetre before the impact. Returns the
    PyBullet body id (remove it with ``env.sim.remove_body``).
    """
    sim = env.sim
    d = np.array([direction[0], direction[1], 0.0], dtype=float)
    if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
        raise ValueError(f"direction must be a finite, non-zero horizontal vector; got {direction!r}")
    d /= np.linalg.norm(d)
    target = sim.link_position(PUSH_LINKS.get(target_link, target_link))
    surface = sim.ray_to_robot(target - 2.0 * d, target)
    if surface is None:
        surface = target - 0.15 * d
    return sim.add_sphere(mass, radius, surface - (radius + gap) * d, speed * d)


def evaluate_thrown_sphere(policy, directions: int = 8, mass: float = 4.0, speed: float = 1.5, radius: float = 0.1,
                           target_link: str = "root_link", trials: int = 1, seed: int = 0, throw_time: float = 3.0,
                           check_time: float = 7.0, lifetime: float = 1.0, friction: float = 1.0,
                           joint_noise_deg: float = 2.0, progress: bool | None = None,
                           env_kwargs: dict | None = None) -> ThrownSphereResult:
    """A ``mass`` kg sphere thrown horizontally at ``speed`` m/s towards ``target_link`` (Fig. 4.4).

    The throw direction ``angles[j]`` is the direction the sphere travels (0 = pushing the robot
    forward, i.e. hitting its back). The sphere is removed ``lifetime`` s after the throw so it does
    not lie under the feet. Success: standing at ``check_time``.
    """
    directions, trials = as_count(directions, "directions"), as_count(trials, "trials")
    if not 0 <= throw_time < check_time:
        raise ValueError(f"need 0 <= throw_time < check_time; got {throw_time}, {check_time}")
    angles = 2.0 * np.pi * np.arange(directions) / directions
    env = protocol_env(friction, joint_noise_deg, check_time, env_kwargs)
    seeds = trial_seeds(seed, trials)
    success = np.zeros((directions, trials), bool)
    fall_times = np.full(success.shape, np.nan)
    hit = np.zeros(success.shape, bool)
    try:
        with progress_bar(success.size, "thrown sphere", progress) as bar:
            for j, th in enumerate(angles):
                for k, s in enumerate(seeds):
                    state = {"ball": None, "hit": False}

                    def callback(env, obs, info, th=th, state=state):
                        t = info["time"]
                        if state["ball"] is None and t >= throw_time - 1e-9:
                            state["ball"] = throw_sphere(env, (np.cos(th), np.sin(th)), mass, speed, radius,
                                                         target_link)
                            state["t0"] = t
                        elif state["ball"] is not None and state["ball"] >= 0:
                            # Hit: touching the robot now, or slowed down along the throw (an impact; a miss
                            # keeps >= 5/7 of its speed even once it lands and rolls).
                            v = env.sim.body_velocity(state["ball"])
                            if env.sim.touches_robot(state["ball"]) or v[0] * np.cos(th) + v[1] * np.sin(th) < 0.5 * speed:
                                state["hit"] = True
                            if t >= state["t0"] + lifetime:
                                env.sim.remove_body(state["ball"])
                                state["ball"] = -1

                    out = run_episode(env, policy, seed=s, callback=callback)
                    if state["ball"] is not None and state["ball"] >= 0:
                        env.sim.remove_body(state["ball"])
                    success[j, k] = not out["fell"]
                    hit[j, k] = state["hit"]
                    if out["fell"]:
                        fall_times[j, k] = out["fall_time"]
                    bar.update()
    finally:
        env.close()
    return ThrownSphereResult(angles, success, fall_times, float(mass), float(speed),
                              PUSH_LINKS.get(target_link, target_link), hit)
