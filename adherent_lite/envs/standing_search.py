"""Can the training's initial state be survived at all? The replanning search from the episode start (ours).

The first target of chapter 6 is to stand whole episodes of the training distribution without pushes
(thesis §4.1.3: joints drawn from N(s_bar_0, 10 deg) and N(0, 90 deg/s), the feet starting in the air,
masses, friction and actuation delay randomized). Every controller of the chapter that falls there
falls within about 2 s of the start, while it lands. :func:`receding_horizon_standing` asks the
simulator whether a controller that knows the model exactly can stand there: the sampling MPC of
:mod:`adherent_lite.envs.recovery_search` (CEM over reference-velocity sequences, replanned every
``replan_steps`` from the state reached) runs from the first agent step for ``control_time`` s; every
candidate future ends with the posture-return hold and is scored over ``tail`` s of it; the last
plan is executed whole, and the hold then takes over until the episode ends. Nothing it uses is
hidden from a policy: the initial state is in the first observation. :func:`replay_standing` replays
a searched landing with noise on its actions: how closely a student would have to imitate it
(:func:`policy_actions` records a feedback policy's landing, the control).

:func:`searched_standing` runs it on the episodes of :func:`~adherent_lite.envs.evaluate_standing`
(same seeds, so the same initial states and randomized robots the policies are measured on), one CSV
row per finished episode through an atomic replace, so an interrupted run resumes;
:func:`load_searched_standing` reads it back as a :class:`~adherent_lite.envs.evaluation.StandingResult`.
Command line: ``adherent-lite search-standing --out FILE.csv --episodes 12 --seed 1000 --jobs 2``.

>>> r = receding_horizon_standing(CEMSettings(population=2, elites=1, iterations=1, horizon=0.08, knot_steps=2),
...                               replan_steps=2, control_time=0.08, tail=0.0, persist_iterations=0,
...                               episode_length=0.2, env_kwargs=dict(joint_position_std=0.0,
...                               joint_velocity_std=0.0, initial_clearance=0.0, randomize=False))
>>> bool(r.stood), r.actions.shape
(True, (5, 23))
"""

from __future__ import annotations

import argparse
import io
import time
from dataclasses import dataclass
from itertools import count
from pathlib import Path

import numpy as np

from adherent_lite.atomic_files import atomic_write_bytes, atomic_write_csv, read_csv_rows
from adherent_lite.checks import as_count, as_positive, as_rng
from adherent_lite.envs.config import AGENT_DT, MAX_JOINT_VELOCITY
from adherent_lite.envs.observation import N_CONTROLLED
from adherent_lite.envs.evaluation import StandingResult, as_policy, process_map, progress_bar, standing_env, trial_seeds
from adherent_lite.envs.policies import PostureReturnPolicy
from adherent_lite.envs.push_protocol import PRE_PUSH_GAIN, check_actions
from adherent_lite.envs.recovery_search import CEMSettings, replanned_segments

STANDING_SETTINGS = CEMSettings(population=24, iterations=2, horizon=1.2, posture_scale=1.0)
"""The search of the planar-push grids (24 candidates x 2 iterations of 1.2 s plans per replan), with
the posture term: a future that ends 1 rad or more from the postural earns nothing for its end state.
Without it the search catches the landing in a stance the hold cannot get out of (feet 0.57 m apart
in one episode, a fall 7 s after the hand-over)."""
FIELDS = ("episode", "episodes", "seed", "episode_length", "stood", "fall_time", "searched_steps", "rollouts", "wall_s")


@dataclass
class StandingSearchResult:
    """One searched episode: did it stand to the end, and what was executed."""

    stood: bool
    fall_time: float | None
    actions: np.ndarray  # (agent steps, 23): the searched ones, then the hold's
    searched_steps: int  # how many of ``actions`` the search chose
    rollouts: int  # simulated futures
    observations: np.ndarray  # (agent steps + 1, 62): [k] is what the agent saw before step k


def receding_horizon_standing(settings: CEMSettings = STANDING_SETTINGS, replan_steps: int = 4,
                              control_time: float = 2.0, tail: float = 3.5, persist_iterations: int = 8,
                              hold_gain: float = PRE_PUSH_GAIN, episode_length: float = 20.0, seed: int = 0,
                              search_seed: int = 0, env_kwargs: dict | None = None) -> StandingSearchResult:
    """Sampling MPC with a perfect model from the start of a pushless training episode (reset seed ``seed``).

    For ``control_time`` s a CEM search (``persist_iterations`` more iterations while nothing stood)
    plans ``settings.horizon`` s, scored over ``horizon + tail`` with the posture-return hold of gain
    ``hold_gain`` after the plan; its first ``replan_steps`` are executed. The last search's plan is
    executed whole, so that the hand-over is the future that search scored; then the hold acts until
    ``episode_length``. ``env_kwargs`` override the training defaults as in
    :func:`~adherent_lite.envs.evaluate_standing`, whose episode ``k`` is this with its ``k``-th seed.
    ``search_seed`` seeds the candidates.
    """
    control_steps = int(round(as_positive(control_time, "control_time") / AGENT_DT))
    until = settings.horizon_steps + int(round(as_positive(tail, "tail", allow_zero=True) / AGENT_DT))
    hold = PostureReturnPolicy(hold_gain)
    rng = as_rng(search_seed)
    env = standing_env(episode_length, env_kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        segments = replanned_segments(env, settings, until, rng, replan_steps, persist_iterations, hold=hold)
        observations, actions, rollouts, plan, searched = [obs], [], 0, [], 0
        while True:
            if not plan:
                if len(actions) < control_steps:
                    res, plan = next(segments)
                    rollouts += res.rollouts
                    last = len(actions) + replan_steps >= control_steps  # then the whole plan: a scored future
                    plan = list(plan if last else plan[:replan_steps])
                    searched = len(actions) + len(plan)
                else:
                    plan = [hold.predict(obs)]
            actions.append(plan.pop(0))
            obs, _, terminated, truncated, info = env.step(actions[-1])
            observations.append(obs)
            if terminated or truncated:
                break
    finally:
        env.close()
    return StandingSearchResult(not terminated, info["time"] if terminated else None, np.array(actions),
                                min(searched, len(actions)), rollouts, np.array(observations))


def replay_standing(actions, seed: int, action_noise: float = 0.0, noise_seed: int = 0,
                    hold_gain: float = PRE_PUSH_GAIN, episode_length: float = 20.0,
                    env_kwargs: dict | None = None) -> tuple[bool, float | None]:
    """Replay searched ``actions`` (steps, 23) open loop in the episode of reset seed ``seed``, then the hold.

    ``action_noise`` (rad/s): std of Gaussian noise on every replayed action (from ``noise_seed``);
    the posture-return hold of gain ``hold_gain`` acts after them, on what it observes, as in the
    search. Returns ``(stood, fall_time)``: how much imitation error a searched landing tolerates.
    """
    actions = check_actions(actions)
    noise = as_positive(action_noise, "action_noise", allow_zero=True)
    actions = np.clip(actions + noise * as_rng(noise_seed).standard_normal(actions.shape),
                      -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY)
    hold = PostureReturnPolicy(hold_gain)
    env = standing_env(episode_length, env_kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        for k in count():
            obs, _, terminated, truncated, info = env.step(actions[k] if k < len(actions) else hold.predict(obs))
            if terminated or truncated:
                return not terminated, info["time"] if terminated else None
    finally:
        env.close()


def policy_actions(policy, seed: int, steps: int, episode_length: float = 20.0,
                   env_kwargs: dict | None = None) -> np.ndarray:
    """The first ``steps`` actions (fewer if it falls) a feedback ``policy`` takes in the episode of reset seed ``seed``.

    The control of :func:`replay_standing`: a feedback policy's own landing, to be replayed open loop.
    """
    act, steps = as_policy(policy), as_count(steps, "steps")
    env, actions = standing_env(episode_length, env_kwargs), []
    try:
        obs, _ = env.reset(seed=seed)
        while len(actions) < steps:
            actions.append(np.clip(np.asarray(act(obs), float), -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY))
            obs, _, terminated, truncated, _ = env.step(actions[-1])
            if terminated or truncated:
                break
    finally:
        env.close()
    return np.array(actions).reshape(-1, N_CONTROLLED)


def _run_episode(job: dict) -> dict:
    t0 = time.perf_counter()
    r = receding_horizon_standing(episode_length=job["episode_length"], seed=job["reset_seed"], **job["options"])
    if job["record_dir"] is not None:
        buf = io.BytesIO()
        np.savez_compressed(buf, actions=r.actions[:r.searched_steps], reset_seed=job["reset_seed"],
                            observations=r.observations.astype(np.float32), stood=r.stood)
        atomic_write_bytes(Path(job["record_dir"]) / f"episode_{job['episode']:03d}.npz", buf.getvalue())
    return {**{k: job[k] for k in ("episode", "episodes", "seed", "episode_length")}, "stood": int(r.stood),
            "fall_time": "" if r.fall_time is None else round(float(r.fall_time), 3),
            "searched_steps": r.searched_steps, "rollouts": r.rollouts, "wall_s": round(time.perf_counter() - t0, 1)}


def searched_standing(out, episodes: int = 16, seed: int = 0, episode_length: float = 20.0, jobs: int = 1,
                      progress: bool | None = None, record_dir=None, **options) -> StandingResult:
    """:func:`receding_horizon_standing` on each episode of ``evaluate_standing(..., episodes, episode_length, seed)``.

    Episodes already in ``out`` are kept (the file must be of the same ``episodes``, ``seed`` and
    ``episode_length``); ``options`` go to :func:`receding_horizon_standing`; ``jobs`` worker processes.
    ``record_dir``: also save each episode's searched actions (for :func:`replay_standing`),
    its observations, reset seed and outcome as ``episode_KKK.npz`` there.
    """
    out, episodes, jobs = Path(out), as_count(episodes, "episodes"), as_count(jobs, "jobs")
    episode_length = as_positive(episode_length, "episode_length")
    rows = _read_rows(out)
    _check_protocol(out, rows, episodes, seed, episode_length)
    done = {int(r["episode"]) for r in rows}
    todo = [dict(episode=k, episodes=episodes, seed=seed, episode_length=episode_length, reset_seed=s, options=options,
                 record_dir=None if record_dir is None else str(record_dir))
            for k, s in enumerate(trial_seeds(seed, episodes)) if k not in done]
    with progress_bar(len(todo), "searched standing", progress) as bar:
        for row in process_map(_run_episode, todo, jobs):
            rows.append(row)
            atomic_write_csv(out, FIELDS, sorted(rows, key=lambda r: int(r["episode"])))
            bar.update()
    return load_searched_standing(out)


def _read_rows(path: Path) -> list[dict]:
    return read_csv_rows(path, FIELDS, "searched-standing")


def _check_protocol(path, rows, episodes, seed, episode_length) -> None:
    found = {(int(r["episodes"]), int(r["seed"]), float(r["episode_length"])) for r in rows}
    if found - {(episodes, seed, float(episode_length))}:
        raise ValueError(f"{path} holds episodes of (episodes, seed, episode_length) {sorted(found)}, "
                         f"not {(episodes, seed, float(episode_length))}: use another file")


def load_searched_standing(path) -> StandingResult:
    """A finished :func:`searched_standing` CSV as a :class:`StandingResult` (every episode required)."""
    rows = _read_rows(Path(path))
    if not rows:
        raise ValueError(f"{path} has no searched-standing rows")
    episodes, seed, length = int(rows[0]["episodes"]), int(rows[0]["seed"]), float(rows[0]["episode_length"])
    _check_protocol(path, rows, episodes, seed, length)
    stood = {int(r["episode"]): r["stood"] == "1" for r in rows}
    missing = sorted(set(range(episodes)) - set(stood))
    if missing:
        raise ValueError(f"{path}: episodes {missing} of {episodes} are missing (an interrupted run: rerun the same "
                         "command to finish it)")
    falls = {int(r["episode"]): float(r["fall_time"]) if r["fall_time"] else np.nan for r in rows}
    return StandingResult(length, np.array([stood[k] for k in range(episodes)]),
                          np.array([falls[k] for k in range(episodes)]))


def search_standing_main(argv=None) -> int:
    """``adherent-lite search-standing``: search the pushless training episodes for a way to stand (a feasibility measurement)."""
    parser = argparse.ArgumentParser(prog="adherent-lite search-standing", description=search_standing_main.__doc__)
    parser.add_argument("--out", required=True, help="CSV file (resumed if it exists)")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0, help="the evaluate_standing seed whose episodes are searched")
    parser.add_argument("--episode-length", type=float, default=20.0, help="seconds")
    parser.add_argument("--control-time", type=float, default=2.0, help="seconds of replanning from the start")
    parser.add_argument("--tail", type=float, default=3.5,
                        help="seconds of the posture hold after each plan that a candidate is scored over")
    parser.add_argument("--persist-iterations", type=int, default=8,
                        help="up to this many more CEM iterations in a replan where no candidate stood")
    parser.add_argument("--record-dir", default=None, help="also save each episode's searched actions there (.npz)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    args = parser.parse_args(argv)
    res = searched_standing(args.out, args.episodes, args.seed, args.episode_length, args.jobs, progress=True,
                            record_dir=args.record_dir,
                            control_time=args.control_time, tail=args.tail,
                            persist_iterations=args.persist_iterations)
    print(f"searched: stood the whole {res.episode_length:g} s in {int(res.success.sum())}/{len(res.success)} episodes")
    return 0
