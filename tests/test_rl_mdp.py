"""Finite MDPs: exact Bellman solutions vs closed forms, brute force, iteration and Monte Carlo."""

import itertools

import numpy as np
import pytest

from adherent_lite.rl import (
    FiniteMDP,
    action_values,
    advantages,
    episode_return,
    greedy_policy,
    gridworld,
    monte_carlo_values,
    policy_evaluation,
    sample_episode,
    uniform_policy,
    value_iteration,
)


def random_mdp(seed, S=4, A=3, gamma=0.9):
    rng = np.random.default_rng(seed)
    P = rng.random((S, A, S)) ** 3
    P /= P.sum(axis=2, keepdims=True)
    return FiniteMDP(P=P, R=rng.normal(size=(S, A, S)), gamma=gamma)


def test_single_state_geometric_series():
    mdp = FiniteMDP(P=[[[1.0]]], R=[[2.0]], gamma=0.8)
    assert policy_evaluation(mdp, [[1.0]])[0] == pytest.approx(2.0 / (1 - 0.8))


def test_deterministic_chain_closed_form():
    # 0 -> 1 -> 2 -> terminal 3 with rewards 1, 2, 3
    S = 4
    P = np.zeros((S, 1, S))
    R = np.zeros((S, 1, S))
    for s, r in zip(range(3), (1.0, 2.0, 3.0)):
        P[s, 0, s + 1] = 1.0
        R[s, 0, s + 1] = r
    P[3, 0, 3] = 1.0
    for gamma in (0.5, 1.0):  # gamma = 1 is an episodic task: solvable thanks to the terminal state
        mdp = FiniteMDP(P=P, R=R, gamma=gamma, terminal=[False, False, False, True])
        V = policy_evaluation(mdp, np.ones((S, 1)))
        np.testing.assert_allclose(V, [1 + gamma * 2 + gamma**2 * 3, 2 + gamma * 3, 3, 0], atol=1e-12)


def bellman_expectation_by_loops(mdp, pi, sweeps=3000):
    """Iterate Eq. (2.2.19d) written with explicit sums."""
    S, A = mdp.n_states, mdp.n_actions
    V = np.zeros(S)
    for _ in range(sweeps):
        V_new = np.zeros(S)
        for s in range(S):
            for a in range(A):
                for s2 in range(S):
                    V_new[s] += pi[s, a] * mdp.P[s, a, s2] * (mdp.R[s, a, s2] + mdp.gamma * V[s2])
        V = V_new
    return V


def test_policy_evaluation_solves_the_bellman_expectation_equation():
    mdp = random_mdp(0, gamma=0.8)
    rng = np.random.default_rng(1)
    pi = rng.random((4, 3))
    pi /= pi.sum(axis=1, keepdims=True)
    V = policy_evaluation(mdp, pi)
    np.testing.assert_allclose(V, bellman_expectation_by_loops(mdp, pi, sweeps=200), atol=1e-10)
    A = advantages(mdp, pi)  # Eq. (2.2.16): the policy-weighted advantage is zero in every state
    np.testing.assert_allclose((pi * A).sum(axis=1), 0.0, atol=1e-10)


def test_value_iteration_equals_best_deterministic_policy():
    mdp = random_mdp(2)
    res = value_iteration(mdp, tol=1e-12)
    best = np.full(mdp.n_states, -np.inf)
    for choice in itertools.product(range(mdp.n_actions), repeat=mdp.n_states):
        pi = np.eye(mdp.n_actions)[list(choice)]
        best = np.maximum(best, policy_evaluation(mdp, pi))
    np.testing.assert_allclose(res.V, best, atol=1e-9)
    np.testing.assert_allclose(policy_evaluation(mdp, res.policy), res.V, atol=1e-9)
    # Bellman optimality (Eq. 2.2.21) holds at the fixed point, and Q* satisfies Eq. (2.2.22)
    np.testing.assert_allclose(action_values(mdp, res.V).max(axis=1), res.V, atol=1e-10)
    assert np.all(np.diff(res.residuals[5:]) <= 1e-12)  # contraction: the change shrinks


def test_gridworld_optimal_policy_and_episodic_evaluation():
    g = gridworld(slip=0.0, gamma=1.0, step_reward=-0.1, traps=())
    res = value_iteration(g.mdp)
    # deterministic moves, goal reward 1, cost 0.1 per move: V*(s) = 1 - 0.1 * (shortest path length)
    s_far = g.state((3, 0))  # 3 up + 4 right, walls at (1,1),(2,1) do not block the route via the bottom row
    assert res.V[s_far] == pytest.approx(1.0 - 0.1 * 7)
    assert res.V[g.state((0, 4))] == 0.0
    V_uniform = policy_evaluation(g.mdp, uniform_policy(g.mdp))  # gamma = 1 works: the goal is reachable
    assert np.all(V_uniform <= res.V + 1e-9)
    grid = g.as_grid(res.V)
    assert np.isnan(grid[1, 1]) and grid.shape == (4, 5)


def test_monte_carlo_matches_exact_values():
    g = gridworld()
    pi = uniform_policy(g.mdp)
    exact = policy_evaluation(g.mdp, pi)
    mc = monte_carlo_values(g.mdp, pi, n_episodes=2000, seed=0, max_steps=400)
    live = ~g.mdp.terminal
    z = np.abs(mc.V[live] - exact[live]) / mc.stderr[live]
    assert z.max() < 4.5, z
    assert np.all(mc.V[g.mdp.terminal] == 0.0)


def test_sample_episode_follows_the_dynamics_and_is_seeded():
    g = gridworld(start=(3, 0))
    pi = greedy_policy(value_iteration(g.mdp).Q)
    ep = sample_episode(g.mdp, pi, seed=3, max_steps=200)
    assert ep.states[0] == g.state((3, 0)) and ep.terminated and g.mdp.terminal[ep.states[-1]]
    assert len(ep.rewards) == len(ep.actions) == len(ep.states) - 1
    for s, a, s2, r in zip(ep.states[:-1], ep.actions, ep.states[1:], ep.rewards):
        assert g.mdp.P[s, a, s2] > 0 and r == g.mdp.R[s, a, s2]
    ep2 = sample_episode(g.mdp, pi, seed=3, max_steps=200)
    np.testing.assert_array_equal(ep.states, ep2.states)
    assert episode_return(ep.rewards, g.mdp.gamma) == pytest.approx(episode_return(ep2.rewards, g.mdp.gamma))
    cut = sample_episode(g.mdp, uniform_policy(g.mdp), seed=0, s0=g.state((3, 0)), max_steps=1)
    assert len(cut.actions) == 1 and not cut.terminated


def test_mdp_rejects_bad_inputs():
    with pytest.raises(ValueError, match="P must hold probabilities"):
        FiniteMDP(P=[[[0.5, 0.4]], [[1.0, 0.0]]], R=np.zeros((2, 1)), gamma=0.9)
    with pytest.raises(ValueError, match="P must have shape"):
        FiniteMDP(P=np.ones((2, 1, 3)) / 3, R=np.zeros((2, 1)), gamma=0.9)
    with pytest.raises(ValueError, match="R must have shape"):
        FiniteMDP(P=[[[1.0]]], R=np.zeros((2, 2)), gamma=0.9)
    with pytest.raises(ValueError, match="gamma must be <= 1"):
        FiniteMDP(P=[[[1.0]]], R=[[0.0]], gamma=1.2)
    with pytest.raises(ValueError, match="terminal state 0 must be absorbing"):
        FiniteMDP(P=[[[1.0]]], R=[[1.0]], gamma=0.9, terminal=[True])
    mdp = random_mdp(0)
    with pytest.raises(ValueError, match="pi must have shape"):
        policy_evaluation(mdp, np.ones((4, 2)) / 2)
    with pytest.raises(ValueError, match="pi must hold probabilities"):
        policy_evaluation(mdp, np.ones((4, 3)))
    with pytest.raises(TypeError, match="mdp must be a FiniteMDP"):
        policy_evaluation("gridworld", np.ones((4, 3)) / 3)
    with pytest.raises(ValueError, match="singular|ill-conditioned"):
        policy_evaluation(FiniteMDP(P=[[[1.0]]], R=[[1.0]], gamma=1.0), [[1.0]])
    with pytest.raises(ValueError, match="goal cell"):
        gridworld(goal=(1, 1))
    with pytest.raises(ValueError, match="s0 must be a state index"):
        sample_episode(mdp, uniform_policy(mdp), s0=10)
    with pytest.raises(RuntimeError, match="did not reach"):
        value_iteration(mdp, max_iter=2)
