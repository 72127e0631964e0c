"""Train the push-recovery policy with this project's PPO (thesis §4.2.2, Table 4.3).

:func:`train_push_recovery` runs ``adherent_lite.rl.PPO`` with the ``thesis_push_recovery`` preset
(clip 0.3, gamma 0.95, lambda 1, lr 1e-4, batch 10 000, minibatch 512, 32 epochs, separate 512-128
ReLU actor and critic, clipped surrogate plus adaptive KL penalty) on ``n_envs`` copies of
:class:`~adherent_lite.envs.PushRecoveryEnv`, one process each (``gymnasium.vector.AsyncVectorEnv``;
the thesis used 32 workers), or, with ``ray_address``, on ``n_workers`` Ray actors of a cluster
(:mod:`adherent_lite.rl.ray_rollout`; same logs and checkpoints, and a run may be resumed on the
other backend). It writes into ``out_dir``:

* ``progress.csv`` — one row per PPO iteration (returns, episode lengths, losses, the per-term reward
  sums ``reward_terms/<name>`` of Fig. 4.3), rewritten after every iteration;
* ``checkpoint.pt`` — the full trainer state every ``checkpoint_every`` iterations; with
  ``resume=True`` training continues from it up to ``total_timesteps``;
* ``push_recovery_policy.pt`` (+ ``push_recovery_policy_obs.npz`` if observations are normalized) —
  the actor in the format of :mod:`adherent_lite.envs.policies`, what
  :func:`~adherent_lite.envs.load_pretrained_push_policy` reads (copy it to ``data/`` to ship it);
* ``train_info.json`` — steps, wall time, seed, settings.

The thesis trained 20 million agent steps per run (about two days on 32 workers).

:func:`export_checkpoint` turns a (possibly still growing) run's ``checkpoint.pt`` into the same set
of files without building any environment, e.g. to ship a partially trained policy in
``data/push_recovery/`` (the folder :func:`~adherent_lite.envs.load_pretrained_push_policy` reads).
"""

from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path

from adherent_lite.budget import THESIS_TIMESTEPS
from adherent_lite.checks import as_real
from adherent_lite.envs.curriculum import Curriculum, target_config
from adherent_lite.envs.policies import POLICY_FILE, export_ppo, load_push_policy, save_push_policy
from adherent_lite.envs.push_recovery import PushRecoveryEnv

CHECKPOINT_FILE = "checkpoint.pt"
LOG_FILE = "progress.csv"
INFO_FILE = "train_info.json"


def make_env_fn(**env_kwargs):
    """A picklable zero-argument constructor of :class:`PushRecoveryEnv` (for vector environments)."""
    return functools.partial(PushRecoveryEnv, **env_kwargs)


def train_push_recovery(out_dir, total_timesteps: int = THESIS_TIMESTEPS, n_envs: int | None = None, seed: int = 0,
                        resume: bool = False, env_kwargs: dict | None = None, checkpoint_every: int = 10,
                        progress: bool | None = None, curriculum: Curriculum | bool | None = None,
                        warm_start: dict | None = None, ray_address: str | None = None, n_workers: int | None = None,
                        exploration_std: float | None = None, **ppo_overrides):
    """Train (or, with ``resume=True``, continue training) a push-recovery policy; returns the PPO.

    ``n_envs`` defaults to the number of CPU cores; ``ppo_overrides`` change preset hyperparameters
    (e.g. ``batch_size`` for a short demonstration run). ``curriculum``: a
    :class:`~adherent_lite.envs.curriculum.Curriculum` (``True``: the default one, aimed at
    ``env_kwargs``); a resumed run takes its level from the log. ``warm_start`` (ours, a fresh run
    only): behaviour-clone the actor onto a :class:`~adherent_lite.envs.policies.PostureReturnPolicy`
    before PPO (:mod:`adherent_lite.envs.warm_start`), a dict with ``gain`` (default 10 /s),
    ``steps`` (10 000 teacher states), ``noise_std`` (0.3 rad/s), ``epochs`` (30). The caller closes
    the returned PPO. ``ray_address`` (``"local"``, ``"auto"``, ``"ray://HOST:PORT"``, ``"HOST:PORT"``;
    see :mod:`adherent_lite.rl.cluster`): collect on ``n_workers`` Ray actors (default for ``"local"``:
    the CPU count; required for a cluster), ``n_envs`` then counts all their envs (default: one per
    worker).
    """
    from adherent_lite.rl import PPO

    backend = None
    if ray_address is not None:
        from adherent_lite.rl.ray_rollout import ray_backend

        if n_workers is None and ray_address != "local":
            raise ValueError(f"n_workers is required with the Ray cluster at {ray_address!r}")
        n_workers = n_workers or os.cpu_count() or 1
        backend = ray_backend(n_workers, ray_address)
        n_envs = n_envs or n_workers
    elif n_workers is not None:
        raise ValueError("n_workers needs ray_address (the rollout workers are Ray actors)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_envs = int(n_envs or os.cpu_count() or 1)
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1; got {n_envs}")
    if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, int) or total_timesteps < 1:
        raise ValueError(f"total_timesteps must be a positive integer; got {total_timesteps!r}")
    if curriculum is True:
        curriculum = Curriculum(target=target_config(env_kwargs))
    elif curriculum not in (None, False) and not isinstance(curriculum, Curriculum):
        raise TypeError(f"curriculum must be a Curriculum, True or None; got {type(curriculum).__name__}")
    if exploration_std is not None:
        exploration_std = as_real(exploration_std, "exploration_std", 0.0, low_open=True)
    if warm_start is not None and not isinstance(warm_start, dict):
        raise TypeError(f"warm_start must be a dict of options or None; got {type(warm_start).__name__}")
    warm_info = None
    env_fn = make_env_fn(**(env_kwargs or {}))
    vector = {"n_envs": n_envs, "vectorization": "async" if n_envs > 1 and backend is None else "sync"}
    checkpoint = out / CHECKPOINT_FILE
    if resume:
        if not checkpoint.exists():
            raise FileNotFoundError(f"resume=True but there is no checkpoint at {checkpoint}")
        ppo = PPO.load(checkpoint, env_fn, backend=backend, **vector, **ppo_overrides)
    else:
        ppo = PPO.from_preset("thesis_push_recovery", env_fn, seed=seed, backend=backend, **{**vector, **ppo_overrides})
        if warm_start is not None:
            warm_info = _warm_start(ppo, warm_start, env_kwargs, seed, progress)
    if exploration_std is not None:
        ppo.policy.set_std(exploration_std)
    if curriculum:
        curriculum.restore(ppo.history)
        curriculum.apply(ppo)
    start_steps, t0 = ppo.num_timesteps, time.perf_counter()
    try:
        ppo.learn(total_timesteps, log_csv=out / LOG_FILE, checkpoint_path=checkpoint,
                  checkpoint_every=checkpoint_every, progress=progress, callback=curriculum or None)
    except BaseException:
        ppo.close()
        raise
    wall = time.perf_counter() - t0
    info = {"total_timesteps": ppo.num_timesteps, "timesteps_this_run": ppo.num_timesteps - start_steps,
            "wall_time_s_this_run": wall, "seed": ppo.seed, "n_envs": n_envs, "env_kwargs": env_kwargs or {},
            "backend": "vector" if backend is None else f"ray {ray_address} ({n_workers} workers)",
            "ppo_config": {k: v for k, v in ppo.config.items() if isinstance(v, (int, float, str, bool, type(None)))},
            "iterations": ppo.iteration, "curriculum": repr(curriculum) if curriculum else None,
            "warm_start": warm_info, "exploration_std_set": exploration_std}
    export_ppo(ppo, out / POLICY_FILE, metadata={k: info[k] for k in ("total_timesteps", "seed", "n_envs")})
    (out / INFO_FILE).write_text(json.dumps(info, indent=2, default=str))
    return ppo


def _warm_start(ppo, options: dict, env_kwargs, seed, progress) -> dict:
    """Behaviour cloning of the actor onto the posture-return teacher (see :mod:`adherent_lite.envs.warm_start`)."""
    from adherent_lite.envs.policies import PostureReturnPolicy
    from adherent_lite.envs.warm_start import clone_into_actor, collect_teacher_states

    known = {"gain": 10.0, "steps": 10_000, "noise_std": 0.3, "epochs": 30}
    unknown = set(options) - set(known)
    if unknown:
        raise ValueError(f"unknown warm_start options {sorted(unknown)}; known: {sorted(known)}")
    if ppo.obs_rms is not None:
        raise ValueError("warm_start clones on raw observations; use it without normalize_obs")
    o = {**known, **options}
    t0 = time.perf_counter()
    obs, act = collect_teacher_states(PostureReturnPolicy(o["gain"]), o["steps"], o["noise_std"], seed, env_kwargs,
                                      progress)
    losses = clone_into_actor(ppo.policy, obs, act, o["epochs"], seed=seed)
    return {**o, "mse_first_epoch": losses[0], "mse_last_epoch": losses[-1], "wall_time_s": time.perf_counter() - t0}


def export_checkpoint(checkpoint_path, out_dir, env_kwargs: dict | None = None) -> dict:
    """Write a PPO ``checkpoint.pt`` as a shippable set of files in ``out_dir``; returns the train info.

    Reads the checkpoint's bytes once (a running trainer replaces the file atomically, so this is a
    consistent snapshot) and writes ``checkpoint.pt`` (that copy, to resume from), the actor as
    ``push_recovery_policy.pt`` (+ ``push_recovery_policy_obs.npz`` with observation normalization),
    ``progress.csv`` (the checkpoint's own training log, so curves and policy match) and
    ``train_info.json`` (steps, iterations, summed iteration wall time, seed, settings). No
    environment is built. ``env_kwargs`` (not stored in checkpoints) is recorded in the info as given.
    """
    from adherent_lite.atomic_files import atomic_write_bytes
    from adherent_lite.rl.checkpoint import read_state, write_history_csv
    from adherent_lite.rl.policies import RunningMeanStd

    src = Path(checkpoint_path)
    if not src.is_file():
        raise FileNotFoundError(f"checkpoint {src} does not exist")
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise TypeError(f"env_kwargs must be a dict or None; got {type(env_kwargs).__name__}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / CHECKPOINT_FILE
    if src.resolve() != ckpt.resolve():
        atomic_write_bytes(ckpt, src.read_bytes())
    policy = load_push_policy(ckpt)  # raises ValueError for a file that is not a PPO checkpoint
    try:
        state = read_state(ckpt)
    except ValueError as err:
        raise ValueError(f"{src} is a push-policy file, not a PPO checkpoint") from err
    rms = None
    if state["obs_rms"] is not None:
        rms = RunningMeanStd(int(state["obs_dim"]))
        rms.load_state_dict(state["obs_rms"])
    history = list(state["history"])
    config = state["config"]
    info = {"total_timesteps": int(state["num_timesteps"]), "iterations": int(state["iteration"]),
            "wall_time_s": float(history[-1]["time_s"]) if history else 0.0, "seed": state["seed"],
            "n_envs": int(config["n_envs"]), "env_kwargs": env_kwargs or {},
            "ppo_config": {k: v for k, v in config.items() if isinstance(v, (int, float, str, bool, type(None)))},
            "exported_from": str(src)}
    save_push_policy(out / POLICY_FILE, policy.actor, state["action_low"].numpy(), state["action_high"].numpy(),
                     config["action_mode"], rms,
                     metadata={k: info[k] for k in ("total_timesteps", "seed", "n_envs")})
    write_history_csv(history, out / LOG_FILE)
    (out / INFO_FILE).write_text(json.dumps(info, indent=2, default=str))
    return info

