"""Returns and generalized advantage estimation (thesis §2.2.1 and §4.2.2).

Taught in ``book/05_policy_gradients_ppo.ipynb``.

* :func:`episode_return` — the return of a whole trajectory, ``G(tau) = sum_t gamma^t r_t``
  (Eq. 2.2.13; with ``gamma = 1`` the undiscounted episodic return of Eq. 2.2.3, in general the
  unified form of Eq. 2.2.6), summed directly.
* :func:`returns_to_go` — ``G_t`` for every step, by the recursion ``G_t = r_t + gamma G_{t+1}``
  of Eq. 2.2.5 run backwards, optionally bootstrapped from a value estimate past the last reward.
* :func:`gae` — the generalized advantage estimator of Schulman et al. (2016), the advantage
  estimator used with PPO in §4.2.2, telling *terminated* episodes (a terminal state: nothing
  follows, no bootstrap) from *truncated* ones (a time limit cut a continuing task, footnote 4 of
  §2.2.1: the future still has value, so bootstrap from the value of the final observation).

Peer equivalents: ``stable_baselines3.common.buffers.RolloutBuffer.compute_returns_and_advantage``
and ``ray.rllib.evaluation.postprocessing.compute_advantages``.

>>> import numpy as np
>>> episode_return([1.0, 1.0, 1.0], gamma=0.5)
1.75
>>> returns_to_go([1.0, 1.0, 1.0], gamma=0.5)
array([1.75, 1.5 , 1.  ])
>>> adv, ret = gae([1.0, 1.0], [0.0, 0.0], 0.0, [False, True], [False, False], gamma=1.0, lam=1.0)
>>> adv, ret
(array([2., 1.]), array([2., 1.]))
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_finite_array, as_flags, as_real


def episode_return(rewards, gamma: float = 1.0) -> float:
    """The return ``G(tau) = sum_{t=0}^{T-1} gamma^t r_t`` of one trajectory, summed directly.

    Thesis Eq. (2.2.13); ``gamma = 1`` gives the episodic return of Eq. (2.2.3) from t = 0, and the
    form is the unified Eq. (2.2.6). ``rewards`` is a 1-D array of the rewards r_0 ... r_{T-1}
    (the reward of the final, terminal element of Eq. 2.2.12 is zero and is not passed).

    >>> episode_return([0.0, 0.0, 10.0], gamma=0.5)
    2.5
    """
    r = as_finite_array(rewards, "rewards", ndim=(1,))
    g = as_real(gamma, "gamma", 0.0, 1.0)
    return float(np.sum(g ** np.arange(r.size) * r))


def returns_to_go(rewards, gamma: float = 1.0, bootstrap=0.0) -> np.ndarray:
    """``G_t`` for every step t, by the backward recursion ``G_t = r_t + gamma G_{t+1}`` (Eq. 2.2.5).

    ``rewards`` has shape (T,) or (T, n_envs) (time on axis 0); ``bootstrap`` is ``G_T``, the value
    of whatever follows the last reward (0 for an episode that ended in a terminal state; a value
    estimate V(s_T) for a rollout cut short), a scalar or an array of shape (n_envs,).
    ``returns_to_go(r, gamma)[0]`` equals :func:`episode_return` ``(r, gamma)``.

    >>> returns_to_go([1.0, 2.0], gamma=1.0, bootstrap=10.0)
    array([13., 12.])
    """
    r = as_finite_array(rewards, "rewards", ndim=(1, 2))
    g = as_real(gamma, "gamma", 0.0, 1.0)
    if r.shape[0] == 0:
        raise ValueError("rewards must hold at least one step; got an empty array")
    nxt = np.broadcast_to(as_finite_array(bootstrap, "bootstrap"), r.shape[1:]).astype(np.float64)
    out = np.empty_like(r)
    for t in range(r.shape[0] - 1, -1, -1):
        nxt = r[t] + g * nxt
        out[t] = nxt
    return out


def gae(rewards, values, last_value, terminated, truncated, gamma: float = 0.99, lam: float = 0.95,
        final_values=None) -> tuple[np.ndarray, np.ndarray]:
    """Generalized advantage estimates and their lambda-returns over a rollout.

    Array layout (time on axis 0, the layout of a rollout of a ``gymnasium.vector`` env):

    * ``rewards[t]``, ``values[t]``, ``terminated[t]``, ``truncated[t]``: shape (T,) for one
      environment or (T, n_envs). ``values[t] = V(s_t)`` is the value of the observation the action
      of step t was chosen from; ``terminated[t]`` / ``truncated[t]`` are the flags returned by
      ``env.step`` at step t (the episode ended *after* reward t).
    * ``last_value``: V of the observation that follows the last step, shape () or (n_envs,).
      Within an episode row t + 1 follows row t, so ``values[t + 1]`` is the bootstrap of step t.
    * ``final_values`` (optional, same shape as rewards): where ``truncated[t]``, the value
      V(s_final) of the *final observation of the truncated episode*. A vector env that resets
      automatically no longer shows that observation in the next row (row t + 1 is already the
      first observation of a new episode); gymnasium >= 1.0 hands it over in ``info["final_obs"]``
      (``autoreset_mode=SAME_STEP``), and the caller evaluates V on it. Entries where
      ``truncated`` is False are ignored. Without ``final_values``, truncation is only accepted on
      the last row, where ``last_value`` is taken as that value.

    With ``d_t = terminated_t or truncated_t`` and ``V'_t`` the bootstrap value of step t::

        delta_t = r_t + gamma * (1 - terminated_t) * V'_t - V(s_t)
        A_t     = delta_t + gamma * lam * (1 - d_t) * A_{t+1},       A_T = 0
        G^lam_t = A_t + V(s_t)                                         (value-function target)

    so a terminated episode does not bootstrap (its terminal state has value 0, Eq. 2.2.12) while a
    truncated one bootstraps from its final observation; in both cases the sums stop at the episode
    boundary. When both flags are set, termination wins (gymnasium's convention).
    ``lam = 1`` gives the Monte-Carlo advantage ``G_t - V(s_t)`` (the thesis setting of §4.2.2,
    Table 4.3), ``lam = 0`` the one-step TD error.

    Returns ``(advantages, returns)`` as float64 arrays of the shape of ``rewards``.

    >>> import numpy as np
    >>> adv, ret = gae([1.0, 1.0], [0.0, 0.0], 5.0, [False, False], [False, True], gamma=0.5, lam=1.0)
    >>> adv  # the truncated last step bootstraps from last_value = 5
    array([2.75, 3.5 ])
    """
    r = as_finite_array(rewards, "rewards", ndim=(1, 2))
    if r.shape[0] == 0:
        raise ValueError("rewards must hold at least one step; got an empty array")
    v = as_finite_array(values, "values")
    if v.shape != r.shape:
        raise ValueError(f"values must have the shape of rewards {r.shape}; got {v.shape}")
    lv = as_finite_array(last_value, "last_value")
    if lv.shape not in ((), r.shape[1:]):
        raise ValueError(f"last_value must be a scalar or have shape {r.shape[1:]}; got {lv.shape}")
    lv = np.broadcast_to(lv, r.shape[1:])
    term = as_flags(terminated, "terminated", r.shape, like="rewards")
    trunc = as_flags(truncated, "truncated", r.shape, like="rewards") & ~term
    g = as_real(gamma, "gamma", 0.0, 1.0)
    la = as_real(lam, "lam", 0.0, 1.0)

    # bootstrap value of every step: the next row, the last value, or the truncated episode's final value
    nxt = np.concatenate([v[1:], lv[None]], axis=0)
    if final_values is None:
        if trunc[:-1].any():
            t_bad = int(np.argwhere(trunc[:-1])[0][0])
            raise ValueError(
                f"truncated[{t_bad}] is set before the last step, so the value of that episode's final "
                "observation is needed: pass final_values (V of info['final_obs'] where truncated)"
            )
    else:
        if np.shape(final_values) != r.shape:
            raise ValueError(f"final_values must have the shape of rewards {r.shape}; got {np.shape(final_values)}")
        fv = as_finite_array(np.where(trunc, final_values, 0.0), "final_values (where truncated)")
        nxt = np.where(trunc, fv, nxt)

    delta = r + g * np.where(term, 0.0, nxt) - v
    carry = g * la * ~(term | trunc)
    adv = np.empty_like(r)
    running = np.zeros(r.shape[1:])
    for t in range(r.shape[0] - 1, -1, -1):
        running = delta[t] + carry[t] * running
        adv[t] = running
    return adv, adv + v
