"""Push-recovery learning on iCub v2.7 (thesis §4): environment, reward kernels, evaluation protocols.

Importing this package registers ``adherent_lite/PushRecovery-v0`` with gymnasium (PyBullet and
pinocchio are imported only when an environment is built)::

    import gymnasium, adherent_lite.envs
    env = gymnasium.make("adherent_lite/PushRecovery-v0")   # observation (62,), action (23,)

* :mod:`adherent_lite.envs.push_recovery` — :class:`PushRecoveryEnv` (§4.1, Fig. 4.1), a thin layer on
  :class:`adherent_lite.sim.ICubSim` (observation, reward, episode logic).
* :mod:`adherent_lite.envs.config` — :class:`PushRecoveryConfig`, the postural s_bar_0, rates.
* :mod:`adherent_lite.envs.pushes` — :class:`Push` and random push schedules (§4.1.3).
* :mod:`adherent_lite.envs.observation` — the 62-D observation of Table 4.1.
* :mod:`adherent_lite.envs.rewards` — RBF kernels (Eqs. 4.1.5-4.1.8) and the 12 terms of Table 4.2.
* :mod:`adherent_lite.envs.evaluation` — the protocols of §4.3.3 (Figs. 4.4-4.6).
* :mod:`adherent_lite.envs.policies` — the policy interface and the shipped-policy loader.
* :mod:`adherent_lite.envs.recording` — episodes as meshcat static-HTML animations.
* :mod:`adherent_lite.envs.training` — PPO training with the Table 4.3 preset (logs, checkpoints, resume).
* :mod:`adherent_lite.envs.curriculum` — an adaptive difficulty curriculum for training (ours).
* :mod:`adherent_lite.envs.plots` — learning curves, reward components, success maps (Figs. 4.2-4.6).
* :mod:`adherent_lite.envs.capture` — LIP capturability of the measured pushes (ours).
* :mod:`adherent_lite.envs.recovery_search` — searching the simulator itself for a recovering motion
  (cross-entropy planning, open loop or receding horizon; ours), on the planar-push protocol of
  :mod:`adherent_lite.envs.push_protocol` (which also replays what it found), and
  :mod:`adherent_lite.envs.recovery_grid` — the same over the planar-push grid, resumable, and
  :mod:`adherent_lite.envs.recovery_demos` — its recoveries as demonstrations for behaviour cloning and
  DAgger (ours), and
  :mod:`adherent_lite.envs.standing_search` — the same search from the start of pushless training
  episodes: can their initial state be survived at all (ours), and
  :mod:`adherent_lite.envs.landing` — where their DCM starts against the feet (ours).
* :mod:`adherent_lite.envs.windup` — the integrated joint references the policy cannot see, and how
  they wind up while the robot stands (ours).
"""

from __future__ import annotations

import importlib

import gymnasium

ENV_ID = "adherent_lite/PushRecovery-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="adherent_lite.envs.push_recovery:PushRecoveryEnv",
                       disable_env_checker=False)

_EXPORTS = {
    "PushRecoveryEnv": "push_recovery", "PushRecoveryConfig": "config", "Push": "pushes",
    "sample_push_schedule": "pushes", "uniform_sphere": "pushes", "PUSH_LINKS": "pushes",
    "postural_configuration": "config",
    "rbf_kernel": "rewards", "rbf_bandwidth": "rewards", "push_recovery_reward": "rewards",
    "TABLE_4_2": "rewards",
    "evaluate_planar_pushes": "evaluation", "evaluate_random_pushes": "evaluation",
    "evaluate_thrown_sphere": "thrown_sphere", "evaluate_standing": "evaluation", "run_episode": "evaluation",
    "StandingResult": "evaluation",
    "PlanarPushResult": "evaluation", "RandomPushResult": "evaluation", "ThrownSphereResult": "thrown_sphere",
    "consecutive_withstood": "evaluation",
    "load_pretrained_push_policy": "policies", "ZeroPolicy": "policies", "PushPolicy": "policies",
    "PostureReturnPolicy": "policies", "GaussianActionNoise": "policies",
    "save_push_policy": "policies", "export_ppo": "policies", "load_push_policy": "policies",
    "as_policy": "evaluation", "record_episode": "recording", "EpisodeRecording": "recording",
    "train_push_recovery": "training", "export_checkpoint": "training", "Curriculum": "curriculum",
    "dcm_excursion": "capture", "DcmExcursion": "capture", "lip_dcm_jump": "capture",
    "polygon_signed_distance": "capture", "capturable_excursion": "capture", "hip_swing_time": "capture",
    "EnvSnapshot": "push_recovery", "CEMSettings": "recovery_search", "search_recovery": "recovery_search",
    "receding_horizon_recovery": "recovery_search", "searched_recovery_grid": "recovery_grid",
    "load_searched_recoveries": "recovery_grid", "record_recovery_demos": "recovery_demos",
    "load_recovery_demos": "recovery_demos", "clone_recovery_policy": "recovery_demos", "RecoveryDemos": "recovery_demos",
    "receding_horizon_standing": "standing_search", "searched_standing": "standing_search",
    "load_searched_standing": "standing_search",
    "initial_excursions": "landing", "landing_table": "landing", "LandingTable": "landing",
    "success_by_excursion": "landing", "load_landing_table": "landing", "save_landing_table": "landing",
    "ReferenceGaps": "windup", "reference_gaps": "windup", "steady_command_gaps": "windup",
}

__all__ = ["ENV_ID", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        module = importlib.import_module(f"adherent_lite.envs.{_EXPORTS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'adherent_lite.envs' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
