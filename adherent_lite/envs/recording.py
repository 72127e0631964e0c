"""Record push-recovery episodes and replay them as meshcat static-HTML animations (thesis Fig. 4.4).

:func:`record_episode` runs a policy in a :class:`~adherent_lite.envs.PushRecoveryEnv` and stores, at
the agent rate, the base pose, the joint positions, rewards, the weighted reward terms and the
pushes. :meth:`EpisodeRecording.animation` turns it into a :class:`~adherent_lite.viz.StaticScene`
(``adherent_lite.viz.robot_animation``) with an arrow drawn for each push while it acts; ``.display()``
embeds it in a notebook, ``.save(path)`` writes a standalone HTML file. Optional RGB frames come from
``env.render()`` (PyBullet's TinyRenderer).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_count
from adherent_lite.envs.evaluation import as_policy
from adherent_lite.envs.push_recovery import Push, PushRecoveryEnv


@dataclass
class EpisodeRecording:
    """One episode sampled at the agent rate: ``times`` (T,), ``H_base`` (T, 4, 4), ``s`` (T, 32)."""

    times: np.ndarray
    H_base: np.ndarray
    s: np.ndarray
    rewards: np.ndarray  # (T,), rewards[0] = 0 (the reset state)
    reward_terms: dict[str, np.ndarray]
    pushes: list[Push]
    fell: bool
    frames: list[np.ndarray] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def animation(self, robot=None, stride: int = 1, push_arrow_scale: float = 0.002, **kwargs):
        """A meshcat :class:`~adherent_lite.viz.StaticScene` replaying the episode (every ``stride``-th sample).

        Pushes are drawn as red arrows on the base, ``push_arrow_scale`` m per N, visible while they act.
        ``kwargs`` go to ``adherent_lite.viz.robot_animation`` (e.g. ``mesh_cell``).
        """
        import meshcat.geometry as g

        from adherent_lite.robots import icub
        from adherent_lite.viz import robot_animation

        stride = as_count(stride, "stride")
        robot = robot or icub()
        idx = np.arange(0, len(self.times), stride)
        if len(idx) < 2:
            raise ValueError("the recording needs at least 2 samples at this stride to animate")
        scene = robot_animation(robot, self.times[idx], self.H_base[idx], self.s[idx], **kwargs)
        if self.pushes:
            tracks = {}
            for n, push in enumerate(self.pushes):
                path = f"pushes/{n}"
                length = max(push.magnitude * push_arrow_scale, 1e-3)
                scene.set_object(path, g.Cylinder(length, 0.01), g.MeshLambertMaterial(color=0xDD2222))
                direction = np.asarray(push.force) / max(push.magnitude, 1e-12)
                poses = []
                for k in idx:
                    active = push.start <= self.times[k] < push.end + 1e-9
                    poses.append(_arrow_pose(self.H_base[k][:3, 3], direction, length, visible=active))
                tracks[path] = poses
            scene.set_animation(tracks, fps=1.0 / np.mean(np.diff(self.times[idx])))
        return scene


def _arrow_pose(point, direction, length, visible: bool) -> np.ndarray:
    """Pose of meshcat's y-axis cylinder ending at ``point`` along ``direction``; parked underground when off."""
    H = np.eye(4)
    if not visible:
        H[2, 3] = -10.0
        return H
    y = np.asarray(direction, dtype=float)
    x = np.cross(y, [0.0, 0.0, 1.0] if abs(y[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    H[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    H[:3, 3] = np.asarray(point) - 0.5 * length * y
    return H


def record_episode(env: PushRecoveryEnv, policy, seconds: float = 10.0, seed: int | None = 0,
                   options: dict | None = None, render: bool = False) -> EpisodeRecording:
    """Run ``policy`` in ``env`` for up to ``seconds`` (or until it falls) and record the trajectory.

    ``render=True`` also keeps an RGB frame per agent step (needs ``render_mode="rgb_array"``).
    """
    act = as_policy(policy)
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be > 0; got {seconds}")
    base_env = env.unwrapped
    if not isinstance(base_env, PushRecoveryEnv):
        raise TypeError(f"env must be a PushRecoveryEnv (or wrap one); got {type(base_env).__name__}")
    if render and base_env.render_mode != "rgb_array":
        raise ValueError("render=True needs an environment made with render_mode='rgb_array'")
    obs, info = env.reset(seed=seed, options=options)
    times, Hs, ss, rewards, terms, frames = [], [], [], [], {}, []

    def sample(r, info):
        H, s, _, _ = base_env.state()
        times.append(info["time"])
        Hs.append(H)
        ss.append(s)
        rewards.append(r)
        for name, value in info.get("reward_terms", {}).items():
            terms.setdefault(name, [0.0]).append(value)
        if render:
            frames.append(base_env.render())

    sample(0.0, info)
    fell = False
    while True:
        obs, r, terminated, truncated, info = env.step(act(obs))
        sample(float(r), info)
        if terminated:
            fell = True
            break
        if truncated or info["time"] >= seconds - 1e-9:
            break
    return EpisodeRecording(np.array(times), np.array(Hs), np.array(ss), np.array(rewards),
                            {k: np.array(v) for k, v in terms.items()}, list(base_env.pushes), fell, frames)
