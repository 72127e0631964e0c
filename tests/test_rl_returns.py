"""Returns (Eqs. 2.2.3-2.2.6, 2.2.13) and GAE against straightforward loop references."""

import numpy as np
import pytest

from adherent_lite.rl import episode_return, gae, returns_to_go


def test_episode_return_is_the_direct_sum():
    rng = np.random.default_rng(0)
    r = rng.normal(size=30)
    for gamma in (0.0, 0.5, 0.95, 1.0):
        expected = sum(gamma**t * r[t] for t in range(r.size))
        assert episode_return(r, gamma) == pytest.approx(expected, abs=1e-12)
    assert episode_return(r, 1.0) == pytest.approx(r.sum())  # Eq. (2.2.3) at t = 0


def test_recursive_returns_match_direct_sums():
    rng = np.random.default_rng(1)
    r = rng.normal(size=25)
    gamma, boot = 0.9, 3.0
    G = returns_to_go(r, gamma, bootstrap=boot)
    for t in range(r.size):
        direct = sum(gamma**k * r[t + k] for k in range(r.size - t)) + gamma ** (r.size - t) * boot
        assert G[t] == pytest.approx(direct, abs=1e-12)
    assert returns_to_go(r, gamma)[0] == pytest.approx(episode_return(r, gamma), abs=1e-12)
    # batched over environments (time on axis 0)
    R = rng.normal(size=(10, 3))
    G2 = returns_to_go(R, 0.8, bootstrap=np.array([1.0, 2.0, 3.0]))
    for i in range(3):
        np.testing.assert_allclose(G2[:, i], returns_to_go(R[:, i], 0.8, bootstrap=i + 1.0), atol=1e-12)


def gae_reference(rewards, values, last_value, terminated, truncated, gamma, lam, final_values):
    """GAE written as the explicit sum A_t = sum_l (gamma lam)^l delta_{t+l} over the rest of the episode."""
    T, n = rewards.shape
    adv = np.zeros((T, n))
    for i in range(n):
        delta = np.zeros(T)
        for t in range(T):
            if terminated[t, i]:
                v_next = 0.0
            elif truncated[t, i]:
                v_next = final_values[t, i]
            elif t == T - 1:
                v_next = last_value[i]
            else:
                v_next = values[t + 1, i]
            delta[t] = rewards[t, i] + gamma * v_next - values[t, i]
        for t in range(T):
            total, k = 0.0, t
            while True:
                total += (gamma * lam) ** (k - t) * delta[k]
                if terminated[k, i] or truncated[k, i] or k == T - 1:
                    break
                k += 1
            adv[t, i] = total
    return adv


@pytest.mark.parametrize("gamma,lam", [(0.99, 0.95), (0.95, 1.0), (0.9, 0.0), (1.0, 1.0)])
def test_gae_matches_loop_reference_with_terminations_and_truncations(gamma, lam):
    rng = np.random.default_rng(2)
    T, n = 60, 4
    rewards = rng.normal(size=(T, n))
    values = rng.normal(size=(T, n))
    last_value = rng.normal(size=n)
    final_values = rng.normal(size=(T, n))
    terminated = rng.random((T, n)) < 0.05
    truncated = (rng.random((T, n)) < 0.05) & ~terminated
    assert terminated.any() and truncated.any()
    adv, ret = gae(rewards, values, last_value, terminated, truncated, gamma, lam, final_values=final_values)
    ref = gae_reference(rewards, values, last_value, terminated, truncated, gamma, lam, final_values)
    np.testing.assert_allclose(adv, ref, atol=1e-10)
    np.testing.assert_allclose(ret, ref + values, atol=1e-10)


def test_gae_lambda_one_is_monte_carlo_return_minus_value():
    rng = np.random.default_rng(3)
    T = 40
    r, v = rng.normal(size=T), rng.normal(size=T)
    term = np.zeros(T, bool)
    term[[9, 25]] = True
    adv, ret = gae(r, v, 7.0, term, np.zeros(T, bool), gamma=0.9, lam=1.0)
    segments = [(0, 10, 0.0), (10, 26, 0.0), (26, T, 7.0)]  # (start, stop, bootstrap after the segment)
    for a, b, boot in segments:
        np.testing.assert_allclose(ret[a:b], returns_to_go(r[a:b], 0.9, bootstrap=boot), atol=1e-12)


def test_gae_lambda_zero_is_td_error():
    r, v = np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.1, 0.2])
    adv, _ = gae(r, v, 4.0, [False] * 3, [False] * 3, gamma=0.5, lam=0.0)
    np.testing.assert_allclose(adv, [1.0 + 0.5 * 0.1 - 0.5, 2.0 + 0.5 * 0.2 - 0.1, 3.0 + 0.5 * 4.0 - 0.2])


def test_truncation_bootstraps_and_termination_does_not():
    r, v = np.array([1.0, 1.0]), np.array([0.0, 0.0])
    adv_term, _ = gae(r, v, 10.0, [False, True], [False, False], gamma=0.5, lam=1.0)
    adv_trunc, _ = gae(r, v, 10.0, [False, False], [False, True], gamma=0.5, lam=1.0)
    np.testing.assert_allclose(adv_term, [1.5, 1.0])  # terminal state has value 0
    np.testing.assert_allclose(adv_trunc, [1.0 + 0.5 * 6.0, 1.0 + 0.5 * 10.0])  # bootstrap from V = 10
    # both flags: termination wins
    adv_both, _ = gae(r, v, 10.0, [False, True], [False, True], gamma=0.5, lam=1.0)
    np.testing.assert_allclose(adv_both, adv_term)


def test_mid_rollout_truncation_uses_final_values_not_the_next_episode():
    # rows 0-1: episode A truncated after row 1 (its final obs has V = 100); rows 2-3: episode B
    r = np.ones(4)
    v = np.array([0.0, 0.0, -50.0, 0.0])  # row 2 is the first observation of B
    fv = np.array([np.nan, 100.0, np.nan, np.nan])  # only read where truncated
    adv, _ = gae(r, v, 0.0, [False] * 4, [False, True, False, False], gamma=1.0, lam=1.0, final_values=fv)
    np.testing.assert_allclose(adv[:2], [102.0, 101.0])
    np.testing.assert_allclose(adv[2:], [52.0, 1.0])


def test_gae_one_env_layouts_agree():
    rng = np.random.default_rng(4)
    r, v = rng.normal(size=20), rng.normal(size=20)
    term = rng.random(20) < 0.2
    a1, r1 = gae(r, v, 0.3, term, np.zeros(20, bool))
    a2, r2 = gae(r[:, None], v[:, None], [0.3], term[:, None], np.zeros((20, 1), bool))
    np.testing.assert_allclose(a1, a2[:, 0])
    np.testing.assert_allclose(r1, r2[:, 0])


def test_gae_rejects_bad_inputs():
    r, v, f = np.zeros(3), np.zeros(3), np.zeros(3, bool)
    with pytest.raises(ValueError, match="values must have the shape"):
        gae(r, np.zeros(4), 0.0, f, f)
    with pytest.raises(ValueError, match="last_value"):
        gae(r[:, None], v[:, None], np.zeros(2), f[:, None], f[:, None])
    with pytest.raises(ValueError, match="rewards must be finite"):
        gae([0.0, np.nan, 0.0], v, 0.0, f, f)
    with pytest.raises(ValueError, match="terminated must contain only 0/1"):
        gae(r, v, 0.0, [0, 2, 0], f)
    with pytest.raises(ValueError, match="truncated must have shape"):
        gae(r, v, 0.0, f, np.zeros(2, bool))
    with pytest.raises(ValueError, match="gamma must be <= 1"):
        gae(r, v, 0.0, f, f, gamma=1.5)
    with pytest.raises(ValueError, match="lam must be >= 0"):
        gae(r, v, 0.0, f, f, lam=-0.1)
    with pytest.raises(ValueError, match="pass final_values"):
        gae(r, v, 0.0, f, [False, True, False])
    with pytest.raises(ValueError, match="final_values must have the shape"):
        gae(r, v, 0.0, f, [False, True, False], final_values=np.zeros(2))
    with pytest.raises(ValueError, match="final_values \\(where truncated\\) must be finite"):
        gae(r, v, 0.0, f, [False, True, False], final_values=[0.0, np.nan, 0.0])
    with pytest.raises(TypeError, match="rewards must be a real numeric array"):
        gae(["a", "b", "c"], v, 0.0, f, f)
    with pytest.raises(ValueError, match="at least one step"):
        gae(np.zeros(0), np.zeros(0), 0.0, np.zeros(0, bool), np.zeros(0, bool))
    with pytest.raises(ValueError, match="rewards must have 1 or 2"):
        returns_to_go(np.zeros((2, 2, 2)))
