"""Push-recovery evaluation protocols of thesis §4.3.3, returning data (plots in the notebook).

* :func:`evaluate_planar_pushes` — deterministic horizontal pushes on the base (Fig. 4.5): for each
  magnitude and each of ``directions`` evenly spaced directions (0 rad = forward, +x, the way the
  robot faces; pi/2 = towards its left), a ``duration`` push at ``push_time`` = 3 s; a trial
  succeeds if no link but the feet has touched the ground at ``check_time`` = 7 s. Initial joints get
  N(0, 2 deg) noise around the postural, no domain randomization, friction ``friction``.
* :func:`evaluate_random_pushes` — sequences of random spherical pushes on the base, chest or elbow
  (Fig. 4.6): onsets ``mean_interval`` = 3 s apart on average, episodes of 60 s without domain
  randomization; the metric is the number of consecutive pushes withstood.
* :func:`evaluate_standing` — the training distribution of §4.1.3 without pushes (initial joints
  N(s_bar_0, 10 deg) and N(0, 90 deg/s), raised base, domain randomization): the fraction of
  episodes in which the robot stands for the whole ``episode_length`` (150 s in training).
* :func:`~adherent_lite.envs.thrown_sphere.evaluate_thrown_sphere` — a 4 kg sphere thrown
  horizontally at 1.5 m/s at the robot (Fig. 4.4), from ``directions`` horizontal directions (in
  :mod:`adherent_lite.envs.thrown_sphere`, on the helpers here).

All sizes are parameters (the thesis grids take hours on one core; the notebook runs small ones).
``policy`` is any object with ``predict(obs, deterministic=True) -> action`` (e.g.
:class:`~adherent_lite.envs.policies.ZeroPolicy`, a loaded policy, ``adherent_lite.rl.PPO``) or a plain
callable ``obs -> action``. Trials are seeded through ``seed``: trial ``k`` uses the same initial
state for every magnitude and direction (common random numbers), so cells differ only by the push.

``workers > 1`` runs the trials in that many worker processes, each with its own environment
(:func:`run_trials`); every trial is reset from its own seed, so the results are those of
``workers=1``, bit for bit. The policy is copied into each worker, so it must not carry random state
from one episode to the next (:class:`~adherent_lite.envs.policies.GaussianActionNoise` does, and is
refused).

>>> from adherent_lite.envs.policies import ZeroPolicy
>>> r = evaluate_planar_pushes(ZeroPolicy(), magnitudes=[0.0], directions=1, push_time=0.2, check_time=0.4)
>>> r.success_rate.tolist()
[[1.0]]
"""

from __future__ import annotations

import itertools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial
from queue import Empty

import numpy as np

from adherent_lite.checks import as_count, as_rng
from adherent_lite.envs.push_recovery import PUSH_LINKS, Push, PushRecoveryEnv, sample_push_schedule


def as_policy(policy):
    """``policy`` as a callable ``obs -> action`` (deterministic ``predict`` when it has one)."""
    if hasattr(policy, "predict") and callable(policy.predict):
        return lambda obs: policy.predict(obs, deterministic=True)
    if callable(policy):
        return policy
    raise TypeError("policy must have a predict(obs, deterministic=True) method or be a callable obs -> action; "
                    f"got {type(policy).__name__}")


def protocol_values(x, name: str, positive: bool = False) -> np.ndarray:
    """A protocol's list of magnitudes or durations: non-empty, 1-D, finite, >= 0 (> 0 with ``positive``)."""
    arr = np.atleast_1d(np.asarray(x, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a non-empty 1-D list of finite numbers; got {x!r}")
    if np.any(arr < 0) or (positive and np.any(arr <= 0)):
        raise ValueError(f"{name} must be {'> 0' if positive else '>= 0'}; got {arr.tolist()}")
    return arr


def standing_env(episode_length: float, env_kwargs: dict | None = None) -> PushRecoveryEnv:
    """The environment of the standing test: training defaults (§4.1.3) without pushes, ``episode_length`` s."""
    if not (np.isfinite(episode_length) and episode_length > 0):
        raise ValueError(f"episode_length must be a finite number > 0; got {episode_length}")
    return PushRecoveryEnv(**{**dict(pushes=False, episode_length=float(episode_length)), **(env_kwargs or {})})


def protocol_env(friction, joint_noise_deg, episode_length, env_kwargs) -> PushRecoveryEnv:
    """The deterministic environment of the §4.3.3 protocols: no randomization, no random pushes."""
    return PushRecoveryEnv(**{**dict(randomize=False, pushes=False, friction=float(friction), delay=0.0,
                                     joint_position_std=float(np.deg2rad(joint_noise_deg)), joint_velocity_std=0.0,
                                     episode_length=float(episode_length)), **(env_kwargs or {})})


def trial_seeds(seed, trials: int) -> list[int]:
    """One reset seed per trial: independent child streams of ``seed`` (int or Generator)."""
    if seed is None:
        raise TypeError("seed must be an int or a numpy.random.Generator; got NoneType (evaluations are seeded)")
    return [int(g.bit_generator.seed_seq.generate_state(1)[0]) for g in as_rng(seed).spawn(trials)]


def progress_bar(total: int, desc: str, progress):
    """A tqdm bar over ``total`` trials; ``progress`` None: shown where the output is a terminal."""
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, disable=None if progress is None else not progress, leave=False)


def run_episode(env: PushRecoveryEnv, policy, seed=None, options=None, until: float | None = None,
                callback=None) -> dict:
    """Roll ``policy`` out in ``env`` from ``reset(seed, options)`` until it falls, truncates or ``until`` s.

    ``callback(env, obs, info)`` runs after every agent step. Returns ``{"fell": bool, "fall_time":
    float or None, "time": float, "return": float, "steps": int}``.
    """
    act = as_policy(policy)
    obs, info = env.reset(seed=seed, options=options)
    total, steps, fell = 0.0, 0, False
    while True:
        obs, r, terminated, truncated, info = env.step(act(obs))
        total += float(r)
        steps += 1
        if callback is not None:
            callback(env, obs, info)
        if terminated:
            fell = True
            break
        if truncated or (until is not None and info["time"] >= until - 1e-9):
            break
    return {"fell": fell, "fall_time": info["time"] if fell else None, "time": info["time"],
            "return": total, "steps": steps}


def process_map(fn, items, workers: int = 1):
    """Yield ``fn(item)`` for each of ``items``, in order, computed in up to ``workers`` processes.

    For self-contained jobs (each builds its own environment), e.g. the searches and replays; the
    results are yielded as they arrive in order, so a caller can checkpoint each one. ``fn`` and the
    items are pickled to the workers (``fn`` must be a module-level function or a ``functools.partial``
    of one). Pending jobs are cancelled if the caller stops early or a job raises.
    """
    workers = as_count(workers, "workers")
    items = list(items)
    if workers == 1 or len(items) < 2:
        yield from map(fn, items)
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(items)))
    try:
        yield from pool.map(fn, items)
    finally:
        pool.shutdown(cancel_futures=True)


def _take(counter) -> int:
    """The next job index of a :func:`run_trials` pool (shared by this process and the workers)."""
    with counter.get_lock():
        k = counter.value
        counter.value += 1
    return k


def _worker(make_env, policy, jobs, counter, results, trial) -> None:
    """A :func:`run_trials` worker process: runs jobs until none are left, then puts ``None``."""
    try:
        import torch

        torch.set_num_threads(1)  # one core per worker (and no OpenMP pool used across fork)
        env = make_env()
        while (k := _take(counter)) < len(jobs):
            results.put((k, trial(env, policy, seed=jobs[k][0], options=jobs[k][1])))
        env.close()
    except BaseException as err:  # hand the error to the parent, which raises it
        results.put((-1, f"{type(err).__name__}: {err}"))
    results.put(None)


def run_trials(make_env, policy, jobs, workers: int = 1, bar=None, trial=run_episode) -> list:
    """``trial(env, policy, seed=seed, options=options)`` for each ``(seed, options)`` of ``jobs``, in job order.

    ``trial`` defaults to :func:`run_episode`; another one (a module-level function, which returns
    something picklable) may record more of each episode. ``make_env()`` builds the environment.
    With ``workers > 1`` this process and ``workers - 1`` worker processes (forked where the platform
    can, else spawned: then ``make_env`` and ``policy`` must be picklable) take the jobs one at a time
    from a shared counter, each in its own environment. A trial depends only on its reset seed and
    options, so the results equal those of ``workers=1``. A worker's error is raised here (as
    RuntimeError, with its message). ``bar`` (a tqdm bar) advances once per finished trial.
    """
    workers = as_count(workers, "workers")
    jobs = list(jobs)
    if workers > 1 and getattr(policy, "stateful", False):
        raise ValueError(f"{type(policy).__name__} draws random numbers from one episode to the next; every worker "
                         "would get a copy of its generator: evaluate it with workers=1")
    results: list = [None] * len(jobs)
    env = make_env()
    procs = []
    try:
        n_children = min(workers, len(jobs)) - 1
        if n_children > 0:
            ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
            counter, queue = ctx.Value("i", 0), ctx.Queue()
            procs = [ctx.Process(target=_worker, args=(make_env, policy, jobs, counter, queue, trial), daemon=True)
                     for _ in range(n_children)]
            for proc in procs:
                proc.start()
        take = partial(_take, counter) if procs else itertools.count().__next__
        while (k := take()) < len(jobs):
            results[k] = trial(env, policy, seed=jobs[k][0], options=jobs[k][1])
            if bar is not None:
                bar.update()
        finished = 0
        while finished < len(procs):
            try:
                item = queue.get(timeout=1.0)
            except Empty:
                if not any(proc.is_alive() for proc in procs) and queue.empty():
                    raise RuntimeError("an evaluation worker died without reporting (killed, or out of memory?)")
                continue
            if item is None:
                finished += 1
                continue
            k, out = item
            if k < 0:
                raise RuntimeError(f"an evaluation worker failed: {out}")
            results[k] = out
            if bar is not None:
                bar.update()
    finally:
        env.close()
        for proc in procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
    return results


@dataclass
class PlanarPushResult:
    """Fig. 4.5 data: ``success_rate[i, j]`` for ``magnitudes[i]`` (N) and ``angles[j]`` (rad)."""

    magnitudes: np.ndarray
    angles: np.ndarray
    success: np.ndarray  # (M, D, trials) bool
    fall_times: np.ndarray  # (M, D, trials), NaN where the robot stood
    friction: float
    duration: float
    push_time: float
    check_time: float

    @property
    def success_rate(self) -> np.ndarray:
        return self.success.mean(axis=-1)


def evaluate_planar_pushes(policy, magnitudes=tuple(range(50, 701, 25)), directions: int = 12, friction: float = 1.0,
                           trials: int = 5, seed: int = 0, duration: float = 0.2, push_time: float = 3.0,
                           check_time: float = 7.0, joint_noise_deg: float = 2.0, link: str = "root_link",
                           progress: bool | None = None, env_kwargs: dict | None = None,
                           workers: int = 1) -> PlanarPushResult:
    """Deterministic planar pushes (thesis §4.3.3, Fig. 4.5); defaults are the thesis grid.

    Success rate per (magnitude, direction) over ``trials`` initial states. ``env_kwargs`` are extra
    :class:`PushRecoveryEnv` options (e.g. ``solver_iterations``); ``workers``: processes (see the
    module notes).
    """
    mags = protocol_values(magnitudes, "magnitudes")
    directions, trials = as_count(directions, "directions"), as_count(trials, "trials")
    if not (np.isfinite(push_time) and np.isfinite(check_time) and 0 <= push_time < check_time):
        raise ValueError(f"need 0 <= push_time < check_time; got {push_time}, {check_time}")
    angles = 2.0 * np.pi * np.arange(directions) / directions
    make_env = partial(protocol_env, friction, joint_noise_deg, check_time, env_kwargs)
    seeds = trial_seeds(seed, trials)
    success = np.zeros((len(mags), directions, trials), bool)
    jobs = [(s, {"pushes": [Push(push_time, duration, (mag * np.cos(th), mag * np.sin(th), 0.0), link)] if mag > 0 else []})
            for mag in mags for th in angles for s in seeds]
    with progress_bar(success.size, "planar pushes", progress) as bar:
        outs = run_trials(make_env, policy, jobs, workers, bar)
    success[:] = np.reshape([not o["fell"] for o in outs], success.shape)
    fall_times = np.reshape([o["fall_time"] if o["fell"] else np.nan for o in outs], success.shape)
    return PlanarPushResult(mags, angles, success, fall_times, float(friction), float(duration), float(push_time),
                            float(check_time))


@dataclass
class StandingResult:
    """Standing test data: per episode, did it stand for ``episode_length`` s, and when it fell."""

    episode_length: float
    success: np.ndarray  # (episodes,) bool
    fall_times: np.ndarray  # (episodes,), NaN where the robot stood

    @property
    def success_rate(self) -> float:
        return float(self.success.mean())

    @property
    def mean_standing_time(self) -> float:
        """Mean time (s) the robot stood: its fall time, or ``episode_length`` where it did not fall."""
        return float(np.where(self.success, self.episode_length, self.fall_times).mean())


def evaluate_standing(policy, episodes: int = 20, episode_length: float = 150.0, seed: int = 0,
                      progress: bool | None = None, env_kwargs: dict | None = None,
                      workers: int = 1) -> StandingResult:
    """Episodes of the training distribution (thesis §4.1.3) without pushes; success = standing to the end.

    Initial state and domain randomization are the environment defaults (those of training);
    ``env_kwargs`` overrides them (e.g. ``{"randomize": False}``). Episode ``k`` uses seed ``k`` of
    ``seed``'s spawned sequence. ``workers``: processes (see the module notes).
    """
    episodes = as_count(episodes, "episodes")
    jobs = [(s, None) for s in trial_seeds(seed, episodes)]
    with progress_bar(episodes, "standing", progress) as bar:
        outs = run_trials(partial(standing_env, episode_length, env_kwargs), policy, jobs, workers, bar)
    success = np.array([not o["fell"] for o in outs])
    fall_times = np.array([o["fall_time"] if o["fell"] else np.nan for o in outs])
    return StandingResult(float(episode_length), success, fall_times)


@dataclass
class RandomPushResult:
    """Fig. 4.6 data: consecutive pushes withstood, shape (len(magnitudes), len(durations), trials)."""

    magnitudes: np.ndarray
    durations: np.ndarray
    link: str
    consecutive: np.ndarray
    pushes_applied: np.ndarray
    survived: np.ndarray
    episode_length: float
    mean_interval: float

    @property
    def mean_consecutive(self) -> np.ndarray:
        return self.consecutive.mean(axis=-1)


def consecutive_withstood(pushes: list[Push], fall_time: float | None, episode_end: float) -> int:
    """Pushes survived in a row: push k counts if the robot still stands when push k+1 starts
    (for the last push, at the episode end). ``fall_time=None`` means the robot never fell.

    >>> ps = [Push(1.0, 0.2, (200, 0, 0)), Push(4.0, 0.2, (0, 200, 0))]
    >>> consecutive_withstood(ps, 4.5, 10.0), consecutive_withstood(ps, None, 10.0)
    (1, 2)
    """
    onsets = [x.start for x in pushes] + [episode_end]
    if fall_time is None:
        return len(pushes)
    return sum(1 for k in range(len(pushes)) if fall_time > onsets[k + 1])


def evaluate_random_pushes(policy, magnitudes=(100, 150, 200, 250, 300), durations=(0.1, 0.2, 0.3, 0.4),
                           link: str = "base", trials: int = 50, seed: int = 0, mean_interval: float = 3.0,
                           episode_length: float = 60.0, settle_time: float = 2.0, joint_noise_deg: float = 2.0,
                           progress: bool | None = None, env_kwargs: dict | None = None,
                           workers: int = 1) -> RandomPushResult:
    """Random spherical push sequences on ``link`` ("base", "chest", "elbow" or a link name) (Fig. 4.6).

    Pushes start after ``settle_time`` and then follow :func:`sample_push_schedule` with
    ``mean_interval``; no domain randomization. ``workers``: processes (see the module notes).
    """
    mags = protocol_values(magnitudes, "magnitudes")
    durs = protocol_values(durations, "durations", positive=True)
    trials = as_count(trials, "trials")
    link_name = PUSH_LINKS.get(link, link)
    if mean_interval < durs.max():
        raise ValueError(f"mean_interval ({mean_interval}) must be >= the longest duration ({durs.max()})")
    make_env = partial(protocol_env, 1.0, joint_noise_deg, episode_length, {"push_link": link_name, **(env_kwargs or {})})
    seeds = trial_seeds(seed, trials)
    shape = (len(mags), len(durs), trials)
    schedules = [sample_push_schedule(np.random.default_rng([s, i, j]), episode_length, mag, dur, mean_interval,
                                      link_name, first_start=settle_time)
                 for i, mag in enumerate(mags) for j, dur in enumerate(durs) for s in seeds]
    jobs = [(s, {"pushes": pushes}) for (s, pushes) in zip(seeds * (len(mags) * len(durs)), schedules)]
    with progress_bar(int(np.prod(shape)), f"random pushes on {link_name}", progress) as bar:
        outs = run_trials(make_env, policy, jobs, workers, bar)
    consecutive = np.reshape([consecutive_withstood(p, o["fall_time"], episode_length) for p, o in zip(schedules, outs)],
                             shape)
    applied = np.reshape([sum(x.start < o["time"] for x in p) for p, o in zip(schedules, outs)], shape)
    survived = np.reshape([not o["fell"] for o in outs], shape)
    return RandomPushResult(mags, durs, link_name, consecutive, applied, survived, float(episode_length),
                            float(mean_interval))
