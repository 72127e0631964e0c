"""Finite Markov decision processes solved exactly and by sampling (thesis §2.2.2).

Taught in ``book/05_policy_gradients_ppo.ipynb``.

An MDP ``<S, A, P, R, rho_0, gamma>`` with finitely many states and actions is stored as arrays:
``P[s, a, s'] = P(s' | s, a)`` (Eq. 2.2.1) and ``R[s, a, s'] = R(s, a, s')`` (Eq. 2.2.2).
A stochastic policy is a row-stochastic array ``pi[s, a] = pi(a | s)`` (Eq. 2.2.7).

* :func:`policy_evaluation` solves the Bellman expectation equation for V^pi (Eq. 2.2.19d) as the
  linear system ``(I - gamma P_pi) V = r_pi``; :func:`action_values` gives Q from V (Eq. 2.2.20d)
  and :func:`advantages` A = Q - V (Eq. 2.2.16).
* :func:`value_iteration` iterates the Bellman optimality operator (Eq. 2.2.21) to V*, Q*
  (Eq. 2.2.22) and a greedy optimal policy.
* :func:`monte_carlo_values` estimates V^pi(s) = E[G | s_0 = s] (Eq. 2.2.14) by averaging sampled
  returns (Eq. 2.2.13), the model-free counterpart of the exact solution; :func:`sample_episode`
  is the agent-environment loop of Fig. 2.5 on such an MDP.
* :func:`~adherent_lite.rl.gridworld_mdp.gridworld` builds the chapter's toy problem: a grid with
  walls, slippery moves, a goal and traps.

Terminal states (Eq. 2.2.12) are absorbing with zero reward; their value is 0.

Peer equivalent: the dynamic-programming examples of Sutton & Barto (2018), ch. 3-4; OpenAI Gym's
``FrozenLake`` exposes the same ``P`` as nested lists.

>>> mdp = FiniteMDP(P=[[[1.0]]], R=[[[1.0]]], gamma=0.9)   # one state, reward 1 forever
>>> policy_evaluation(mdp, [[1.0]]).round(6)
array([10.])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng


@dataclass(frozen=True)
class FiniteMDP:
    """A finite MDP ``<S, A, P, R, rho_0, gamma>`` (thesis §2.2.2).

    ``P``: (S, A, S) transition probabilities, rows summing to 1. ``R``: (S, A, S) rewards
    R(s, a, s'), or (S, A) for rewards that do not depend on s'. ``gamma`` in [0, 1].
    ``rho0``: (S,) initial-state distribution (default uniform over non-terminal states).
    ``terminal``: (S,) booleans; terminal states must be absorbing with zero reward.
    """

    P: np.ndarray
    R: np.ndarray
    gamma: float
    rho0: np.ndarray | None = None
    terminal: np.ndarray | None = None

    def __post_init__(self):
        P = as_finite_array(self.P, "P", ndim=(3,))
        S, A, S2 = P.shape
        if S2 != S or S == 0 or A == 0:
            raise ValueError(f"P must have shape (S, A, S) with S, A >= 1; got {P.shape}")
        if np.any(P < 0) or not np.allclose(P.sum(axis=2), 1.0, atol=1e-9):
            raise ValueError("P must hold probabilities: P[s, a, :] >= 0 and summing to 1 for every (s, a)")
        R = as_finite_array(self.R, "R", ndim=(2, 3))
        if R.shape == (S, A):
            R = np.repeat(R[:, :, None], S, axis=2)
        if R.shape != (S, A, S):
            raise ValueError(f"R must have shape (S, A, S) = {(S, A, S)} or (S, A); got {R.shape}")
        gamma = as_real(self.gamma, "gamma", 0.0, 1.0)
        terminal = np.zeros(S, bool) if self.terminal is None else np.asarray(self.terminal, bool)
        if terminal.shape != (S,):
            raise ValueError(f"terminal must have shape ({S},); got {terminal.shape}")
        for s in np.flatnonzero(terminal):
            if not np.allclose(P[s, :, s], 1.0) or np.any(R[s] != 0.0):
                raise ValueError(f"terminal state {s} must be absorbing (P[s, a, s] = 1) with zero reward")
        if self.rho0 is None:
            if terminal.all():
                raise ValueError("every state is terminal; give at least one non-terminal state")
            rho0 = (~terminal) / (~terminal).sum()
        else:
            rho0 = as_finite_array(self.rho0, "rho0", ndim=(1,))
            if rho0.shape != (S,) or np.any(rho0 < 0) or not np.isclose(rho0.sum(), 1.0):
                raise ValueError(f"rho0 must be a probability vector of length {S}")
        for name, value in (("P", P), ("R", R), ("gamma", gamma), ("rho0", rho0), ("terminal", terminal)):
            object.__setattr__(self, name, value)

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    def expected_reward(self) -> np.ndarray:
        """r(s, a) = sum_s' P(s'|s, a) R(s, a, s'), shape (S, A)."""
        return np.einsum("ijk,ijk->ij", self.P, self.R)


def _check_mdp(mdp) -> FiniteMDP:
    if not isinstance(mdp, FiniteMDP):
        raise TypeError(f"mdp must be a FiniteMDP; got {type(mdp).__name__}")
    return mdp


def _check_policy(mdp: FiniteMDP, pi) -> np.ndarray:
    pi = as_finite_array(pi, "pi", ndim=(2,))
    if pi.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"pi must have shape (S, A) = {(mdp.n_states, mdp.n_actions)}; got {pi.shape}")
    if np.any(pi < 0) or not np.allclose(pi.sum(axis=1), 1.0, atol=1e-9):
        raise ValueError("pi must hold probabilities: pi[s, :] >= 0 and summing to 1 for every state")
    return pi


def uniform_policy(mdp: FiniteMDP) -> np.ndarray:
    """The policy choosing every action with equal probability, shape (S, A)."""
    mdp = _check_mdp(mdp)
    return np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)


def greedy_policy(Q) -> np.ndarray:
    """The deterministic policy picking argmax_a Q(s, a) (first action on ties), as one-hot rows (S, A)."""
    Q = as_finite_array(Q, "Q", ndim=(2,))
    pi = np.zeros_like(Q)
    pi[np.arange(Q.shape[0]), np.argmax(Q, axis=1)] = 1.0
    return pi


def policy_evaluation(mdp: FiniteMDP, pi) -> np.ndarray:
    """V^pi exactly: the solution of the Bellman expectation equation (thesis Eq. 2.2.19d).

    Eq. (2.2.19d) written for all states at once is linear in V:
    ``V = r_pi + gamma P_pi V`` with ``P_pi[s, s'] = sum_a pi(a|s) P(s'|s, a)`` and
    ``r_pi[s] = sum_a pi(a|s) sum_s' P(s'|s, a) R(s, a, s')``, so ``V = (I - gamma P_pi)^-1 r_pi``.
    Terminal states are fixed to V = 0 and removed from the system, which keeps it solvable for
    ``gamma = 1`` (episodic tasks) whenever the policy reaches a terminal state; otherwise a
    ValueError says the returns are unbounded.
    """
    mdp = _check_mdp(mdp)
    pi = _check_policy(mdp, pi)
    P_pi = np.einsum("sa,sat->st", pi, mdp.P)
    r_pi = np.einsum("sa,sa->s", pi, mdp.expected_reward())
    live = ~mdp.terminal
    M = np.eye(live.sum()) - mdp.gamma * P_pi[np.ix_(live, live)]
    V = np.zeros(mdp.n_states)
    try:
        V[live] = np.linalg.solve(M, r_pi[live])
    except np.linalg.LinAlgError:
        raise ValueError(
            "I - gamma P_pi is singular: with gamma = 1 the policy must reach a terminal state from every state"
        ) from None
    if np.linalg.cond(M) > 1e12:
        raise ValueError("I - gamma P_pi is ill-conditioned: with gamma = 1 the policy must reach a terminal state")
    return V


def action_values(mdp: FiniteMDP, V) -> np.ndarray:
    """Q(s, a) = sum_s' P(s'|s, a) [R(s, a, s') + gamma V(s')] (Eqs. 2.2.20d and 2.2.22), shape (S, A)."""
    mdp = _check_mdp(mdp)
    V = as_finite_array(V, "V", ndim=(1,))
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V must have shape ({mdp.n_states},); got {V.shape}")
    return np.einsum("sat,sat->sa", mdp.P, mdp.R + mdp.gamma * V[None, None, :])


def advantages(mdp: FiniteMDP, pi) -> np.ndarray:
    """A^pi(s, a) = Q^pi(s, a) - V^pi(s) (Eq. 2.2.16), shape (S, A); sum_a pi(a|s) A(s, a) = 0."""
    V = policy_evaluation(mdp, pi)
    return action_values(mdp, V) - V[:, None]


@dataclass
class ValueIterationResult:
    """V*, Q*, a greedy optimal policy and the sup-norm change of V at every sweep."""

    V: np.ndarray
    Q: np.ndarray
    policy: np.ndarray
    n_iter: int
    residuals: np.ndarray


def value_iteration(mdp: FiniteMDP, tol: float = 1e-10, max_iter: int = 100_000, V0=None) -> ValueIterationResult:
    """Solve the Bellman optimality equation (thesis Eq. 2.2.21) by fixed-point iteration.

    Repeats ``V <- max_a sum_s' P(s'|s, a) [R + gamma V(s')]`` until the sup-norm change is below
    ``tol`` (a gamma-contraction for gamma < 1). Returns V*, Q* (Eq. 2.2.22) and the greedy policy,
    which is optimal (§2.2.2: acting greedily on Q* is optimal). Raises RuntimeError if
    ``max_iter`` sweeps do not converge.
    """
    mdp = _check_mdp(mdp)
    tol = as_real(tol, "tol", 0.0, low_open=True)
    max_iter = as_count(max_iter, "max_iter")
    V = np.zeros(mdp.n_states) if V0 is None else as_finite_array(V0, "V0", ndim=(1,)).copy()
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V0 must have shape ({mdp.n_states},); got {V.shape}")
    V[mdp.terminal] = 0.0
    residuals = []
    for k in range(1, max_iter + 1):
        V_new = action_values(mdp, V).max(axis=1)
        V_new[mdp.terminal] = 0.0
        residuals.append(float(np.abs(V_new - V).max()))
        V = V_new
        if residuals[-1] < tol:
            Q = action_values(mdp, V)
            return ValueIterationResult(V=V, Q=Q, policy=greedy_policy(Q), n_iter=k, residuals=np.array(residuals))
    raise RuntimeError(f"value iteration did not reach tol={tol} in {max_iter} sweeps (last change {residuals[-1]:.3g})")


def _sample_rows(probs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One index per row of a (N, K) array of probabilities, by inverse-CDF sampling."""
    cdf = np.cumsum(probs, axis=1)
    u = rng.random(probs.shape[0])[:, None] * cdf[:, -1:]
    return np.minimum((u >= cdf).sum(axis=1), probs.shape[1] - 1)


@dataclass
class Episode:
    """One trajectory (Eq. 2.2.12): states s_0..s_T, actions a_0..a_{T-1}, rewards r_0..r_{T-1}."""

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool


def sample_episode(mdp: FiniteMDP, pi, seed=None, s0: int | None = None, max_steps: int = 1000) -> Episode:
    """Run the agent-environment loop (Fig. 2.5) on ``mdp`` with policy ``pi`` for one episode.

    s_0 ~ rho_0 (Eq. 2.2.11) unless ``s0`` is given, a_t ~ pi(.|s_t) (Eq. 2.2.7),
    s_{t+1} ~ P(.|s_t, a_t) (Eq. 2.2.1), r_t = R(s_t, a_t, s_{t+1}) (Eq. 2.2.2); stops in a terminal
    state or after ``max_steps`` steps (then ``terminated`` is False: the episode was truncated).
    """
    mdp = _check_mdp(mdp)
    pi = _check_policy(mdp, pi)
    rng = as_rng(seed)
    max_steps = as_count(max_steps, "max_steps")
    s = int(_sample_rows(mdp.rho0[None], rng)[0]) if s0 is None else _check_state(mdp, s0)
    states, actions, rewards = [s], [], []
    while not mdp.terminal[s] and len(actions) < max_steps:
        a = int(_sample_rows(pi[s][None], rng)[0])
        s_next = int(_sample_rows(mdp.P[s, a][None], rng)[0])
        actions.append(a)
        rewards.append(mdp.R[s, a, s_next])
        states.append(s_next)
        s = s_next
    return Episode(np.array(states), np.array(actions, int), np.array(rewards, float), bool(mdp.terminal[s]))


def _check_state(mdp: FiniteMDP, s) -> int:
    s = as_count(s, "s0", minimum=0)
    if s >= mdp.n_states:
        raise ValueError(f"s0 must be a state index in [0, {mdp.n_states}); got {s}")
    return s


@dataclass
class MonteCarloEstimate:
    """Per-state sample mean of the return and its standard error."""

    V: np.ndarray
    stderr: np.ndarray
    n_episodes: int


def monte_carlo_values(mdp: FiniteMDP, pi, n_episodes: int = 1000, seed=None, max_steps: int = 500) -> MonteCarloEstimate:
    """Estimate V^pi(s) = E_pi[G_t | s_t = s] (Eq. 2.2.14) from sampled episodes, no model used.

    From every non-terminal state, ``n_episodes`` episodes are run (all at once, vectorized) and the
    discounted returns G = sum_t gamma^t r_t (Eq. 2.2.13) averaged. Episodes still running after
    ``max_steps`` are cut, which biases the estimate by at most gamma^max_steps max|R| / (1 - gamma).
    Uses the model only to *simulate* (as an environment would), never to compute expectations.
    """
    mdp = _check_mdp(mdp)
    pi = _check_policy(mdp, pi)
    n_episodes = as_count(n_episodes, "n_episodes", minimum=2)
    max_steps = as_count(max_steps, "max_steps")
    rng = as_rng(seed)
    starts = np.flatnonzero(~mdp.terminal)
    s = np.repeat(starts, n_episodes)
    G = np.zeros(s.size)
    discount = np.ones(s.size)
    for _ in range(max_steps):
        live = ~mdp.terminal[s]
        if not live.any():
            break
        idx = np.flatnonzero(live)
        a = _sample_rows(pi[s[idx]], rng)
        s_next = _sample_rows(mdp.P[s[idx], a], rng)
        G[idx] += discount[idx] * mdp.R[s[idx], a, s_next]
        discount[idx] *= mdp.gamma
        s[idx] = s_next
    G = G.reshape(starts.size, n_episodes)
    V = np.zeros(mdp.n_states)
    se = np.zeros(mdp.n_states)
    V[starts] = G.mean(axis=1)
    se[starts] = G.std(axis=1, ddof=1) / np.sqrt(n_episodes)
    return MonteCarloEstimate(V=V, stderr=se, n_episodes=n_episodes)
