"""Imitation warm start of the push-recovery actor (ours, not the thesis'): behaviour cloning of a teacher.

Taught in book/06_push_recovery.ipynb. The actions are joint *velocities* integrated into position
references, so the white exploration noise of a freshly initialized Gaussian policy (whose mean is
about 0 and does not depend on the state) integrates into a random walk of the joints that tilts the
robot over its feet within seconds. A policy whose mean already drives the joints back towards the
postural turns that random walk into a bounded one. This module fits the actor's mean to such a
teacher by supervised regression (mean squared error, Adam) on states the teacher visits with
exploration noise, before PPO starts; PPO then trains as usual from that initialization. It keeps
the thesis' observation, action space, reward and PPO; only the initial weights differ.

>>> from adherent_lite.envs.policies import PostureReturnPolicy
>>> obs, act = collect_teacher_states(PostureReturnPolicy(10.0), steps=5, seed=0, env_kwargs=dict(pushes=False))
>>> obs.shape, act.shape
((5, 62), (5, 23))
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_count, as_positive, as_rng, int_seed


def collect_teacher_states(teacher, steps: int = 10_000, noise_std: float = 0.3, seed=0,
                           env_kwargs: dict | None = None, progress: bool | None = None):
    """Run ``teacher`` (``predict(obs) -> action``) with N(0, ``noise_std``) action noise; (obs (N, 62), teacher actions (N, 23)).

    The noise makes the teacher visit the states around its own trajectories (falls included), so the
    cloned policy knows what the teacher would do there too.
    """
    from tqdm.auto import tqdm

    from adherent_lite.envs.evaluation import as_policy
    from adherent_lite.envs.push_recovery import PushRecoveryEnv

    steps = as_count(steps, "steps")
    noise_std = as_positive(noise_std, "noise_std", allow_zero=True)
    rng = as_rng(seed)
    act = as_policy(teacher)
    env = PushRecoveryEnv(**(env_kwargs or {}))
    obs_buf, act_buf = np.zeros((steps, 62)), np.zeros((steps, 23))
    try:
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        for k in tqdm(range(steps), desc="teacher states", disable=None if progress is None else not progress, leave=False):
            a = np.asarray(act(obs), dtype=float)
            obs_buf[k], act_buf[k] = obs, a
            obs, _, terminated, truncated, _ = env.step(a + noise_std * rng.standard_normal(a.shape))
            if terminated or truncated:
                obs, _ = env.reset(seed=int(rng.integers(2**31)))
    finally:
        env.close()
    return obs_buf, act_buf


def clone_into_actor(actor, obs, actions, epochs: int = 30, lr: float = 1e-3, batch_size: int = 256, seed=0) -> list[float]:
    """Fit ``actor.mean_net`` (a :class:`~adherent_lite.rl.policies.GaussianPolicy`) to ``actions``; returns the MSE per epoch.

    The log std is left as it is (PPO's initial exploration is a separate choice).
    """
    import torch

    obs = torch.as_tensor(np.asarray(obs, dtype=np.float32))
    target = torch.as_tensor(np.asarray(actions, dtype=np.float32))
    if obs.ndim != 2 or target.ndim != 2 or len(obs) != len(target) or len(obs) == 0:
        raise ValueError(f"obs and actions must be (N, d) arrays with the same N >= 1; got {tuple(obs.shape)}, "
                         f"{tuple(target.shape)}")
    if obs.shape[1] != actor.obs_dim or target.shape[1] != actor.act_dim:
        raise ValueError(f"actor maps {actor.obs_dim} -> {actor.act_dim}; got obs {obs.shape[1]}, actions {target.shape[1]}")
    epochs, batch_size = as_count(epochs, "epochs"), as_count(batch_size, "batch_size")
    gen = torch.Generator().manual_seed(int_seed(seed))
    optimizer = torch.optim.Adam(actor.mean_net.parameters(), lr=as_positive(lr, "lr"))
    losses = []
    for _ in range(epochs):
        order = torch.randperm(len(obs), generator=gen)
        total = 0.0
        for start in range(0, len(obs), batch_size):
            idx = order[start:start + batch_size]
            loss = torch.mean((actor.mean_net(obs[idx]) - target[idx]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(obs))
    return losses
