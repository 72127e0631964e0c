"""Reinforcement learning for the book (thesis §2.2) and for push recovery (thesis §4.2).

Taught in ``book/05_policy_gradients_ppo.ipynb``; the push-recovery training of
``book/06_push_recovery.ipynb`` runs its :class:`PPO`. Modules: :mod:`~adherent_lite.rl.returns`
(returns, GAE), :mod:`~adherent_lite.rl.mdp` (finite MDPs: exact Bellman solutions, Monte Carlo),
:mod:`~adherent_lite.rl.gridworld_mdp` (the chapter's toy MDP), :mod:`~adherent_lite.rl.policies`
(Gaussian policy, value network), :mod:`~adherent_lite.rl.losses` (REINFORCE to PPO objectives,
adaptive KL), :mod:`~adherent_lite.rl.ppo` (the PPO update and training loop), with beside it
:mod:`~adherent_lite.rl.config` (hyperparameters, presets), :mod:`~adherent_lite.rl.rollout` (vector
environments, batches, episode statistics), :mod:`~adherent_lite.rl.exploration` (colored exploration noise), :mod:`~adherent_lite.rl.ray_rollout` (the same on Ray
actors of a cluster; connecting in :mod:`~adherent_lite.rl.cluster`, optional extra ``[cluster]``) and
:mod:`~adherent_lite.rl.checkpoint` (CSV logs, checkpoints); :mod:`~adherent_lite.rl.experiments` runs
the chapter's Pendulum curves.
Importing this package imports torch.

>>> from adherent_lite.rl import PPO, gae
>>> sorted(PPO.PRESETS)
['pendulum', 'thesis_push_recovery']
"""

from adherent_lite.rl.losses import (
    approx_kl,
    clip_fraction,
    clipped_kl_objective,
    clipped_surrogate_objective,
    explained_variance,
    gaussian_kl,
    kl_penalty_objective,
    likelihood_ratio,
    policy_gradient_objective,
    reinforce_objective,
    score_function_gradient,
    surrogate_objective,
    update_kl_coef,
    value_loss,
)
from adherent_lite.rl.gridworld_mdp import GridWorld, gridworld
from adherent_lite.rl.mdp import (
    FiniteMDP,
    action_values,
    advantages,
    greedy_policy,
    monte_carlo_values,
    policy_evaluation,
    sample_episode,
    uniform_policy,
    value_iteration,
)
from adherent_lite.rl.policies import GaussianPolicy, RunningMeanStd, ValueNet, gaussian_log_prob, mlp, to_env_action
from adherent_lite.rl.ppo import DEFAULTS, OBJECTIVES, PPO, PRESETS, REWARD_TERMS_KEY
from adherent_lite.rl.returns import episode_return, gae, returns_to_go

__all__ = [
    "PPO", "DEFAULTS", "PRESETS", "OBJECTIVES", "REWARD_TERMS_KEY",
    "gae", "episode_return", "returns_to_go",
    "FiniteMDP", "GridWorld", "gridworld", "policy_evaluation", "action_values", "advantages",
    "value_iteration", "monte_carlo_values", "sample_episode", "uniform_policy", "greedy_policy",
    "GaussianPolicy", "ValueNet", "RunningMeanStd", "mlp", "gaussian_log_prob", "to_env_action",
    "score_function_gradient", "reinforce_objective", "policy_gradient_objective", "likelihood_ratio", "surrogate_objective",
    "clipped_surrogate_objective", "gaussian_kl", "kl_penalty_objective", "clipped_kl_objective",
    "update_kl_coef", "value_loss", "approx_kl", "clip_fraction", "explained_variance",
]
